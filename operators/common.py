"""Shared by the operators: which objects they act on, and how they report."""

from ..scene.glass_objects import glass_objects, instanced_glass_message, is_glass


def selected_meshes(context):
    return [obj for obj in context.selected_objects if obj.type == "MESH"]


def selected_glass(context):
    return [obj for obj in context.selected_objects if is_glass(obj)]


def poll_selection(cls, context, need_facetized=False):
    if not context.selected_objects:
        cls.poll_message_set("Select the glass object first")
        return False
    found = selected_glass(context) if need_facetized else selected_meshes(context)
    if not found:
        cls.poll_message_set(
            "The selected glass is not facetized yet: run Facetize first" if need_facetized
            else "Select a mesh object: only meshes can be glass"
        )
        return False
    return True


def poll_scene_glass(cls, context):
    """The poll of operators that act on all glass of the scene."""
    if context.scene is None or not glass_objects(context.scene):
        instanced = instanced_glass_message(context.scene) if context.scene is not None else ""
        cls.poll_message_set(instanced or "No facetized glass in this scene: run Facetize first")
        return False
    return True


def poll_scene_camera(cls, context):
    """The render operators' poll: they render from the scene camera."""
    if context.scene is None or context.scene.camera is None:
        cls.poll_message_set("The scene needs a camera to render")
        return False
    return True


def end_modal(operator, context):
    """Close a modal operator's progress bar, timer and status text (they may be gone already)."""
    wm = context.window_manager
    wm.progress_end()
    if operator._timer is not None:
        wm.event_timer_remove(operator._timer)
        operator._timer = None
    if context.workspace is not None:
        context.workspace.status_text_set(None)
