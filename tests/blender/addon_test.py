"""Runs inside `blender -b --factory-startup --python addon_test.py -- ARGS` (run_blender_test.py starts it).

--case render   the add-on installed from its zip: build the test scene (make_scene.py), run
                bpy.ops.lucent.render() against a lucentd with an empty --assets, check the "Lucent Result"
                datablock (the scene's resolution, not black, its mean within 2 % of `lucent render` of the
                same export), then render again: nothing is uploaded the second time.
--case errors   the add-on loaded straight from client/blender/: server down, 422 (a scene Lucent
                rejects), 424 (blobs the server lacks), 429 (rate limit) each give an error report in
                words and a cancelled operator, never a traceback; a sky world is a warning (and the
                scene still renders), a world without nodes gives its colour.
Results go to --out as JSON; any failed check raises (the driver also fails on any "Traceback").
"""
import argparse
import json
import os
import subprocess
import sys
import urllib.request
from array import array

import addon_utils
import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import make_scene  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
ap = argparse.ArgumentParser()
ap.add_argument("--case", choices=("render", "errors"), required=True)
ap.add_argument("--server", required=True)
ap.add_argument("--limited-server", help="a lucentd with --rate-limit (errors case)")
ap.add_argument("--zip", help="the add-on zip to install (render case)")
ap.add_argument("--addon-folder", help="client/blender, to load the add-on from (errors case)")
ap.add_argument("--lucent", help="the lucent CLI (render case)")
ap.add_argument("--work", required=True)
ap.add_argument("--out", required=True)
args = ap.parse_args(argv)
results = {}


def check(cond, what):
    results.setdefault("checks", []).append(what)
    if not cond:
        raise AssertionError(what)


def enable_addon():
    if args.zip:
        bpy.ops.preferences.addon_install(filepath=args.zip, overwrite=True)
    else:
        sys.path.insert(0, args.addon_folder)
    mod = addon_utils.enable("lucent_render", default_set=True, handle_error=None)
    check(mod is not None, "the add-on is enabled")
    results["addon_file"] = mod.__file__
    results["client_file"] = mod.settings.lucent_client().__file__
    return mod


def set_server(url):
    os.environ.pop("LUCENT_SERVER", None)
    bpy.context.preferences.addons["lucent_render"].preferences.server_url = url


def run_operator(**kw):
    """(result set or None, the RuntimeError text or None): bpy.ops raises when the operator reported an
    error, which is how a script sees the report."""
    try:
        return bpy.ops.lucent.render(**kw), None
    except RuntimeError as e:
        return None, str(e)


def metric(server, name):
    text = urllib.request.urlopen(server + "/metrics", timeout=10).read().decode()
    return sum(float(line.rsplit(" ", 1)[1]) for line in text.splitlines()
               if line.startswith(name) and line[len(name)] in " {")


def pixels_of(img):
    w, h = img.size
    buf = array("f", bytes(16 * w * h))
    img.pixels.foreach_get(buf)
    return buf


def mean_rgb(buf):
    n = len(buf) // 4
    return [sum(buf[c::4]) / n for c in range(3)]


def build(samples=16):
    scene = make_scene.build()
    enable_addon()
    scene.lucent.samples = samples
    scene.lucent.max_depth = 4
    scene.lucent.seed = 7
    return scene


def case_render():
    build()
    set_server(args.server)
    export = os.path.join(args.work, "export")
    received0 = metric(args.server, "lucent_blob_bytes_received_total")
    done, err = run_operator(export_folder=export)
    check(err is None and done == {"FINISHED"}, f"the operator finished ({done}, {err})")
    received1 = metric(args.server, "lucent_blob_bytes_received_total")
    sent = sorted(os.path.relpath(os.path.join(r, f), export) for r, _, fs in os.walk(export) for f in fs)
    results["export_files"] = sent
    results["uploaded_bytes"] = received1 - received0
    check(received1 > received0, "the exported files were uploaded")

    img = bpy.data.images.get("Lucent Result")
    check(img is not None, "the image datablock 'Lucent Result' exists")
    results["size"] = list(img.size)
    check(tuple(img.size) == (40, 30), f"'Lucent Result' is at the scene's resolution (80 x 60 at 50 %): {tuple(img.size)}")
    check(img.is_float, "'Lucent Result' is a float (linear) image")
    got = mean_rgb(pixels_of(img))
    results["mean"] = got
    check(min(got) > 0.01, f"the image is not black: mean {got}")

    with open(os.path.join(export, "scene.json")) as f:
        doc = json.load(f)
    with open(os.path.join(export, "scene.gltf")) as f:
        gltf = json.load(f)
    cam = [i for i, n in enumerate(gltf["nodes"]) if n.get("name") == "Camera"][0]
    check(doc["camera"] == {"type": "gltf", "shape": 0, "camera": gltf["nodes"][cam]["camera"]}
          and doc["camera"]["camera"] != 0, f"the active camera is the one rendered: {doc['camera']}")
    check(doc["film"] == {"width": 40, "height": 30} and doc["render"]["spp"] == 16, "film and sampling")
    check(doc["lights"] == [{"type": "environment", "radiance": [0.4 * 0.3, 0.5 * 0.3, 0.6 * 0.3]}]
          or all(abs(a - b) < 1e-6 for a, b in zip(doc["lights"][0]["radiance"], (0.12, 0.15, 0.18))),
          f"the uniform world became an environment light: {doc['lights']}")

    # The same export, rendered locally by the CLI.
    ref_path = os.path.join(args.work, "reference.exr")
    r = subprocess.run([args.lucent, "render", os.path.join(export, "scene.json"), "-o", ref_path, "--quiet"],
                       capture_output=True, text=True, timeout=300)
    check(r.returncode == 0, f"lucent render of the export: {r.stderr}")
    ref_img = bpy.data.images.load(ref_path)
    ref = mean_rgb(pixels_of(ref_img))
    results["reference_mean"] = ref
    rel = [abs(a - b) / b for a, b in zip(got, ref)]
    results["relative_difference"] = rel
    check(max(rel) <= 0.02, f"the mean is within 2 % of lucent render's: {got} vs {ref}")
    img.save_render(os.path.join(args.work, "lucent_result.exr"))

    # Unchanged scene, second render: every blob is on the server already.
    done, err = run_operator()
    check(done == {"FINISHED"}, f"the second render finished ({err})")
    results["second_upload_bytes"] = metric(args.server, "lucent_blob_bytes_received_total") - received1
    check(results["second_upload_bytes"] == 0, "the second render uploaded nothing")

    # Denoise on (the panel's checkbox): the scene asks for it, the server's image is the denoised one,
    # its mean still the raw render's (NFOR keeps the mean), its pixels not the raw ones.
    raw = pixels_of(img)
    bpy.context.scene.lucent.denoise = True
    export_dn = os.path.join(args.work, "export-denoise")
    done, err = run_operator(export_folder=export_dn)
    check(done == {"FINISHED"}, f"the denoised render finished ({err})")
    with open(os.path.join(export_dn, "scene.json")) as f:
        check(json.load(f)["render"].get("denoise") is True, "the scene sent asks for render.denoise")
    img = bpy.data.images.get("Lucent Result")
    denoised = pixels_of(img)
    got_dn = mean_rgb(denoised)
    results["denoised_mean"] = got_dn
    check(max(abs(a - b) / b for a, b in zip(got_dn, ref)) <= 0.02,
          f"the denoised mean is within 2 % of lucent render's: {got_dn} vs {ref}")
    check(list(denoised) != list(raw), "the denoised image is not the raw one")

    # Noise threshold on (adaptive sampling, as Cycles' checkbox): the scene asks for render.adaptive
    # with the threshold and min samples set; the image keeps lucent render's mean.
    s = bpy.context.scene.lucent
    s.denoise = False
    s.adaptive, s.adaptive_threshold, s.adaptive_min_samples, s.samples = True, 0.05, 16, 64
    export_ad = os.path.join(args.work, "export-adaptive")
    done, err = run_operator(export_folder=export_ad)
    check(done == {"FINISHED"}, f"the adaptive render finished ({err})")
    with open(os.path.join(export_ad, "scene.json")) as f:
        sent = json.load(f)["render"]
    check(sent.get("adaptive") == {"threshold": 0.05, "min_spp": 16} and sent["spp"] == 64,
          f"the scene sent asks for render.adaptive: {sent}")
    got_ad = mean_rgb(pixels_of(bpy.data.images.get("Lucent Result")))
    results["adaptive_mean"] = got_ad
    check(max(abs(a - b) / b for a, b in zip(got_ad, ref)) <= 0.03,
          f"the adaptive mean is within 3 % of lucent render's: {got_ad} vs {ref}")
    s.adaptive, s.samples = False, 16


def case_errors():
    build(samples=4)
    reports = results.setdefault("reports", {})

    # Server down: a port nothing listens on.
    set_server(args.server.rsplit(":", 1)[0] + ":9")
    done, err = run_operator()
    reports["server down"] = err
    check(done is None and err and "Cannot reach the Lucent server" in err, f"server down: {err}")
    os.environ["LUCENT_SERVER"] = args.server.rsplit(":", 1)[0] + ":9"
    bpy.context.preferences.addons["lucent_render"].preferences.server_url = args.server
    done, err = run_operator()
    check(err and ":9" in err, f"LUCENT_SERVER overrides the preference: {err}")
    set_server(args.server)

    # 422: a light Lucent rejects (negative power: KHR_lights_punctual intensities are >= 0).
    bpy.data.lights["Sun"].energy = -3.0
    done, err = run_operator()
    reports["422"] = err
    check(done is None and err and "Lucent cannot render this scene" in err and "/shapes/0/file" in err, f"422: {err}")
    bpy.data.lights["Sun"].energy = 3.0

    # 424: blobs the server does not have. The client is told nothing is missing, so it uploads nothing
    # (as after a server that lost its store between the question and the submission).
    client = sys.modules["lucent_client"] if "lucent_client" in sys.modules else None
    check(client is not None, "the add-on loaded from the folder uses client/python's package")
    saved = client.Client.missing_blobs
    client.Client.missing_blobs = lambda self, digests: []
    try:
        done, err = run_operator()
    finally:
        client.Client.missing_blobs = saved
    reports["424"] = err
    check(done is None and err and "missing" in err and "scene.gltf" in err, f"424: {err}")

    # A world Lucent cannot carry (a sky texture): rendered without it, with a warning.
    world = bpy.context.scene.world
    tree = world.node_tree
    sky = tree.nodes.new("ShaderNodeTexSky")
    tree.links.new(sky.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    export = sys.modules["lucent_render.export"]
    env, warning = export.world_light(world)
    results["world_warning"] = warning
    check(env is None and warning and "Sky Texture" in warning, f"a sky world is a warning: {warning}")
    done, err = run_operator()
    check(done == {"FINISHED"}, f"a scene with a sky world still renders: {err}")
    tree.nodes.remove(sky)
    world.use_nodes = False
    world.color = (0.2, 0.1, 0.05)
    env, warning = export.world_light(world)
    check(warning is None and env["radiance"] == [float(c) for c in world.color],
          f"a world without nodes: its colour: {env}")

    # 429: a server that takes one submission per 100 s.
    set_server(args.limited_server)
    first, err1 = run_operator()
    done, err = run_operator()
    reports["429"] = err
    check(first == {"FINISHED"} and done is None and err and "limiting how often" in err, f"429: {err1} / {err}")
    check(bpy.data.images.get("Lucent Result") is not None, "the earlier result stays")


try:
    {"render": case_render, "errors": case_errors}[args.case]()
    results["ok"] = True
finally:
    with open(args.out, "w") as f:
        json.dump(results, f, indent=1)
