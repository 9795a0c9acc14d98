"""What changed since the last Exact search, and which texels of the glass's image to search again.

The pane images are compared texel for texel with those the last search
read (changed_rects); within a changed pane, only the texels whose rays'
boxes (core.exact_reuse) meet what changed are drawn (drawn_rects), inside
one scissor rectangle per pane: llvmpipe pays for every fragment drawn,
even one the pass's own test sends back at once.
"""

import numpy as np

from ..core import exact_reuse
from ..render import exact_pass


def texels_differ(a, b):
    """(H, W) bool: the texels of two (H, W, 4) float32 images that differ in any channel."""
    # The four channels' flags read as one 32-bit word: any() over an axis of 4 costs 20 times more.
    return np.not_equal(a, b).view(np.uint32)[..., 0] != 0


def _mask_box(mask):
    """(x0, y0, x1, y1), ends exclusive, of the True texels of an (H, W) mask, or None where there are none."""
    columns, lines = np.nonzero(mask.any(axis=0))[0], np.nonzero(mask.any(axis=1))[0]
    if not len(columns):
        return None
    return int(columns[0]), int(lines[0]), int(columns[-1]) + 1, int(lines[-1]) + 1


def changed_rects(atlas_pixels, earlier_atlas, views, groups, kept_rows):
    """{group: exact_pass's rectangle of what changed in its pane image} of the groups to search again.

    A group whose row is new (kept_rows: those that are not) is searched
    everywhere; one whose pane image is the same as before, not at all.
    """
    out = {}
    for g in groups:
        if g not in kept_rows:
            out[g] = exact_pass.EVERYWHERE
            continue
        t = views[g].tile
        window = (slice(t.y, t.y + t.height), slice(t.x, t.x + t.width))  # the groups' tiles alone: few redrawn
        box = _mask_box(texels_differ(atlas_pixels[window], earlier_atlas[window]))
        if box is not None:
            out[g] = (t.x + box[0], t.y + box[1], t.x + box[2], t.y + box[3])
    return out


def tile_rays(surface, quads, group, tile):
    """(points, normals) (N, 3) of a tile's texels, row by row, as the search reads them.

    The glass's own point and normal where it lies (the normal padded into
    the gutter), the tile quad's point on the pane's plane and its normal
    elsewhere, as the pass's fragments interpolate them.
    """
    q = int(np.nonzero(quads.group == group)[0][0])
    p0, p1, _p2, p3 = quads.pos[q].astype(np.float64)
    fx = (np.arange(tile.width) + 0.5) / tile.width
    fy = (np.arange(tile.height) + 0.5) / tile.height
    plane = p0 + fx[None, :, None] * (p1 - p0) + fy[:, None, None] * (p3 - p0)
    window = (slice(tile.y, tile.y + tile.height), slice(tile.x, tile.x + tile.width))
    points, normals = surface.points[window], surface.normals[window]
    on_glass, padded = points[..., 3:] > 0.5, normals[..., 3:] > 0.5
    return (np.where(on_glass, points[..., :3], plane).reshape(-1, 3),
            np.where(padded, normals[..., :3], quads.nor[q].astype(np.float64)).reshape(-1, 3))


def drawn_rects(search, boxes, rows, surface, quads, views, eye_location):
    """{group: (x, y, width, height)} of the texels to draw for each group of search, leaving out groups with none.

    search: {group: exact_pass's changed rectangle}. boxes: {group: (row
    bytes, core.exact_reuse.ray_boxes of its tile)}, filled here for the
    groups that need them and kept while the eye stands still.
    """
    out = {}
    for g, rect in search.items():
        t = views[g].tile
        if rect == exact_pass.EVERYWHERE:
            out[g] = (t.x, t.y, t.width, t.height)
            continue
        row_key = rows[g].tobytes()
        entry = boxes.get(g)
        if entry is None or entry[0] != row_key:
            points, normals = tile_rays(surface, quads, g, t)
            entry = boxes[g] = (row_key, exact_reuse.ray_boxes(rows[g], points, normals, eye_location))
        box = _mask_box(exact_reuse.stale(entry[1], rect).reshape(t.height, t.width))
        if box is not None:
            out[g] = (t.x + box[0], t.y + box[1], box[2] - box[0], box[3] - box[1])
    return out
