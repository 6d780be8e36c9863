"""Lucent Render: render the open Blender scene on a Lucent server (lucentd).

The scene is exported with Blender's own glTF exporter into a temporary folder, the files the server lacks
are uploaded to its blob store, the job is submitted with the scene's resolution and the panel's
sampling, its events are followed, and the final image (linear) lands in the image datablock
"Lucent Result". Render properties > Lucent; or `bpy.ops.lucent.render()` from a script (in `blender -b`
it blocks until the job ends).
"""

bl_info = {
    "name": "Lucent Render",
    "author": "Lucent",
    "version": (1, 0, 0),
    "blender": (3, 4, 0),
    "location": "Properties > Render > Lucent",
    "description": "Render the scene on a Lucent render server (lucentd)",
    "category": "Render",
}

if "bpy" in locals():  # F8 / script reload: pick up edited modules
    import importlib

    for _m in (settings, export, job, result, messages, operator, panel):  # noqa: F821
        importlib.reload(_m)

import bpy  # noqa: E402

from . import export, job, messages, operator, panel, result, settings  # noqa: E402,F401

_classes = (settings.LucentPreferences, settings.LucentSceneSettings, operator.LUCENT_OT_render,
            panel.LUCENT_PT_render)


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.lucent = bpy.props.PointerProperty(type=settings.LucentSceneSettings)


def unregister():
    del bpy.types.Scene.lucent
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
