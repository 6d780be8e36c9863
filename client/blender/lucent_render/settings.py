"""The add-on's preferences (server, token) and the per-scene render settings of its panel."""
import os
import sys

import bpy

ADDON = __package__
DEFAULT_SERVER = "http://127.0.0.1:8080"


def lucent_client():
    """The Python client package: the copy the zip carries (lucent_render/vendor/), else, loaded straight
    from the repository folder, client/python/ beside client/blender/."""
    try:
        from .vendor import lucent_client as client  # noqa: F401
        return client
    except ImportError:
        pass
    repo_copy = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", "..", "python"))
    if os.path.isdir(os.path.join(repo_copy, "lucent_client")) and repo_copy not in sys.path:
        sys.path.insert(0, repo_copy)
    import lucent_client as client
    return client


class LucentPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    server_url: bpy.props.StringProperty(
        name="Server", default=DEFAULT_SERVER,
        description="Base URL of lucentd (the LUCENT_SERVER environment variable overrides it)")
    token: bpy.props.StringProperty(
        name="Token", default="", subtype="PASSWORD",
        description="Bearer token, when lucentd runs with --token-file")

    def draw(self, context):
        col = self.layout.column()
        row = col.row()
        row.enabled = "LUCENT_SERVER" not in os.environ
        row.prop(self, "server_url")
        if "LUCENT_SERVER" in os.environ:
            col.label(text="LUCENT_SERVER is set: " + os.environ["LUCENT_SERVER"], icon="INFO")
        col.prop(self, "token")


def preferences(context=None):
    """(server URL, token): LUCENT_SERVER wins over the preference."""
    context = context or bpy.context
    addon = context.preferences.addons.get(ADDON)
    prefs = addon.preferences if addon else None
    url = os.environ.get("LUCENT_SERVER") or (prefs.server_url if prefs else "") or DEFAULT_SERVER
    token = (prefs.token if prefs else "") or None
    return url.strip().rstrip("/"), token


class LucentSceneSettings(bpy.types.PropertyGroup):
    mode: bpy.props.EnumProperty(
        name="Mode", default="path",
        items=[("path", "Path tracing", "Unbiased path tracing: global illumination, soft shadows, glossy"),
               ("whitted", "Whitted", "Direct light, mirror reflection and refraction: fast, no indirect light"),
               ("raster", "Raster", "The rasterizer with shadow maps: fastest, a preview")])
    stop: bpy.props.EnumProperty(
        name="Stop at", default="SAMPLES",
        items=[("SAMPLES", "Samples", "Stop after a number of samples per pixel"),
               ("SECONDS", "Time", "Stop after a render time (or the sample cap)"),
               ("ERROR", "Noise level", "Stop when the estimated relative error falls below a target "
                                        "(or at the sample cap)")])
    samples: bpy.props.IntProperty(name="Samples", default=64, min=1, soft_max=4096, max=1048576,
                                   description="Samples per pixel (the cap when stopping by time or noise)")
    seconds: bpy.props.FloatProperty(name="Seconds", default=10.0, min=0.01, soft_max=3600.0, unit="TIME_ABSOLUTE",
                                     description="Render time budget on the server")
    target_error: bpy.props.FloatProperty(name="Target error", default=0.02, min=0.0001, max=1.0, precision=4,
                                          description="Relative RMS error estimate at which the job stops")
    max_depth: bpy.props.IntProperty(name="Max bounces", default=8, min=1, max=64,
                                     description="Most bounces of a path (1 = direct light only)")
    seed: bpy.props.IntProperty(name="Seed", default=0, min=0, description="Same scene and seed give the same image")
    priority: bpy.props.IntProperty(name="Priority", default=0, min=-1000, max=1000,
                                    description="Higher runs first on a shared server")
    adaptive: bpy.props.BoolProperty(name="Noise threshold", default=False,
                                     description="Adaptive sampling (render.adaptive), as Cycles' Noise Threshold: "
                                                 "a pixel stops taking samples once its noise is below the "
                                                 "threshold; path and Whitted modes")
    adaptive_threshold: bpy.props.FloatProperty(name="Threshold", default=0.01, min=0.0001, max=1.0, precision=4,
                                                description="Noise level at which a pixel stops (Cycles' scale)")
    adaptive_min_samples: bpy.props.IntProperty(name="Min samples", default=0, min=0, max=1048576,
                                                description="Samples every pixel takes before its first test "
                                                            "(0 = automatic from the threshold)")
    denoise: bpy.props.BoolProperty(name="Denoise", default=False,
                                    description="Denoise the image on the server (render.denoise: NFOR for the final "
                                                "image, a fast filter for previews); path and Whitted modes")
