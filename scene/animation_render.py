"""Rendering frames on the main thread with the scene camera's reflections drawn first.

This is the safe path for renders in the UI: Blender's own F12 and animation
renders run in a job thread, where GPU drawing would crash. Each frame's
reflections are drawn once, for the scene camera (whatever eye a viewport
uses meanwhile; live updates wait), and written under a temporary name and
renamed, so a cancelled or failed run leaves only whole frames behind.
Afterwards the viewer's reflections come back.
"""

import os

import bpy

from ..core.safe_write import write_then_rename
from . import viewer
from .render_state import STATE
from .runtime import RUNTIME
from .update import update_all


def frame_path(scene, frame, folder=None):
    """Where a frame goes: the scene's output path, or a file of that name in folder."""
    path = scene.render.frame_path(frame=frame)
    return os.path.join(folder, os.path.basename(path)) if folder else path


def iter_render_frames(scene, frames, write=True, folder=None):
    """Render frame by frame; yields (done, total, path or None) after each frame.

    Closing the iterator early (cancel) or an error stops between frames:
    the frames written so far stay, and the scene's current frame is restored.
    """
    frames = list(frames)
    original = scene.frame_current
    STATE.rendering_with_reflections = True
    RUNTIME.render_progress = (0, len(frames))
    try:
        for done, frame in enumerate(frames, start=1):
            scene.frame_set(frame)  # the live handlers wait: the one update per frame is this
            update_all(scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
            path = None
            if write:
                path = frame_path(scene, frame, folder)
                bpy.ops.render.render(write_still=False, scene=scene.name)
                image = bpy.data.images["Render Result"]
                write_then_rename(path, lambda temporary: image.save_render(temporary, scene=scene))
            RUNTIME.render_progress = (done, len(frames))
            yield done, len(frames), path
    finally:
        STATE.rendering_with_reflections = False
        RUNTIME.render_progress = None
        if scene.frame_current != original:
            scene.frame_set(original)
        viewer.redraw_for_viewer()


def render_frames(scene, frames, progress=None, write=True, folder=None):
    """Render all frames in one go; returns the written paths. The current frame is restored."""
    written = []
    for done, total, path in iter_render_frames(scene, frames, write, folder):
        if path is not None:
            written.append(path)
        if progress is not None:
            progress(done, total)
    return written


def frames_phrase(count):
    return f"{count} frame" + ("" if count == 1 else "s")
