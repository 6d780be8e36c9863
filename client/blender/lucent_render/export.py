"""The open scene as a Lucent scene: Blender's glTF exporter writes the geometry, materials, textures,
lights and cameras into a folder; a scene.json beside it adds what glTF does not carry (the film size,
the sampling, which camera, the world as an environment light)."""
import json
import os

import bpy

GLTF_NAME = "scene.gltf"
SCENE_NAME = "scene.json"
# Blender renders objects without a material in a 0.8 grey diffuse; so does Lucent with this fallback.
FALLBACK_MATERIAL = "blender_default"


class ExportError(Exception):
    """The scene cannot be exported; the message is for the user."""


def film_size(scene):
    """The render resolution Blender itself would render at (resolution % applied)."""
    r = scene.render
    pct = r.resolution_percentage / 100.0
    return max(1, int(r.resolution_x * pct)), max(1, int(r.resolution_y * pct))


def world_light(world):
    """(environment light or None, warning or None) for the scene's world. glTF has no world: a uniform
    colour becomes an `environment` light of that radiance; a world whose colour comes from nodes
    (an HDRI, a sky, a gradient) is not carried, with a warning."""
    if world is None:
        return None, None
    if not world.use_nodes or world.node_tree is None:
        color = list(world.color)[:3]
    else:
        tree = world.node_tree
        outputs = [n for n in tree.nodes if n.type == "OUTPUT_WORLD"]
        output = next((n for n in outputs if n.is_active_output), outputs[0] if outputs else None)
        surface = output.inputs.get("Surface") if output else None
        if surface is None or not surface.is_linked:
            return None, None
        node = surface.links[0].from_node
        if node.type != "BACKGROUND":
            return None, (f"World '{world.name}': its surface is a '{node.name}' node, which Lucent cannot "
                          "carry (only a uniform Background colour becomes an environment light); "
                          "rendering without it")
        color_in, strength_in = node.inputs["Color"], node.inputs["Strength"]
        if color_in.is_linked or strength_in.is_linked:
            what = (color_in if color_in.is_linked else strength_in).links[0].from_node.name
            return None, (f"World '{world.name}': its Background is driven by '{what}' (a texture, sky or "
                          "other nodes), which Lucent cannot carry (only a uniform colour becomes an "
                          "environment light); rendering without it")
        color = [c * strength_in.default_value for c in list(color_in.default_value)[:3]]
    if max(color) <= 0.0:
        return None, None
    return {"type": "environment", "radiance": [float(c) for c in color]}, None


def _light_warnings(scene):
    warnings = []
    for obj in scene.objects:
        if obj.type == "LIGHT" and not obj.hide_render and obj.data.type == "AREA":
            warnings.append(f"Area light '{obj.name}': glTF's KHR_lights_punctual has no area lights, so it "
                            "is not rendered (an emissive plane is)")
    return warnings


def _render_block(settings):
    render = {"mode": settings.mode, "spp": int(settings.samples), "max_depth": int(settings.max_depth),
              "seed": int(settings.seed)}
    if settings.stop == "SECONDS":
        render["seconds"] = float(settings.seconds)
    elif settings.stop == "ERROR":
        render["target_error"] = float(settings.target_error)
    if getattr(settings, "adaptive", False) and settings.mode != "raster":
        render["adaptive"] = {"threshold": float(f"{settings.adaptive_threshold:.6g}")}  # the float32 property, as typed
        if settings.adaptive_min_samples > 0:
            render["adaptive"]["min_spp"] = int(settings.adaptive_min_samples)
    if getattr(settings, "denoise", False):
        render["denoise"] = True
    return render


def export_scene(context, folder):
    """Exports the context's scene into `folder`; returns (scene document, warnings). The document is
    also written as folder/scene.json, which `lucent render` renders as it is."""
    scene = context.scene
    camera = scene.camera
    if camera is None or camera.type != "CAMERA":
        raise ExportError("The scene has no active camera: add one and make it active (Scene properties > "
                          "Camera)")
    if camera.hide_render:
        raise ExportError(f"The active camera '{camera.name}' is disabled for rendering")
    os.makedirs(folder, exist_ok=True)
    gltf_path = os.path.join(folder, GLTF_NAME)
    # Separate files: an unchanged texture is the same blob next time, and is not uploaded again.
    # Skins, shape keys and animations are not exported but applied (the evaluated mesh of the current
    # frame, with every modifier), which is what this frame looks like.
    options = dict(
        filepath=gltf_path, export_format="GLTF_SEPARATE", export_texture_dir="textures",
        export_image_format="AUTO", use_active_scene=True, use_renderable=True, use_selection=False,
        export_cameras=True, export_lights=True, export_apply=True, export_yup=True,
        export_texcoords=True, export_normals=True, export_tangents=True, export_colors=True,
        export_materials="EXPORT", export_animations=False, export_skins=False, export_morph=False,
        export_extras=False)
    # Options come and go between Blender versions (3.4's set is the reference): pass those this
    # exporter has.
    known = set(bpy.ops.export_scene.gltf.get_rna_type().properties.keys())
    options = {k: v for k, v in options.items() if k in known or k == "filepath"}
    try:
        bpy.ops.export_scene.gltf(**options)
    except Exception as e:  # the exporter raises RuntimeError with its own report, or anything else
        raise ExportError(f"Blender's glTF exporter failed: {str(e).strip() or type(e).__name__}") from None
    try:
        with open(gltf_path, encoding="utf-8") as f:
            gltf = json.load(f)
    except (OSError, ValueError) as e:
        raise ExportError(f"Blender's glTF exporter wrote no readable file: {e}") from None

    index = None
    for node in gltf.get("nodes", []):
        if node.get("name") == camera.name and "camera" in node:
            index = node["camera"]
            break
    if index is None:
        raise ExportError(f"The active camera '{camera.name}' was not exported (is it in a collection "
                          "excluded from the view layer?)")

    width, height = film_size(scene)
    env, warning = world_light(scene.world)
    warnings = _light_warnings(scene) + ([warning] if warning else [])
    doc = {
        "film": {"width": width, "height": height},
        "camera": {"type": "gltf", "shape": 0, "camera": index},
        "render": _render_block(scene.lucent),
        "materials": {FALLBACK_MATERIAL: {"type": "diffuse", "albedo": [0.8, 0.8, 0.8]}},
        "shapes": [{"type": "gltf", "file": GLTF_NAME, "material": FALLBACK_MATERIAL}],
        "lights": [env] if env else [],
    }
    with open(os.path.join(folder, SCENE_NAME), "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1)
    return doc, warnings
