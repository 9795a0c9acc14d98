"""Where in a pane's tile a change can show: the rectangle that world boxes' image covers.

A pane whose camera stands still, and in whose frustum only some objects
changed, needs drawing again only where their old and new bounds land: a
moving apple covers a few hundred of a tile's tens of thousands of texels,
and a software rasterizer (llvmpipe) pays for every fragment it draws. The
image of a box seen from in front of its camera lies inside the rectangle of
its eight corners' images (it is their convex hull), so the rectangle is
exact for what the box holds; a corner at or behind the camera's eye plane
has no such image, and the whole tile is drawn instead.
"""

import numpy as np

# Texels added on each side: a triangle edge on a texel's border may give that texel a fragment.
PAD = 1
# Corners this close to the eye plane (clip w) count as behind it: their image is not bounded.
MIN_W = 1e-9


def covered_rect(view_projection, tile, boxes, pad=PAD):
    """(x, y, width, height) of the tile's texels that the boxes' image may cover, in atlas texels.

    view_projection: the pane camera's 4x4 (world to clip space over the
    tile); tile: its core.atlas.Tile; boxes: (N, 8, 3) world corners. None:
    the whole tile (a corner at or behind the eye). A rectangle of no width
    or height: nothing of them lands in the tile.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 3)
    if not len(boxes):
        return (tile.x, tile.y, 0, 0)
    clip = np.concatenate((boxes, np.ones((len(boxes), 1))), axis=1) @ np.asarray(view_projection, np.float64).T
    w = clip[:, 3]
    if not np.all(w > MIN_W) or not np.isfinite(clip).all():
        return None
    ndc = clip[:, :2] / w[:, None]
    size = np.array((tile.width, tile.height), dtype=np.float64)
    texels = (ndc + 1.0) * 0.5 * size  # tile texels, 0 at its lower left corner
    low = np.clip(np.floor(texels.min(axis=0)) - pad, 0.0, size).astype(int)
    high = np.clip(np.ceil(texels.max(axis=0)) + pad, 0.0, size).astype(int)
    extent = np.maximum(high - low, 0)
    return (tile.x + int(low[0]), tile.y + int(low[1]), int(extent[0]), int(extent[1]))


def is_whole(rect, tile):
    """Whether a covered_rect is all of the tile (None counts as all of it)."""
    return rect is None or (rect[2] >= tile.width and rect[3] >= tile.height)
