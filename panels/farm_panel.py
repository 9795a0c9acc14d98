"""The Farm box under the Glass tab: settings of scene.curved_glass_farm and Write.

draw() only reads properties; what the last Write did is stored on them.
"""

import textwrap

import bpy

# The id, not the class: glass_panel.py need not be imported for it.
PARENT_PANEL = "CURVED_GLASS_PT_main"
LINE_WIDTH = 42


class CURVED_GLASS_PT_farm(bpy.types.Panel):
    bl_idname = "CURVED_GLASS_PT_farm"
    bl_label = "Farm"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Glass"
    bl_parent_id = PARENT_PANEL
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        settings = context.scene.curved_glass_farm
        layout.prop(settings, "engine")
        layout.prop(settings, "use_scene_range")
        row = layout.row(align=True)
        row.enabled = not settings.use_scene_range
        row.prop(settings, "frame_start")
        row.prop(settings, "frame_end")
        layout.prop(settings, "chunk_size")
        layout.prop(settings, "directory")
        layout.operator("curved_glass.write_farm_job", icon="EXPORT")
        if settings.last_folder:
            box = layout.box()
            box.label(text=f"Written: {settings.last_folder}", icon="CHECKMARK")
            for line in textwrap.wrap(settings.last_next_steps, LINE_WIDTH):
                box.label(text=line)
        else:
            layout.label(text="Bakes once, then renders the baked file in chunks", icon="INFO")


classes = (CURVED_GLASS_PT_farm,)

register, unregister = bpy.utils.register_classes_factory(classes)
