"""The window a scene is shown in: updates of a scene run in its own window's context.

With two main windows showing two scenes, bpy.context.scene (in a timer, the
active window's) is not the scene a viewport navigated or an edit changed:
its update runs with that scene's window, so the depsgraph evaluated is the
one that window shows.
"""

import contextlib

import bpy


def scene_of(uid):
    """The scene whose session_uid is uid (how the viewers and Live's requests name scenes), or None: removed."""
    return next((scene for scene in bpy.data.scenes if scene.session_uid == uid), None)


def window_showing(scene):
    """A window showing scene, or None (background mode has none)."""
    manager = bpy.context.window_manager
    return next((w for w in manager.windows if w.scene == scene), None) if manager is not None else None


def scene_context(scene):
    """A context manager with the context of a window showing scene; None where no window shows it but the
    context's own scene is another (nothing to keep current there)."""
    window = window_showing(scene)
    if window is not None:
        return bpy.context.temp_override(window=window)
    return contextlib.nullcontext() if scene == bpy.context.scene else None
