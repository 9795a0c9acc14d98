"""Updating reflections: every set of the scene for one eye, and frames drawn ahead for batch renders."""

import math
import os

import bpy

from ..core import frames_ahead

from . import image_alpha
from .draw import render_glass
from .errors import GlassError
from .eye import CAMERA, current_eye
from .glass_copies import separate_copies
from .glass_objects import EYE_KEY, glass_objects
from .glass_sets import drawing_order, glass_sets, read_settings, set_members
from .render_state import STATE
from .runtime import RUNTIME
from .upload import apply_frame

AHEAD_MEMORY_VARIABLE = "CGR_AHEAD_MEMORY_MB"


def update_glass(obj, scene, depsgraph, eye=None, for_render=False, **overrides):
    """Redraw the reflections of obj's glass set; returns obj's GlassStats.

    eye: the core.eye.Eye to draw for (current_eye when not given).
    overrides: SetSettings fields to replace for this update (culling, lod, dirty).
    """
    eye = current_eye(scene, depsgraph, for_render) if eye is None else eye
    glass = glass_objects(scene)  # scanned once: a façade has thousands of objects
    if separate_copies(scene, glass):  # a copied glass draws into an atlas of its own
        glass = glass_objects(scene)
    members = set_members(obj, scene, glass)
    settings = read_settings(members, scene, for_render).with_overrides(**overrides)
    return apply_frame(obj, scene, render_glass(obj, scene, depsgraph, eye, settings, glass, members), members)


def _report_error(members, error):
    for m in members:
        RUNTIME.stats_for(m.name).error = str(error)
    return {m.name: str(error) for m in members}


def iter_update_all(scene, depsgraph, scene_glass=None, for_render=False, fresh_images=False, **overrides):
    """Update each enabled glass set; yields (done, total, {name: error or None}) after each.

    The eye is worked out once for all sets (scene/eye.py): the scene camera's
    when for_render, else the viewer's as Scene.curved_glass.eye says.
    During a batch animation render the frames were drawn ahead of time (see
    prerender_frames): they are only uploaded here, which needs no GPU.
    scene_glass: glass_objects(scene), where the caller has it already.
    fresh_images (and for_render): images are read afresh, as a render reads them (scene/image_alpha.py).
    """
    if for_render or fresh_images:
        image_alpha.forget()
    frame = scene.frame_current
    # Scanned once for all sets: a façade has thousands of objects.
    glass = glass_objects(scene) if scene_glass is None else scene_glass
    if separate_copies(scene, glass):  # a copied glass draws into an atlas of its own
        glass = glass_objects(scene)
    sets = drawing_order(glass_sets(scene, glass))  # Viewport sets last: they show the others' atlases
    # Planning kept for sets that no longer exist (their first glass deleted or renamed) goes.
    firsts = {members[0].name for members in sets}
    for name in [name for name in RUNTIME.set_geometry if name not in firsts]:
        del RUNTIME.set_geometry[name]
    try:
        eye = current_eye(scene, depsgraph, for_render) if sets else None
    except GlassError as error:
        for done, members in enumerate(sets, start=1):
            yield done, len(sets), _report_error(members, error)
        return
    for done, members in enumerate(sets, start=1):
        obj = members[0]
        try:
            image = obj.curved_glass.image
            ahead = RUNTIME.prerendered.get((image.name if image else obj.name, frame))
            if ahead is not None:
                apply_frame(obj, scene, ahead, members)
            else:
                settings = read_settings(members, scene, for_render).with_overrides(**overrides)
                apply_frame(obj, scene, render_glass(obj, scene, depsgraph, eye, settings, glass, members), members)
            results = {m.name: None for m in members}
        except GlassError as error:
            results = _report_error(members, error)
        yield done, len(sets), results


def update_all(scene, depsgraph, scene_glass=None, for_render=False, **overrides):
    """Update every enabled glass set of the scene; returns {name: error or None}."""
    results = {}
    for _done, _total, finished in iter_update_all(scene, depsgraph, scene_glass, for_render, **overrides):
        results.update(finished)
    return results


def ahead_memory_bytes():
    """The memory a render's frames drawn ahead may take before the rest go to disk (core.frames_ahead).

    CGR_AHEAD_MEMORY_MB sets it (a render node with little memory); else core.frames_ahead.MEMORY_BYTES.
    """
    value = os.environ.get(AHEAD_MEMORY_VARIABLE, "").strip()
    if not value:
        return frames_ahead.MEMORY_BYTES
    try:
        megabytes = float(value)
    except ValueError:
        megabytes = -1.0
    if not (megabytes >= 0.0 and math.isfinite(megabytes)):
        print(f"curved_glass: {AHEAD_MEMORY_VARIABLE}={value!r} is not a number of megabytes; "
              f"using {frames_ahead.MEMORY_BYTES // 2**20}")
        return frames_ahead.MEMORY_BYTES
    return int(megabytes * 2**20)


def prerender_frames(scene, frames):
    """Draw the reflections of a frame range now, for the scene camera, for a render that follows.

    Blender's batch animation render leaves no GPU context between frames,
    so the frames are drawn while one exists (when the render starts) and
    each is uploaded when its frame comes. They are kept in RUNTIME.prerendered,
    on disk past the memory budget (core.frames_ahead). Returns how many
    frames were drawn; it stops early, with a warning, where the disk too
    runs short.
    """
    original, subframe = scene.frame_current, scene.frame_subframe
    separate_copies(scene)  # a copied glass draws into an atlas of its own
    ahead = RUNTIME.prerendered
    ahead.clear()
    ahead.memory_bytes = ahead_memory_bytes()
    done = 0
    try:
        for frame in frames:
            # The current frame at its subframe: a script's still render there shows that moment.
            scene.frame_set(frame, subframe=subframe if frame == original else 0.0)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            eye = current_eye(scene, depsgraph, for_render=True)
            keys = []
            for members in glass_sets(scene):
                result = render_glass(members[0], scene, depsgraph, eye, read_settings(members, scene, for_render=True),
                                      members=members)
                keys.append((result.image_name, frame))
                if not ahead.put(keys[-1], result):
                    break
            else:
                done += 1
                continue
            for key in keys:  # a frame with some sets drawn is not kept: each frame shows one moment
                ahead.discard(key)
            print(f"curved_glass: reflections drawn ahead for {done} frames only (disk: under "
                  f"{frames_ahead.DISK_RESERVE // 2**20} MiB would be left in {ahead.spill_folder}); "
                  "render longer animations with `--command curved_glass render` or bake them")
            break
    finally:
        scene.frame_set(original, subframe=subframe)
    return done


def upload_prerendered(scene):
    """Upload the frames drawn ahead for the frame rendered (no GPU needed); returns how many sets.

    While a frame renders, the render's own frame (STATE.render_frame): the time steps of its motion blur
    change the scene's frame too, and EEVEE showed the last frame's reflection in half of them, a double
    exposure. Between frames, the current frame.
    """
    frame = STATE.render_frame if STATE.render_frame is not None else scene.frame_current
    uploaded = 0
    for members in glass_sets(scene):
        image = members[0].curved_glass.image
        ahead = RUNTIME.prerendered.get((image.name if image else members[0].name, frame))
        if ahead is not None:
            apply_frame(members[0], scene, ahead)
            uploaded += 1
    return uploaded


def shows_viewer_eye(scene):
    """Whether any atlas of the scene was last drawn for a viewport's eye (a render must redraw it)."""
    return any(obj.curved_glass.image is not None and obj.curved_glass.image.get(EYE_KEY) not in (None, CAMERA)
               for obj in glass_objects(scene))
