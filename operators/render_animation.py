import os

import bpy

from ..render.gpu_context import GPUUnavailable
from ..scene import pipeline
from ..scene.glass_objects import glass_objects


def render_frames(scene, frames, progress=None, write=True):
    """Render frames on the main thread, updating reflections before each one.

    This is the safe path for animations: Blender's own animation render runs
    in a job thread, where GPU drawing would crash. Returns the written paths.
    """
    written = []
    for step, frame in enumerate(frames):
        scene.frame_set(frame)
        pipeline.update_all(scene, bpy.context.evaluated_depsgraph_get())
        path = scene.render.frame_path(frame=frame)
        if write:
            folder = os.path.dirname(path)
            if folder:
                os.makedirs(folder, exist_ok=True)
            bpy.ops.render.render(write_still=False, scene=scene.name)
            image = bpy.data.images["Render Result"]
            temporary = path + ".partial" + os.path.splitext(path)[1]
            image.save_render(temporary, scene=scene)
            os.replace(temporary, path)
            written.append(path)
        if progress is not None:
            progress(step + 1, len(frames))
    return written


class CURVED_GLASS_OT_render_animation(bpy.types.Operator):
    """Render the animation with reflections updated before every frame (safe with GPU reflections)"""

    bl_idname = "curved_glass.render_animation"
    bl_label = "Render Animation with Reflections"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        if context.scene is None or context.scene.camera is None:
            cls.poll_message_set("The scene needs a camera to render")
            return False
        return True

    def execute(self, context):
        scene = context.scene
        frames = range(scene.frame_start, scene.frame_end + 1, max(scene.frame_step, 1))
        if len(frames) == 0:
            self.report({"ERROR"}, "The scene's frame range is empty")
            return {"CANCELLED"}
        editing = [obj.name for obj in glass_objects(scene) if obj.mode == "EDIT"]
        if editing:
            self.report({"ERROR"}, f"'{editing[0]}' is in Edit Mode: switch to Object Mode to render its reflections")
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, len(frames))
        original = scene.frame_current
        try:
            written = render_frames(scene, frames, progress=lambda done, total: wm.progress_update(done))
        except (GPUUnavailable, pipeline.GlassError, OSError, RuntimeError) as error:
            self.report({"ERROR"}, f"Render stopped: {error}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
            scene.frame_set(original)
        self.report({"INFO"}, f"Rendered {len(written)} frames to {os.path.dirname(written[-1]) if written else ''}")
        return {"FINISHED"}


classes = (CURVED_GLASS_OT_render_animation,)
