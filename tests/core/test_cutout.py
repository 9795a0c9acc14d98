"""core.cutout: the Mapping as the shader applies it, the repeating bilinear lookup and the clip at a half."""

import math

import numpy as np

from curved_glass_reflections.core import cutout


def test_the_mapping_scales_then_turns_then_moves():
    uv = np.array([(1.0, 0.0), (0.0, 1.0)])
    mapped = cutout.mapped_uv(uv, (2.0, 3.0, 0.5, -0.25), math.radians(90.0))
    # (2, 0) turned a quarter is (0, 2); (0, 3) is (-3, 0); then moved.
    assert np.allclose(mapped, [(0.5, 1.75), (-2.5, -0.25)])
    assert np.allclose(cutout.mapped_uv(uv, (1.0, 1.0, 0.0, 0.0), 0.0), uv)


def test_the_lookup_reads_texel_centres_blends_between_and_repeats():
    grid = np.array([[0.0, 1.0], [1.0, 0.0]])  # first row at v = 0
    centres = np.array([(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (1.25, 0.25), (-0.25, 0.75)])
    assert np.allclose(cutout.bilinear_repeat(grid, centres), (0.0, 1.0, 1.0, 0.0, 0.0))
    assert np.isclose(cutout.bilinear_repeat(grid, np.array([(0.5, 0.25)]))[0], 0.5)
    # Half-way across the repeat's seam, between the last column and the first.
    assert np.isclose(cutout.bilinear_repeat(grid, np.array([(1.0, 0.25)]))[0], 0.5)


def test_a_cut_out_is_cut_away_under_half_its_alpha():
    alpha = np.array([[0.0, 1.0]])
    uv = np.array([(0.25, 0.5), (0.75, 0.5), (0.45, 0.5), (0.55, 0.5)])
    assert list(cutout.cut_away(alpha, uv, (1.0, 1.0, 0.0, 0.0), 0.0)) == [True, False, True, False]
    assert cutout.cut_away(alpha, np.zeros((0, 2)), (1.0, 1.0, 0.0, 0.0), 0.0).shape == (0,)
