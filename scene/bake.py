"""Baking reflections to image sequences, so a render farm needs no GPU work.

Each frame's atlas is written as <set>_<frame>.exr (linear) or .png (sRGB
encoded), first under a hidden temporary name and then renamed, so an
interrupted bake never leaves a half-written frame. Every frame is drawn in
full (no dirty tracking, culling or level of detail), so it depends only on
that frame's scene: any chunk of a frame range bakes to the same files as
the whole range. When the bake finishes, the glass material reads the
sequence and live updates are turned off, so any machine renders the file
with any engine, without this add-on's GPU drawing.

With the WINDOW projection the texture coordinates of planar facets do not
depend on the eye, so one set of UVs serves every baked frame even when the
camera moves. With PAPER they follow the eye; baking then needs a still camera.
The curvature correction's coordinates follow the eye and the scene, frame by
frame, and a UV map cannot be animated: a bake switches it to Flat Panes
(see corrected_glass), so the baked frames and the UVs agree. Exact glass
keeps its setting: its image follows the eye and the scene, but its
coordinates map each pane onto its rectangle, the same every frame
(core.exact.rectangle_coordinates), so its frames bake as any other set's do.
"""

import os
import re

import bpy
import numpy as np

from .. import compat
from ..core.safe_write import write_then_rename
from . import material
from .draw import render_glass
from .eye import current_eye
from .glass_sets import drawing_order, glass_sets, read_settings
from .upload import apply_frame
from .glass_objects import BAKE_KEY, in_edit_mode


class BakeError(Exception):
    pass


def sanitize(name):
    """A file name part from a datablock name: no separators, no dots first."""
    cleaned = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")
    return cleaned[:80] or "glass"


def _linear_to_srgb(x):
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def _write_atlas(pixels, path, file_format):
    """Write float linear pixels to path, via a temporary name beside it."""
    height, width = pixels.shape[:2]
    exr = file_format == "OPEN_EXR"
    image = bpy.data.images.new("CGR bake frame", width, height, alpha=True, float_buffer=exr)
    try:
        data = pixels.copy()
        if exr:
            image.colorspace_settings.name = compat.linear_colorspace()
        else:
            data[..., :3] = _linear_to_srgb(data[..., :3])
        image.pixels.foreach_set(data.ravel())

        def save(temporary):
            if exr:
                _save_linear_exr(image, temporary)
            else:
                image.filepath_raw = temporary
                image.file_format = file_format
                image.save()

        write_then_rename(path, save)
    except (RuntimeError, OSError) as error:
        raise BakeError(f"could not write {path}: {error}") from None
    finally:
        bpy.data.images.remove(image)


def _save_linear_exr(image, path):
    """Write a float image's own linear values into a 32-bit EXR.

    image.save() writes display-encoded values into an EXR (measured with bpy
    4.2, 4.5 and 5.3: 0.25 linear reads back as 0.537, or 1.46 in 5.3), so a
    baked render came out brighter than the live one. A render save through a
    scratch scene with the Standard view writes the pixels unchanged, and
    leaves the user's scene settings alone.
    """
    scratch = bpy.data.scenes.new("CGR bake EXR")
    try:
        settings = scratch.render.image_settings
        settings.file_format = "OPEN_EXR"
        settings.color_mode = "RGBA"
        settings.color_depth = "32"
        settings.exr_codec = "ZIP"
        scratch.view_settings.view_transform = "Standard"
        scratch.view_settings.look = "None"
        scratch.view_settings.exposure = 0.0
        scratch.view_settings.gamma = 1.0
        image.save_render(path, scene=scratch)
    finally:
        bpy.data.scenes.remove(scratch)


def check_output(folder):
    """The output folder, made where it is missing (as the CLI, farm jobs and renders make theirs)."""
    folder = os.path.realpath(folder)
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as error:
        raise BakeError(f"cannot make the output folder {folder}: {error.strerror or error}") from None
    if not os.access(folder, os.W_OK):
        raise BakeError(f"the output folder {folder} is not writable")
    return folder


def corrected_glass(scene):
    """Names of the glass a bake would switch from Follow Curve to Flat Panes."""
    return [m.name for members in glass_sets(scene) if read_settings(members, scene).corrected for m in members]


def iter_bake(scene, frames, folder, file_format="OPEN_EXR"):
    """Bake frame by frame; yields (done, total) and finally switches the material.

    Stopping the iteration early (cancel) leaves only whole frames written and
    the scene as it was, apart from the current frame being restored.
    """
    frames = list(frames)
    if not frames:
        raise BakeError("the frame range is empty")
    if file_format not in ("OPEN_EXR", "PNG"):
        raise BakeError(f"unknown format {file_format!r}; use OPEN_EXR or PNG")
    folder = check_output(folder)
    sets = drawing_order(glass_sets(scene))  # Viewport sets last: they show the others' atlases
    if not sets:
        raise BakeError("the scene has no facetized glass to bake")
    editing = in_edit_mode([m for members in sets for m in members])
    if editing:
        raise BakeError(f"'{editing}' is in Edit Mode: switch to Object Mode to bake its reflections")
    extension = ".exr" if file_format == "OPEN_EXR" else ".png"
    original = scene.frame_current
    written = {}
    # Follow Curve's coordinates are a UV map, which cannot be animated; Exact's stay the same every frame.
    corrected = [m for members in sets if read_settings(members, scene).corrected for m in members]
    for member in corrected:
        member.curved_glass.correction = "NONE"
    finished = False
    try:
        for done, frame in enumerate(frames, start=1):
            scene.frame_set(frame)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            eye = current_eye(scene, depsgraph, for_render=True)  # a bake is for renders: the scene camera's
            for members in sets:
                result = render_glass(members[0], scene, depsgraph, eye, read_settings(members, scene, for_render=True),
                                      members=members, dirty=False, culling=False, lod=False)
                apply_frame(members[0], scene, result)
                base = sanitize(result.image_name)
                path = os.path.join(folder, f"{base}_{frame:04d}{extension}")
                _write_atlas(result.pixels, path, file_format)
                written.setdefault(result.image_name, []).append(path)
            yield done, len(frames)
        finished = True
    finally:
        if not finished:
            # Cancelled or failed: the glass keeps its setting; what was baked is whole frames.
            for member in corrected:
                member.curved_glass.correction = "VERTEX"
        scene.frame_set(original)
    for members in sets:
        paths = written.get(members[0].curved_glass.image.name)
        if paths:
            use_sequence(members, paths[0], max(frames), file_format)
    scene.curved_glass.live = False


def use_sequence(members, first_path, last_frame, file_format):
    """Point the set's glass material at a baked sequence (frame number = file number)."""
    sequence = bpy.data.images.load(first_path, check_existing=True)
    sequence.source = "SEQUENCE"
    sequence.colorspace_settings.name = compat.linear_colorspace() if file_format == "OPEN_EXR" else "sRGB"
    sequence[BAKE_KEY] = members[0].name
    mat = members[0].curved_glass.material
    node = mat.node_tree.nodes.get(material.IMAGE_NODE) if mat is not None else None
    if node is None:
        raise BakeError("the glass material was changed by hand: facetize the glass again")
    node.image = sequence
    material.play_sequence(node, last_frame)


def bake_sequence(scene, frames, folder, file_format="OPEN_EXR", progress=None):
    """Bake a frame range in one go; returns the list of frames baked."""
    baked = []
    for done, total in iter_bake(scene, frames, folder, file_format):
        baked.append(done)
        if progress is not None:
            progress(done, total)
    return baked


def relative_sequence_paths():
    """Point every baked sequence at its files relative to the open .blend.

    Saved elsewhere with relative_remap, Blender re-bases them on the saved
    file's folder along with the scene's other relative paths (its textures):
    the bake folder and the baked .blend can then be moved together (to a
    farm's shared storage). (Made relative to the saved file's folder and
    saved without the remap, the textures' paths were left pointing from the
    wrong folder: a newcomer run's baked .blend lost its textures.)
    """
    for image in bpy.data.images:
        if BAKE_KEY in image.keys():
            image.filepath = bpy.path.relpath(bpy.path.abspath(image.filepath))
