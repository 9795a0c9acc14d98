"""Rendering an animation frame by frame on the main thread, reflections updated first.

This is the safe path for animations: Blender's own animation render runs
in a job thread, where GPU drawing would crash. Each frame is written under
a temporary name and renamed, so a cancelled or failed run leaves only whole
frames behind.
"""

import os

import bpy

from . import pipeline


def iter_render_frames(scene, frames, write=True):
    """Render frame by frame; yields (done, total, path or None) after each frame.

    Closing the iterator early (cancel) or an error stops between frames:
    the frames written so far stay, and the scene's current frame is restored.
    """
    frames = list(frames)
    original = scene.frame_current
    try:
        for done, frame in enumerate(frames, start=1):
            scene.frame_set(frame)
            pipeline.update_all(scene, bpy.context.evaluated_depsgraph_get())
            path = None
            if write:
                path = scene.render.frame_path(frame=frame)
                folder = os.path.dirname(path)
                if folder:
                    os.makedirs(folder, exist_ok=True)
                bpy.ops.render.render(write_still=False, scene=scene.name)
                image = bpy.data.images["Render Result"]
                temporary = path + ".partial" + os.path.splitext(path)[1]
                image.save_render(temporary, scene=scene)
                os.replace(temporary, path)
            yield done, len(frames), path
    finally:
        if scene.frame_current != original:
            scene.frame_set(original)


def render_frames(scene, frames, progress=None, write=True):
    """Render all frames in one go; returns the written paths. The current frame is restored."""
    written = []
    for done, total, path in iter_render_frames(scene, frames, write):
        if path is not None:
            written.append(path)
        if progress is not None:
            progress(done, total)
    return written
