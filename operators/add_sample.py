import bpy
from bpy.props import EnumProperty, FloatProperty

from .. import sample_scenes
from ..sample_scenes import SCENE_DESCRIPTIONS


def _sample_items(self, context):
    return [(name, name.replace("_", " ").title(), text) for name, text in SCENE_DESCRIPTIONS.items()]


class CURVED_GLASS_OT_add_sample(bpy.types.Operator):
    """Add one of the sample scenes (the paper's room with a curved window, or a glass façade)"""

    bl_idname = "curved_glass.add_sample"
    bl_label = "Add Glass Sample Scene"
    bl_options = {"REGISTER", "UNDO"}

    scene_name: EnumProperty(name="Scene", items=_sample_items)
    radius_cm: FloatProperty(name="Radius (cm)", description="Radius of the room's curved window; 0 is flat",
                             default=80.0, min=0.0)

    def execute(self, context):
        options = {}
        if self.scene_name == "paper_room":
            options["radius_cm"] = self.radius_cm if self.radius_cm > 0 else float("inf")
        try:
            sample_scenes.build(self.scene_name, context.scene, **options)
        except (ValueError, RuntimeError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Added the {self.scene_name.replace('_', ' ')} sample")
        return {"FINISHED"}


class VIEW3D_MT_curved_glass_samples(bpy.types.Menu):
    bl_idname = "VIEW3D_MT_curved_glass_samples"
    bl_label = "Glass Reflection Samples"

    def draw(self, context):
        layout = self.layout
        op = layout.operator(CURVED_GLASS_OT_add_sample.bl_idname, text="Paper Room (R = 80 cm)")
        op.scene_name, op.radius_cm = "paper_room", 80.0
        op = layout.operator(CURVED_GLASS_OT_add_sample.bl_idname, text="Paper Room (flat window)")
        op.scene_name, op.radius_cm = "paper_room", 0.0
        layout.operator(CURVED_GLASS_OT_add_sample.bl_idname, text="Glass Façade").scene_name = "facade"


classes = (CURVED_GLASS_OT_add_sample, VIEW3D_MT_curved_glass_samples)
