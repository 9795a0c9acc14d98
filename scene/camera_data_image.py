"""The Exact curvature's per-pane data: one small float image per glass set.

One row per facet of the set (the members' facets one after another; each
member's first row is its "cgr_facet_offset" custom property), core.exact's
row layout: the pane camera's projection to the atlas, its location and mean
depth, the tile's clamp rectangle. The mesh keeps only static attributes
(facet_index), so a bake can store these rows as an image sequence.
"""

import bpy
import numpy as np

from ..core import exact
from . import exact_material
from .exact_material import DATA_KEY
from .exact_nodes import OFFSET_PROPERTY
from .glass_objects import ATLAS_KEY
from .runtime import RUNTIME


def scene_bounds(depsgraph, skip):
    """World bounds (min, max) of everything a pane can reflect (skip: names left out), or None."""
    corners = []
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in {"MESH", "CURVE", "SURFACE", "META", "FONT", "CURVES", "POINTCLOUD", "VOLUME"}:
            continue
        original = obj.original if obj.original else obj
        if original.name in skip:
            continue
        box = np.array([tuple(c) for c in obj.bound_box], dtype=np.float64)
        matrix = np.array(inst.matrix_world, dtype=np.float64)
        corners.append(box @ matrix[:3, :3].T + matrix[:3, 3])
    if not corners:
        return None
    every = np.concatenate(corners)
    every = every[np.isfinite(every).all(axis=1)]
    return (every.min(axis=0), every.max(axis=0)) if len(every) else None


def data_image_name(atlas):
    return f"{atlas.name} Exact Data"


def _data_image(atlas, rows):
    name = data_image_name(atlas)
    image = bpy.data.images.get(name)
    if image is not None and tuple(image.size) != (exact.DATA_WIDTH, rows):
        image.scale(exact.DATA_WIDTH, rows)
    if image is None:
        image = bpy.data.images.new(name, exact.DATA_WIDTH, rows, alpha=True, float_buffer=True)
        image[DATA_KEY] = atlas.name
        # Packed on save with the atlases (handlers.on_save), so a saved file renders anywhere.
        image[ATLAS_KEY] = atlas.name
    # Matrices and positions, read as stored: no colour transform, no alpha
    # mixed into colour, full 32-bit floats on the GPU too.
    if image.get(ATLAS_KEY) is None:  # made before data images carried it
        image[ATLAS_KEY] = atlas.name
    if image.colorspace_settings.name != "Non-Color":
        image.colorspace_settings.name = "Non-Color"
    if image.alpha_mode != "CHANNEL_PACKED":
        image.alpha_mode = "CHANNEL_PACKED"
    if image.use_half_precision:
        image.use_half_precision = False
    return image


def prepare_atlas(atlas):
    """The atlas's alpha holds the view depth: kept apart from colour, at full precision."""
    if atlas.alpha_mode != "CHANNEL_PACKED":
        atlas.alpha_mode = "CHANNEL_PACKED"
    if atlas.use_half_precision:
        atlas.use_half_precision = False


def member_rows(members, frame_cameras, taus, width, height):
    """The data image rows: one per facet of each member, in member order; and each member's offset."""
    by_group = {group: (camera, tile) for group, camera, tile in frame_cameras}
    rows, offsets = [], []
    for member in members:
        offsets.append(len(rows))
        items = member.curved_glass.facet_data
        groups = np.empty(len(items), dtype=np.int32)
        items.foreach_get("group", groups)
        for group in groups.tolist():
            placed = by_group.get(group)
            if placed is None:
                rows.append(None)
                continue
            camera, tile = placed
            rows.append(exact.pane_row(camera, tile, width, height, taus.get(group, camera.near)))
    return rows, offsets


def apply(members, material, atlas, frame):
    """Write the set's data image and switch its material to the Exact search (or back, when no member uses it).

    frame: the set's GlassFrame (scene/glass_frame.py), before its pixels are uploaded. A frame
    drawn without depth (the engine fallback, which renders each camera with
    the render engine) gets SKY_DEPTH in its alpha: every ray then reads its
    vanishing point, a reflection of the surroundings at infinity, never a
    depth of 1.
    """
    if material is None or atlas is None:
        return None
    if not frame.exact:
        exact_material.configure(material, atlas, None, 1, False)
        return None
    taus = frame.exact_taus
    if taus is None:
        frame.pixels[..., 3] = exact.SKY_DEPTH
        taus = {}
    prepare_atlas(atlas)
    width, height = atlas.size
    rows, offsets = member_rows(members, frame.cameras, taus, width, height)
    image = _data_image(atlas, max(len(rows), 1))
    for member, offset in zip(members, offsets):
        if member.get(OFFSET_PROPERTY) != offset:
            if offset or OFFSET_PROPERTY in member:
                member[OFFSET_PROPERTY] = offset
    pixels = exact.data_pixels(rows)
    image.pixels.foreach_set(pixels.ravel())
    image.update()
    exact_material.configure(material, atlas, image, len(pixels), True)
    return image


def depth_into_alpha(pixels, timings, views):
    """Write the drawn views' view depth into the atlas alpha (SKY_DEPTH where there is no depth buffer)."""
    read = timings.extra.pop("depth", None)
    for view in views:
        t = view.tile
        block = pixels[t.y:t.y + t.height, t.x:t.x + t.width]
        if read is None:
            # No depth (the Viewport draw mode, the engine fallback): every ray
            # reads its vanishing point, a reflection of the surroundings at infinity.
            block[..., 3] = exact.SKY_DEPTH
        else:
            x0, y0, depth = read
            block[..., 3] = exact.view_depth(depth[t.y - y0:t.y - y0 + t.height, t.x - x0:t.x - x0 + t.width],
                                             view.camera.near, view.camera.far)
    return pixels


def pane_taus(pixels, placed):
    """tau per group: the mean distance from the pane to what its tile shows."""
    return {group: exact.mean_distance(pixels[t.y:t.y + t.height, t.x:t.x + t.width, 3], camera.near)
            for group, camera, t in placed}


def data_pixels_of(members):
    """The set's data image pixels (rows, DATA_WIDTH, 4), or None when the set has none."""
    atlas = members[0].curved_glass.image
    image = bpy.data.images.get(data_image_name(atlas)) if atlas is not None else None
    if image is None:
        return None
    width, height = image.size
    out = np.empty(width * height * 4, dtype=np.float32)
    image.pixels.foreach_get(out)
    return out.reshape(height, width, 4)


def load_sequence(first_path, key, bake_key, owner):
    """A baked Exact sequence (atlas or data): raw floats, alpha apart, full precision."""
    sequence = bpy.data.images.load(first_path, check_existing=True)
    sequence.source = "SEQUENCE"
    # Written raw (bake._write_atlas(raw=True)): the colour is scene-linear as stored.
    sequence.colorspace_settings.name = "Non-Color"
    if key == DATA_KEY:
        sequence[DATA_KEY] = owner
    sequence.alpha_mode = "CHANNEL_PACKED"
    sequence.use_half_precision = False
    sequence[bake_key] = owner
    return sequence


def leftovers(obj):
    """What Exact made for obj's glass, by name: (material, atlas); obj's facet offset goes now."""
    if OFFSET_PROPERTY in obj:
        del obj[OFFSET_PROPERTY]
    settings = obj.curved_glass
    return (settings.material.name if settings.material is not None else None,
            settings.image.name if settings.image is not None else None)


def remove_leftovers(names):
    """Once the set's material and atlas are gone (clear_glass removed them), their Exact groups and data go too."""
    material_name, atlas_name = names
    if material_name is not None and bpy.data.materials.get(material_name) is None:
        prefix = f"{exact_material.GROUP_NODE} {material_name}"
        # The search group first: it holds the step groups, which hold the evaluation group.
        for suffix in ("", " Secant", " Linear", " Eval"):
            group = bpy.data.node_groups.get(prefix + suffix)
            if group is not None and group.users == 0:
                bpy.data.node_groups.remove(group)
    if atlas_name is None:
        return
    atlas = bpy.data.images.get(atlas_name)
    # The groups held the atlas too: clear_glass left it for them. Now nobody uses it, it goes as clear_glass's would.
    if atlas is not None and atlas.users == 0 and atlas.get(ATLAS_KEY) is not None:
        RUNTIME.previous.pop(atlas.name, None)
        bpy.data.images.remove(atlas)
        atlas = None
    if atlas is None:
        image = bpy.data.images.get(f"{atlas_name} Exact Data")
        if image is not None and image.users == 0:
            bpy.data.images.remove(image)
