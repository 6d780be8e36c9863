"""The add-on's modal path, in Blender's UI under a virtual X server (run_blender_test.py, case "ui":
`xvfb-run blender --factory-startup --enable-event-simulate --python ui_test.py -- ...`).

Invokes bpy.ops.lucent.render('INVOKE_DEFAULT') from a timer: the operator must return at once (the job
runs on a thread), put partial images into "Lucent Result" while the job runs, and finish with the image
at the film's size; a second job is cancelled with a simulated Esc and ends cancelled on the server.
Results go to --out as JSON; Blender quits when done.
"""
import argparse
import json
import os
import sys
import time
import urllib.request

import addon_utils
import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import make_scene  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:]
ap = argparse.ArgumentParser()
ap.add_argument("--server", required=True)
ap.add_argument("--addon-folder", required=True)
ap.add_argument("--out", required=True)
args = ap.parse_args(argv)
results = {"checks": []}
state = {"phase": "start", "t0": time.time()}


def finish(ok, why=""):
    results["ok"] = ok
    if why:
        results["failure"] = why
    with open(args.out, "w") as f:
        json.dump(results, f, indent=1)
    bpy.ops.wm.quit_blender()


def check(cond, what):
    results["checks"].append(what)
    if not cond:
        raise AssertionError(what)


def window_context():
    win = bpy.context.window_manager.windows[0]
    area = max(win.screen.areas, key=lambda a: a.width * a.height)
    return win, area


def step():
    try:
        return _step()
    except Exception as e:  # recorded, then Blender quits: the driver reads the failure
        finish(False, f"{type(e).__name__}: {e}")
        return None


def _step():
    op = sys.modules["lucent_render.operator"].LUCENT_OT_render if "lucent_render.operator" in sys.modules else None
    if time.time() - state["t0"] > 240:
        raise AssertionError(f"timed out in phase {state['phase']}")
    if state["phase"] == "start":
        # The Render tab of the Properties editor, so the add-on's panel is drawn (an error in its draw
        # would print a traceback, which fails the test).
        for area in bpy.context.window_manager.windows[0].screen.areas:
            if area.type == "PROPERTIES":
                area.spaces.active.context = "RENDER"
                area.tag_redraw()
                results["panel_shown"] = True
        s = bpy.context.scene.lucent
        s.stop, s.seconds, s.samples = "SECONDS", 6.0, 1 << 20
        result = sys.modules["lucent_render.result"]
        loads = results.setdefault("image_loads", [])
        original = result.load_exr

        def counting(img, exr, folder, width=None, height=None):
            out = original(img, exr, folder, width, height)
            loads.append([time.time() - state["t0"], list(img.size), width is not None])
            return out

        result.load_exr = counting
        # When the stream's events arrive (on the runner's thread), to tell a slow server from a slow UI.
        client = sys.modules["lucent_render.settings"].lucent_client().Client
        events = results.setdefault("events", [])
        original_events = client.events

        def timed_events(self, job, *a, **kw):
            for e in original_events(self, job, *a, **kw):
                events.append([round(time.time() - state["t0"], 2), e.name, e.data.get("spp")])
                yield e

        client.events = timed_events
        win, area = window_context()
        with bpy.context.temp_override(window=win, area=area):
            started = time.time()
            ret = bpy.ops.lucent.render("INVOKE_DEFAULT")
        results["invoke_returned"] = list(ret)
        results["invoke_seconds"] = time.time() - started
        check(ret == {"RUNNING_MODAL"}, f"invoke returns at once, modal: {ret}")
        state["phase"] = "rendering"
        return 0.2
    if state["phase"] == "rendering":
        if op._running:
            return 0.2
        loads = results["image_loads"]
        partial = [entry for entry in loads if not entry[2]]
        results["partial_images"] = len(partial)
        # At least one: under a loaded machine's software OpenGL the UI may draw so slowly that the runner
        # skips later partials while one is still waiting to be shown (it never queues stale images).
        check(len(partial) >= 1 and loads.index(partial[0]) < len(loads) - 1,
              f"partial images reached 'Lucent Result' while the job ran: {len(partial)}")
        img = bpy.data.images["Lucent Result"]
        check(tuple(img.size) == (40, 30) and loads[-1][2], f"the final image is at the film's size: {tuple(img.size)}")
        # The second job, cancelled with Esc once it runs.
        bpy.context.scene.lucent.seconds = 120.0
        win, area = window_context()
        with bpy.context.temp_override(window=win, area=area):
            bpy.ops.lucent.render("INVOKE_DEFAULT")
        state["phase"] = "to_cancel"
        state["cancel_at"] = time.time() + 2.0
        return 0.2
    if state["phase"] == "to_cancel":
        if time.time() < state["cancel_at"]:
            return 0.2
        win, _ = window_context()
        win.event_simulate(type="ESC", value="PRESS")
        win.event_simulate(type="ESC", value="RELEASE")
        state["phase"] = "cancelling"
        return 0.2
    if state["phase"] == "cancelling":
        if op._running:
            return 0.2
        jobs = json.loads(urllib.request.urlopen(args.server + "/v1/jobs?limit=1", timeout=10).read())
        results["cancelled_job"] = {k: jobs[0].get(k) for k in ("id", "state")}
        check(jobs[0]["state"] == "cancelled", f"Esc cancelled the job on the server: {jobs[0]['state']}")
        finish(True)
        return None
    return None


# The scene and the add-on now, while the startup script has a full context; the rest from a timer,
# inside the running event loop.
make_scene.build(reset=False)
sys.path.insert(0, args.addon_folder)
addon_utils.enable("lucent_render", default_set=True)
bpy.context.preferences.addons["lucent_render"].preferences.server_url = args.server
bpy.app.timers.register(step, first_interval=1.0)
