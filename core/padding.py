"""Texture padding: the texels of a tile off the glass take the value of the nearest glass texel of that tile.

Exact's search runs on every texel of a pane's tile, since the material's
filter reaches the texels beside the glass. Those texels lie on the pane's
plane; given the nearest glass texel's smooth normal, their reflections
carry the curved glass's on past the pane's edge instead of switching to
the flat pane's there. The map is worked out once per glass and layout.
"""

import numpy as np


def _fill_along(source, label, axis):
    """source (H, W) int with each -1 replaced by the nearest entry >= 0 along axis in the same tile (label)."""
    a = np.moveaxis(source, axis, -1)
    lab = np.moveaxis(label, axis, -1)
    n = a.shape[-1]
    at = np.broadcast_to(np.arange(n), a.shape)
    have = a >= 0
    left = np.maximum.accumulate(np.where(have, at, -1), axis=-1)
    right = np.minimum.accumulate(np.where(have, at, n)[..., ::-1], axis=-1)[..., ::-1]
    left_at, right_at = np.clip(left, 0, n - 1), np.clip(right, 0, n - 1)
    # The nearest glass texel on a side counts only inside the same tile (tiles are rectangles).
    left_ok = (left >= 0) & (np.take_along_axis(lab, left_at, -1) == lab)
    right_ok = (right < n) & (np.take_along_axis(lab, right_at, -1) == lab)
    use_left = left_ok & (~right_ok | (at - left <= right - at))
    out = np.where(have, a, np.where(use_left, np.take_along_axis(a, left_at, -1),
                                     np.where(right_ok, np.take_along_axis(a, right_at, -1), -1)))
    return np.moveaxis(out, -1, axis)


def padding_map(glass, tiles):
    """(into, source): flat texel indices, each tile texel off the glass and the glass texel it copies.

    glass: (H, W) bool, the texels the glass covers; tiles: atlas.Tile of each
    pane drawn. Along its row first, then along its column: every texel of a
    tile with any glass gets a source in that tile.
    """
    height, width = glass.shape
    label = np.full((height, width), -1, dtype=np.int64)
    for k, t in enumerate(tiles):
        label[t.y:t.y + t.height, t.x:t.x + t.width] = k
    source = np.where(glass & (label >= 0), np.arange(height * width).reshape(height, width), -1)
    source = _fill_along(_fill_along(source, label, 1), label, 0)
    into = np.flatnonzero((source >= 0).ravel() & ~glass.ravel())
    return into, source.ravel()[into]


def padded(pixels, padding):
    """A copy of pixels (H, W, C) with padding_map's texels copied in."""
    into, source = padding
    out = np.array(pixels, copy=True)
    flat = out.reshape(-1, out.shape[-1])
    flat[into] = flat[source]
    return out
