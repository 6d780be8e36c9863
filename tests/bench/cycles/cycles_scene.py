# Blender (bpy) script: builds a Lucent scene JSON in Blender, renders it with Cycles on the CPU with the
# settings that make the comparison fair (box filter 1 px, no clamping, no adaptive sampling, no
# denoising, no light threshold, the scene's own bounce limit), and measures relative RMSE against a
# reference. Run by tests/bench/cycles/run.sh, which renders Lucent side by side; see that script.
#
#   blender -b --factory-startup --python cycles_scene.py -- --scene S.json --out DIR
#       [--spp 16,64,256] [--repeats 3] [--ref-spp 8192] [--threads 2]
#       [--lucent-ref REF.exr] [--lucent SPP=IMG.exr ...]
#
# Prints one JSON object on a line starting with "CYCLES_RESULT ". Only what the classic Cornell box and
# similar scenes use is translated: triangle meshes (with optional transforms), diffuse materials with
# optional emission (one-sided unless "two_sided": true, as CONTRACT §2 says), a perspective camera and a
# constant environment. Anything else is refused, so a comparison never runs on a different scene.
import json
import math
import os
import sys
import time

import bpy
import numpy as np
from mathutils import Matrix, Vector


def fail(msg):
    print("cycles_scene.py: error: " + msg, file=sys.stderr)
    sys.exit(2)


def parse_args(argv):
    args = {"spp": [16, 64, 256], "repeats": 3, "ref_spp": 8192, "threads": 2, "lucent": {},
            "lucent_ref": None, "scene": None, "out": None}
    it = iter(argv)
    for a in it:
        if a == "--scene":
            args["scene"] = next(it)
        elif a == "--out":
            args["out"] = next(it)
        elif a == "--spp":
            args["spp"] = [int(x) for x in next(it).split(",")]
        elif a == "--repeats":
            args["repeats"] = int(next(it))
        elif a == "--ref-spp":
            args["ref_spp"] = int(next(it))
        elif a == "--threads":
            args["threads"] = int(next(it))
        elif a == "--lucent-ref":
            args["lucent_ref"] = next(it)
        elif a == "--lucent":
            k, v = next(it).split("=", 1)
            args["lucent"][int(k)] = v
        else:
            fail("unknown argument " + a)
    if not args["scene"] or not args["out"]:
        fail("--scene and --out are required")
    return args


def transform_matrix(ops):
    m = Matrix.Identity(4)
    for op in ops or []:
        if "translate" in op:
            t = Matrix.Translation(Vector(op["translate"]))
        elif "scale" in op:
            s = op["scale"]
            t = Matrix.Diagonal(Vector((s[0], s[1], s[2], 1.0)))
        elif "rotate" in op:
            t = Matrix.Rotation(math.radians(op["rotate"]["degrees"]), 4, Vector(op["rotate"]["axis"]))
        elif "matrix" in op:
            v = op["matrix"]
            t = Matrix([v[0:4], v[4:8], v[8:12], v[12:16]])
        else:
            fail("unsupported transform " + json.dumps(op))
        m = t @ m  # applied in order: later operations act on the result of earlier ones
    return m


def make_material(name, desc):
    if desc.get("type") != "diffuse":
        fail(f"material '{name}': only diffuse materials are translated (got {desc.get('type')})")
    albedo = desc.get("albedo", [0.5, 0.5, 0.5])
    if isinstance(albedo, dict):
        fail(f"material '{name}': textured albedo is not translated")
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    diffuse = nt.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (*albedo, 1.0)
    diffuse.inputs["Roughness"].default_value = 0.0  # Lambert, as Lucent's diffuse
    surface = diffuse.outputs["BSDF"]
    emission = desc.get("emission")
    if emission and max(emission) > 0:
        em = nt.nodes.new("ShaderNodeEmission")
        em.inputs["Color"].default_value = (*emission, 1.0)
        em.inputs["Strength"].default_value = 1.0  # Cycles: radiance = colour × strength
        add = nt.nodes.new("ShaderNodeAddShader")
        nt.links.new(diffuse.outputs["BSDF"], add.inputs[0])
        nt.links.new(em.outputs["Emission"], add.inputs[1])
        surface = add.outputs["Shader"]
        if not desc.get("two_sided", False):
            # Cycles emits from both faces of a mesh; the back face gets the bare BSDF instead, which is
            # what pbrt-v4's and Mitsuba's one-sided area lights (and CONTRACT §2) mean.
            geo = nt.nodes.new("ShaderNodeNewGeometry")
            mix = nt.nodes.new("ShaderNodeMixShader")
            nt.links.new(geo.outputs["Backfacing"], mix.inputs["Fac"])
            nt.links.new(add.outputs["Shader"], mix.inputs[1])
            nt.links.new(diffuse.outputs["BSDF"], mix.inputs[2])
            surface = mix.outputs["Shader"]
    nt.links.new(surface, out.inputs["Surface"])
    return mat


def build_scene(scene_desc, threads):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scn = bpy.context.scene
    film = scene_desc.get("film", {})
    render = scene_desc.get("render", {})
    scn.render.engine = "CYCLES"
    scn.cycles.device = "CPU"
    scn.render.resolution_x = film.get("width", 256)
    scn.render.resolution_y = film.get("height", 256)
    scn.render.resolution_percentage = 100
    scn.render.threads_mode = "FIXED"
    scn.render.threads = threads
    scn.render.use_persistent_data = True  # keeps the BVH between the timed renders
    scn.cycles.use_adaptive_sampling = False
    scn.cycles.use_denoising = False
    scn.cycles.pixel_filter_type = "BOX"
    scn.cycles.filter_width = 1.0
    scn.cycles.sample_clamp_direct = 0.0
    scn.cycles.sample_clamp_indirect = 0.0
    scn.cycles.light_sampling_threshold = 0.0
    scn.cycles.blur_glossy = 0.0
    scn.cycles.caustics_reflective = True
    scn.cycles.caustics_refractive = True
    depth = render.get("max_depth", 8)
    scn.cycles.max_bounces = depth
    scn.cycles.diffuse_bounces = depth
    scn.cycles.glossy_bounces = depth
    scn.cycles.transmission_bounces = depth
    scn.cycles.transparent_max_bounces = depth
    scn.cycles.use_animated_seed = False
    scn.cycles.seed = render.get("seed", 0)
    scn.cycles.use_auto_tile = False
    scn.view_settings.view_transform = "Standard"
    scn.view_settings.look = "None"
    scn.view_settings.exposure = 0.0
    scn.view_settings.gamma = 1.0
    scn.render.image_settings.file_format = "OPEN_EXR"
    scn.render.image_settings.color_depth = "32"
    scn.render.image_settings.exr_codec = "NONE"
    scn.render.film_transparent = False

    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (0, 0, 0, 1)
    for light in scene_desc.get("lights", []):
        if light.get("type") == "environment":
            bg.inputs["Color"].default_value = (*light["radiance"], 1)
        else:
            fail("only environment lights are translated (got %s)" % light.get("type"))
    scn.world = world

    mats = {n: make_material(n, d) for n, d in scene_desc.get("materials", {}).items()}
    for i, shape in enumerate(scene_desc.get("shapes", [])):
        if shape.get("type") != "mesh" or "normals" in shape or "uvs" in shape:
            fail(f"shape {i}: only plain triangle meshes are translated")
        p = shape["positions"]
        idx = shape["indices"]
        verts = [tuple(p[k:k + 3]) for k in range(0, len(p), 3)]
        faces = [tuple(idx[k:k + 3]) for k in range(0, len(idx), 3)]
        mesh = bpy.data.meshes.new(f"shape{i}")
        mesh.from_pydata(verts, [], faces)
        mesh.update()
        mesh.materials.append(mats[shape["material"]])
        obj = bpy.data.objects.new(f"shape{i}", mesh)
        obj.matrix_world = transform_matrix(shape.get("transform"))
        scn.collection.objects.link(obj)

    cam_desc = scene_desc["camera"]
    if cam_desc.get("type", "perspective") != "perspective":
        fail("only perspective cameras are translated")
    cam = bpy.data.cameras.new("camera")
    cam.sensor_fit = "VERTICAL"
    cam.lens_unit = "FOV"
    cam.angle_y = math.radians(cam_desc.get("fov_y", 40.0))
    cam.clip_start = cam_desc.get("near", 0.01)
    cam.clip_end = cam_desc.get("far", 10000.0)
    cam_obj = bpy.data.objects.new("camera", cam)
    pos = Vector(cam_desc["position"])
    forward = (Vector(cam_desc["look_at"]) - pos).normalized()
    right = forward.cross(Vector(cam_desc.get("up", [0, 1, 0]))).normalized()
    up = right.cross(forward)
    # Blender cameras look down their local -z with +y up, as Lucent's do.
    rot = Matrix((right, up, -forward)).transposed()
    cam_obj.matrix_world = Matrix.Translation(pos) @ rot.to_4x4()
    scn.collection.objects.link(cam_obj)
    scn.camera = cam_obj
    return scn


def render_to(scn, spp, path):
    scn.cycles.samples = spp
    scn.render.filepath = path
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    return time.perf_counter() - t0


def load_rgb(path):
    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = "Non-Color"  # the EXR's linear values, untouched
    w, h = img.size
    px = np.empty(w * h * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(h, w, 4)[:, :, :3].astype(np.float64)


def rel_rmse(img, ref):
    # CONTRACT §4's relative RMSE, with eps 0.01.
    return float(np.sqrt(np.mean((img - ref) ** 2 / (ref ** 2 + 0.01))))


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    args = parse_args(argv)
    with open(args["scene"]) as f:
        desc = json.load(f)
    os.makedirs(args["out"], exist_ok=True)
    scn = build_scene(desc, args["threads"])

    render_to(scn, 1, os.path.join(args["out"], "warmup.exr"))  # loads kernels, builds the BVH
    ref_path = os.path.join(args["out"], f"cycles-ref-{args['ref_spp']}.exr")
    ref_seconds = None
    if not os.path.exists(ref_path):
        scn.cycles.seed = 1_000_003  # independent of the measured renders
        ref_seconds = render_to(scn, args["ref_spp"], ref_path)
        scn.cycles.seed = desc.get("render", {}).get("seed", 0)
    ref = load_rgb(ref_path)

    rows = []
    for spp in args["spp"]:
        path = os.path.join(args["out"], f"cycles-{spp}.exr")
        times = sorted(render_to(scn, spp, path) for _ in range(args["repeats"]))
        img = load_rgb(path)
        rows.append({"spp": spp, "seconds_median": times[len(times) // 2], "seconds_all": times,
                     "rel_rmse": rel_rmse(img, ref), "mean_vs_ref": float(img.mean() / ref.mean() - 1)})
    result = {"renderer": "cycles", "blender": bpy.app.version_string, "threads": args["threads"],
              "ref_spp": args["ref_spp"], "ref_seconds": ref_seconds, "rows": rows}
    if args["lucent_ref"]:
        lref = load_rgb(args["lucent_ref"])
        # The two converged images against each other: relative RMSE (noise of both references plus
        # any difference in what is rendered) and the mean brightness ratio (bias).
        result["lucent_ref_vs_cycles_ref"] = {"rel_rmse": rel_rmse(lref, ref),
                                              "mean_ratio": float(lref.mean() / ref.mean())}
        result["lucent"] = []
        for spp, path in sorted(args["lucent"].items()):
            img = load_rgb(path)
            result["lucent"].append({"spp": spp, "rel_rmse": rel_rmse(img, lref),
                                     "mean_vs_ref": float(img.mean() / lref.mean() - 1)})
    print("CYCLES_RESULT " + json.dumps(result), flush=True)


main()
