#!/usr/bin/env python3
"""The Blender add-on, headless, against real lucentd servers whose --assets folders are empty.

Usage: run_blender_test.py LUCENTD LUCENT REPO WORK_DIR [render|errors|ui|all]

Builds the add-on's zip (client/blender/build_zip.py), starts lucentd, and runs Debian's blender once per
case: "render" (`blender -b`, addon_test.py) installs the zip, "errors" (`blender -b`) loads the add-on
from client/blender/, "ui" runs Blender's UI under xvfb-run (ui_test.py: the modal operator, partial
images, Esc; skipped where xvfb-run is missing; in "all" only with LUCENT_BLENDER_UI=1). Fails when a case fails, when Blender printed a
Python traceback, or when a server's --assets folder is no longer empty. Exit 77 (skipped) only when
blender is not installed.
"""
import json
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "server"))
from lucentd_proc import Lucentd, has_blob_store  # noqa: E402


def main():
    lucentd, lucent, repo, work = (os.path.abspath(a) for a in sys.argv[1:5])
    cases = sys.argv[5] if len(sys.argv) > 5 else "all"
    blender = shutil.which("blender")
    if not blender:
        print("SKIP: blender not found (Debian package blender, with python3-numpy)", file=sys.stderr)
        return 77
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    zip_path = os.path.join(work, "lucent_render.zip")
    subprocess.run([sys.executable, os.path.join(repo, "client", "blender", "build_zip.py"), zip_path], check=True,
                   stdout=subprocess.DEVNULL)
    failures = 0
    xvfb = shutil.which("xvfb-run")
    # The UI case (about 25 s) runs when asked for by name or with LUCENT_BLENDER_UI=1, not in CI's "all".
    todo = ["render", "errors"] + (["ui"] if os.environ.get("LUCENT_BLENDER_UI") == "1" else []) \
        if cases == "all" else [cases]
    if "ui" in todo and not xvfb:
        print("ui: skipped (no xvfb-run: Debian package xvfb)", file=sys.stderr)
        todo.remove("ui")
    for case in todo:
        folder = os.path.join(work, case)
        assets = os.path.join(folder, "assets")  # stays empty: the files can only arrive by upload
        for d in ("data", "limited", "assets"):
            os.makedirs(os.path.join(folder, d))
        servers = [Lucentd(lucentd, os.path.join(folder, "data"), "--publish-ms", "50", assets=assets)]
        if case == "errors":
            servers.append(Lucentd(lucentd, os.path.join(folder, "limited"), "--rate-limit", "0.01/s,1",
                                   assets=assets))
        url, out = f"http://127.0.0.1:{servers[0].port}", os.path.join(folder, "results.json")
        args = ["--case", case, "--server", url, "--work", folder, "--out", out]
        if case == "render":
            args += ["--zip", zip_path, "--lucent", lucent]
        elif case == "ui":
            args = ["--server", url, "--out", out, "--addon-folder", os.path.join(repo, "client", "blender")]
        else:
            args += ["--addon-folder", os.path.join(repo, "client", "blender"),
                     "--limited-server", f"http://127.0.0.1:{servers[1].port}"]
        if not has_blob_store(url):  # the add-on uploads its exports: no blob routes is a failure
            for srv in servers:
                srv.stop()
            print("FAIL: this lucentd has no blob store (POST /v1/blobs/missing is 404 no such route)",
                  file=sys.stderr)
            return 1
        env = dict(os.environ, BLENDER_USER_SCRIPTS=os.path.join(folder, "user-scripts"),
                   BLENDER_USER_CONFIG=os.path.join(folder, "user-config"))
        env.pop("LUCENT_SERVER", None)
        # Debian's blender finds its Python (and so numpy, which its glTF exporter needs) by the first
        # python3.11 on PATH: under a pyenv or venv interpreter (ctest's) that is not Debian's.
        env["PATH"] = "/usr/bin:" + env.get("PATH", "")
        env.pop("PYTHONHOME", None)
        env.pop("PYTHONPATH", None)
        env["TMPDIR"] = folder  # Blender's temporary files (the UI's session-recovery quit.blend)
        start = time.time()
        try:
            if case == "ui":
                # Blender's UI on a virtual X server (Mesa's software OpenGL), input from event_simulate.
                command = [xvfb, "-a", "-s", "-screen 0 1280x800x24", blender, "--factory-startup",
                           "--enable-event-simulate", "--python", os.path.join(HERE, "ui_test.py"), "--", *args]
            else:
                command = [blender, "-b", "--factory-startup", "--python-exit-code", "1",
                           "--python", os.path.join(HERE, "addon_test.py"), "--", *args]
            r = subprocess.run(command, capture_output=True, text=True, timeout=600, env=env)
        finally:
            for s in servers:
                s.stop()
        output = r.stdout + r.stderr
        with open(os.path.join(folder, "blender.log"), "w") as f:
            f.write(output)
        try:
            with open(os.path.join(folder, "results.json")) as f:
                results = json.load(f)
        except (OSError, ValueError):
            results = {}
        ok = r.returncode == 0 and results.get("ok") is True
        if "Traceback" in output:
            ok = False
            print(f"{case}: Blender printed a traceback", file=sys.stderr)
        if os.listdir(assets):
            ok = False
            print(f"{case}: the servers' --assets folder is not empty: {os.listdir(assets)}", file=sys.stderr)
        print(f"{case}: {'ok' if ok else 'FAILED'} in {time.time() - start:.1f} s", file=sys.stderr)
        print(json.dumps(results, indent=1))
        if not ok:
            failures += 1
            print(output[-6000:], file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
