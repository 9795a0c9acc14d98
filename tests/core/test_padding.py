"""Texture padding of the glass's image (core.padding): each tile texel off the glass takes its tile's nearest glass texel."""

import numpy as np

from curved_glass_reflections.core import atlas, padding


def test_each_texel_beside_the_glass_takes_the_nearest_glass_texel_of_its_own_tile():
    glass = np.zeros((8, 12), dtype=bool)
    glass[2:5, 1:3] = True  # in the first tile
    glass[6, 7] = True  # one texel in the second
    tiles = [atlas.Tile(0, 0, 5, 8), atlas.Tile(5, 0, 5, 8), atlas.Tile(10, 0, 2, 8)]  # the third has no glass
    into, source = padding.padding_map(glass, tiles)
    values = np.arange(glass.size, dtype=np.float64).reshape(8, 12, 1)
    out = padding.padded(values, (into, source))[..., 0]
    ys, xs = np.mgrid[0:8, 0:12]
    for tile in tiles[:2]:
        inside = (xs >= tile.x) & (xs < tile.x + tile.width)
        mine = glass & inside
        for y, x in zip(*np.nonzero(inside & ~glass)):
            gy, gx = divmod(int(out[y, x]), 12)
            assert mine[gy, gx], (y, x)  # a glass texel of the same tile
            # Along the row first: where the row has glass, the nearest of it in that row.
            in_row = np.flatnonzero(mine[y])
            if len(in_row):
                assert gy == y and abs(gx - x) == np.abs(in_row - x).min()
    assert np.array_equal(out[glass], values[..., 0][glass])  # the glass keeps its own
    assert np.array_equal(out[:, 10:], values[:, 10:, 0])  # a tile without glass is left as it was
    assert np.array_equal(values[..., 0], np.arange(glass.size).reshape(8, 12))  # padded copies


def test_texels_outside_every_tile_are_left_alone():
    glass = np.zeros((4, 6), dtype=bool)
    glass[1, 1] = True
    into, _source = padding.padding_map(glass, [atlas.Tile(0, 0, 3, 4)])
    ys, xs = np.unravel_index(into, glass.shape)
    assert (xs < 3).all() and len(into) == 3 * 4 - 1
