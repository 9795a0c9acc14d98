"""Texture padding: the texels beside the glass in a tile take the value of the glass texel nearest them.

Exact's search runs on every texel of a pane's tile, since the material's
filter reaches the texels beside the glass. Those texels lie on the pane's
plane; given the nearest glass texel's smooth normal, their reflections
carry the curved glass's on past the pane's edge instead of switching to
the flat pane's there. The map is worked out once per glass and layout
(a few milliseconds for an atlas of 520 x 380 texels).
"""

import numpy as np

from .atlas import GUTTER


def padding_map(glass, tiles, reach=GUTTER):
    """(into, source): flat texel indices, each tile texel beside the glass and the glass texel it copies.

    glass: (H, W) bool, the texels the glass covers; tiles: atlas.Tile of each
    pane drawn. A texel up to reach steps (along rows and columns) from its
    tile's glass copies the glass texel it is reached from first (along its
    row before its column): the ring the material's filter reads.
    """
    height, width = glass.shape
    label = np.full((height, width), -1, dtype=np.int32)
    for k, t in enumerate(tiles):
        label[t.y:t.y + t.height, t.x:t.x + t.width] = k
    source = np.where(glass & (label >= 0), np.arange(height * width, dtype=np.int32).reshape(height, width), -1)
    # (into, from) slices of each step to a neighbour: along the row first, then the column.
    steps = [((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
             ((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
             ((slice(1, None), slice(None)), (slice(None, -1), slice(None))),
             ((slice(None, -1), slice(None)), (slice(1, None), slice(None)))]
    same_tile = [(label[into] == label[near]) & (label[into] >= 0) for into, near in steps]
    for _step in range(reach):
        grown = source.copy()
        for (into, near), same in zip(steps, same_tile):
            target, found = grown[into], source[near]
            take = (target < 0) & (found >= 0) & same
            target[take] = found[take]
        source = grown
    into = np.flatnonzero((source >= 0).ravel() & ~glass.ravel())
    return into, source.ravel()[into]


def padded(pixels, padding):
    """A copy of pixels (H, W, C) with padding_map's texels copied in."""
    into, source = padding
    out = np.array(pixels, copy=True)
    flat = out.reshape(-1, out.shape[-1])
    flat[into] = flat[source]
    return out
