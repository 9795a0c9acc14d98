"""Texture padding of the glass's image (core.padding): the ring beside the glass copies its tile's glass texels."""

import numpy as np

from curved_glass_reflections.core import atlas, padding


def test_texels_beside_the_glass_copy_the_glass_texel_they_are_reached_from_in_their_own_tile():
    glass = np.zeros((10, 14), dtype=bool)
    glass[3:6, 1:3] = True  # in the first tile
    glass[8, 8] = True  # one texel in the second, by its edge with the first
    tiles = [atlas.Tile(0, 0, 7, 10), atlas.Tile(7, 0, 5, 10), atlas.Tile(12, 0, 2, 10)]  # the third has no glass
    into, source = padding.padding_map(glass, tiles, reach=2)
    values = np.arange(glass.size, dtype=np.float64).reshape(10, 14, 1)
    out = padding.padded(values, (into, source))[..., 0]
    assert np.array_equal(values[..., 0], np.arange(glass.size).reshape(10, 14))  # padded works on a copy
    assert np.array_equal(out[glass], values[..., 0][glass])  # the glass keeps its own
    tile_of = np.zeros(glass.shape, dtype=int)
    for k, t in enumerate(tiles):
        tile_of[t.y:t.y + t.height, t.x:t.x + t.width] = k
    gy, gx = np.nonzero(glass)
    for y in range(10):
        for x in range(14):
            if glass[y, x]:
                continue
            mine = tile_of[gy, gx] == tile_of[y, x]
            steps = (np.abs(gy - y) + np.abs(gx - x))[mine]
            if len(steps) and steps.min() <= 2:
                sy, sx = divmod(int(out[y, x]), 14)
                assert glass[sy, sx] and tile_of[sy, sx] == tile_of[y, x], (y, x)
                assert abs(sy - y) + abs(sx - x) == steps.min(), (y, x)  # the nearest, in steps
            else:
                assert out[y, x] == values[y, x, 0], (y, x)  # out of reach (or no glass in its tile): left alone
    assert out[8, 6] == values[8, 6, 0]  # beside the second tile's glass, but in the first tile


def test_texels_outside_every_tile_are_left_alone():
    glass = np.zeros((4, 6), dtype=bool)
    glass[1, 2] = True
    into, _source = padding.padding_map(glass, [atlas.Tile(0, 0, 3, 4)], reach=3)
    ys, xs = np.unravel_index(into, glass.shape)
    assert (xs < 3).all() and len(into) > 0
