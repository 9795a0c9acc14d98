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


def _box_rects(view_projection, tile, boxes, pad):
    """Each box's tile-texel rectangle: (low (N, 2), high (N, 2), bounded (N,)), high exclusive, in the tile."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 8, 3)
    clip = np.concatenate((boxes, np.ones(boxes.shape[:2] + (1,))), axis=2) @ np.asarray(view_projection, np.float64).T
    w = clip[..., 3]
    bounded = (w > MIN_W).all(axis=1) & np.isfinite(clip).all(axis=(1, 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        texels = (clip[..., :2] / w[..., None] + 1.0) * 0.5 * (tile.width, tile.height)  # 0 at the lower left
    size = np.array((tile.width, tile.height), dtype=np.float64)
    texels = np.where(bounded[:, None, None], texels, 0.0)
    low = np.clip(np.floor(texels.min(axis=1)) - pad, 0.0, size).astype(int)
    high = np.clip(np.ceil(texels.max(axis=1)) + pad, 0.0, size).astype(int)
    return low, np.maximum(high, low), bounded


def covered_rect(view_projection, tile, boxes, pad=PAD):
    """(x, y, width, height) of the tile's texels that the boxes' image may cover, in atlas texels.

    view_projection: the pane camera's 4x4 (world to clip space over the
    tile); tile: its core.atlas.Tile; boxes: (N, 8, 3) world corners. None:
    the whole tile (a corner at or behind the eye). A rectangle of no width
    or height: nothing of them lands in the tile.
    """
    low, high, bounded = _box_rects(view_projection, tile, boxes, pad)
    if not bounded.all():
        return None
    covers = (high > low).all(axis=1)
    if not covers.any():
        return (tile.x, tile.y, 0, 0)
    low, high = low[covers].min(axis=0), high[covers].max(axis=0)
    return (tile.x + int(low[0]), tile.y + int(low[1]), int(high[0] - low[0]), int(high[1] - low[1]))


def meeting(view_projection, tile, boxes, rect, pad=PAD):
    """(N,) bool: whether each box's image may land in rect (x, y, width, height, in atlas texels) of the tile."""
    low, high, bounded = _box_rects(view_projection, tile, boxes, pad)
    start = np.array((rect[0] - tile.x, rect[1] - tile.y))
    end = start + (rect[2], rect[3])
    return ~bounded | ((low < end) & (high > start)).all(axis=1)


def is_whole(rect, tile):
    """Whether a covered_rect is all of the tile (None counts as all of it)."""
    return rect is None or (rect[2] >= tile.width and rect[3] >= tile.height)
