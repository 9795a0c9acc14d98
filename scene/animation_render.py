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

from ..core.safe_write import with_suffix, write_then_rename
from . import persistent_data, renderers, viewer
from .errors import GlassError
from .render_state import STATE
from .runtime import RUNTIME
from .update import update_all


def frame_path(scene, frame, folder=None):
    """Where a frame goes: the scene's output path, or a file of that name in folder."""
    path = scene.render.frame_path(frame=frame)
    return os.path.join(folder, os.path.basename(path)) if folder else path


def view_suffixes(scene):
    """What the files of a frame may add to its name: nothing, and in a multiview render each view's suffix.

    Which are written depends on the Blender version and the views' format (a file per view, one stereo
    file, or one file where a single view is on), so the caller keeps whichever are.
    """
    if not scene.render.use_multiview:
        return ("",)
    return ("", *(view.file_suffix for view in scene.render.views if view.use))


def save_render(scene, path):
    """Write the Render Result to path (and the views' files a multiview render makes), whole or not at all."""
    image = bpy.data.images["Render Result"]
    suffixes = view_suffixes(scene)

    def save(temporary):
        try:
            image.save_render(temporary, scene=scene)
        except RuntimeError:
            # Blender writes a multiview render's views to files of their own, then says the file without
            # a view was not saved.
            if not any(os.path.exists(with_suffix(temporary, s)) for s in suffixes[1:]):
                raise

    write_then_rename(path, save, suffixes)


def say(note):
    print(f"curved_glass: {note}")


def iter_render_frames(scene, frames, write=True, folder=None, note=say):
    """Render frame by frame; yields (done, total, path or None) after each frame.

    Closing the iterator early (cancel) or an error stops between frames:
    the frames written so far stay, and the scene's current frame is restored.
    A set whose reflections cannot be drawn stops the render with its GlassError
    (its frame would show them stale); note(text) hears each other note once.
    """
    frames = list(frames)
    original = scene.frame_current
    STATE.rendering_with_reflections = True
    RUNTIME.render_progress = (0, len(frames))
    said = set()
    try:
        with persistent_data.off_while_rendering(scene, note):
            for done, frame in enumerate(frames, start=1):
                scene.frame_set(frame)  # the live handlers wait: the one update per frame is this
                results = update_all(scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
                failed = [error for error in results.values() if error]
                if failed:
                    raise GlassError(f"frame {frame}: {failed[0]}")
                for text in renderers.notes(results):
                    if text not in said:
                        said.add(text)
                        note(text)
                path = None
                if write:
                    path = frame_path(scene, frame, folder)
                    bpy.ops.render.render(write_still=False, scene=scene.name)
                    save_render(scene, path)
                RUNTIME.render_progress = (done, len(frames))
                yield done, len(frames), path
    finally:
        STATE.rendering_with_reflections = False
        RUNTIME.render_progress = None
        if scene.frame_current != original:
            scene.frame_set(original)
        viewer.redraw_for_viewer()


def render_frames(scene, frames, progress=None, write=True, folder=None, note=say):
    """Render all frames in one go; returns the written paths. The current frame is restored."""
    written = []
    for done, total, path in iter_render_frames(scene, frames, write, folder, note):
        if path is not None:
            written.append(path)
        if progress is not None:
            progress(done, total)
    return written


def frames_phrase(count):
    return f"{count} frame" + ("" if count == 1 else "s")
