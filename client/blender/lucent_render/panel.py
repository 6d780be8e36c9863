"""Render properties > Lucent: the job's settings and the button."""
import bpy

from . import settings


class LUCENT_PT_render(bpy.types.Panel):
    bl_label = "Lucent"
    bl_idname = "LUCENT_PT_render"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = context.scene.lucent
        server, _ = settings.preferences(context)
        layout.label(text=server, icon="URL")
        layout.prop(s, "mode")
        layout.prop(s, "stop")
        if s.stop == "SAMPLES":
            layout.prop(s, "samples")
        else:
            layout.prop(s, "seconds" if s.stop == "SECONDS" else "target_error")
            layout.prop(s, "samples", text="Sample cap")
        if s.mode != "raster":
            layout.prop(s, "max_depth")
            layout.prop(s, "adaptive")
            if s.adaptive:
                layout.prop(s, "adaptive_threshold")
                layout.prop(s, "adaptive_min_samples")
        layout.prop(s, "seed")
        if hasattr(s, "denoise"):
            layout.prop(s, "denoise")
        layout.prop(s, "priority")
        row = layout.row()
        row.scale_y = 1.4
        row.operator("lucent.render", icon="RENDER_STILL")
