import time

import bpy

from ..render.gpu_context import GPUUnavailable
from ..scene import renderers
from ..scene.glass_sets import glass_sets
from ..scene.update import iter_update_all
from ..scene.glass_objects import glass_objects, in_edit_mode, instanced_glass_message
from . import common


class CURVED_GLASS_OT_update(bpy.types.Operator):
    """Redraw the reflections of all glass in the scene, for the current frame and camera"""

    bl_idname = "curved_glass.update"
    bl_label = "Update Reflections"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return common.poll_scene_glass(cls, context)

    def execute(self, context):
        scene = context.scene
        if not glass_objects(scene):
            self.report({"ERROR"}, instanced_glass_message(scene) or "No facetized glass in this scene: run Facetize first")
            return {"CANCELLED"}
        editing = in_edit_mode(glass_objects(scene))
        if editing:
            self.report({"ERROR"}, f"'{editing}' is in Edit Mode: switch to Object Mode to update its reflections")
            return {"CANCELLED"}
        start = time.perf_counter()
        wm = context.window_manager
        results = {}
        wm.progress_begin(0, max(1, len(glass_sets(scene))))
        try:
            for done, _total, finished in iter_update_all(scene, context.evaluated_depsgraph_get(), fresh_images=True):
                results.update(finished)
                wm.progress_update(done)
        except GPUUnavailable as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        scene.curved_glass.last_update_ms = (time.perf_counter() - start) * 1000.0
        for note in renderers.notes(name for name, error in results.items() if not error):
            self.report({"WARNING"}, note)
        failed = {name: error for name, error in results.items() if error}
        if failed and len(failed) == len(results):
            self.report({"ERROR"}, "; ".join(dict.fromkeys(failed.values())))
            return {"CANCELLED"}
        for error in failed.values():
            self.report({"WARNING"}, error)
        self.report({"INFO"}, f"Updated {len(results) - len(failed)} glass object(s) "
                              f"in {scene.curved_glass.last_update_ms:.0f} ms")
        return {"FINISHED"}


classes = (CURVED_GLASS_OT_update,)
