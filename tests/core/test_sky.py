"""core.sky: Blender's equirectangular mapping, the bilinear lookup, the mean and the reduced copy."""

import numpy as np

from curved_glass_reflections.core import sky as core_sky


def _sky(pixels, transform=None, strength=1.0):
    return core_sky.Sky("Sky", np.eye(4) if transform is None else transform, strength, pixels, ())


def test_directions_map_as_blender_maps_them():
    uv = core_sky.texture_uv(np.array([(1.0, 0, 0), (0, 1.0, 0), (0, -1.0, 0), (0, 0, 1.0), (0, 0, -1.0)]), np.eye(4))
    # +X at the image's centre, +Y a quarter to the left, the zenith on the top row.
    assert np.allclose(uv[:3, 0], (0.5, 0.25, 0.75))
    assert np.allclose(uv[:3, 1], 0.5)
    assert np.allclose(uv[3:, 1], (1.0, 0.0))


def test_a_mapping_rotation_turns_the_sky():
    turn = np.eye(4)
    turn[:3, :3] = ((0, -1, 0), (1, 0, 0), (0, 0, 1))  # 90 degrees about Z
    assert np.allclose(core_sky.texture_uv(np.array([(1.0, 0, 0)]), turn), core_sky.texture_uv(np.array([(0, 1.0, 0)]),
                                                                                                np.eye(4)))


def test_colours_are_bilinear_and_wrap_round():
    pixels = np.zeros((2, 4, 3), dtype=np.float32)
    pixels[:, 0] = 1.0  # the leftmost column, beside the rightmost across the seam
    sky = _sky(pixels, strength=2.0)
    # u = 0 lies between the last column's centre and the first's: half of each, times the strength.
    on_seam = core_sky.colours(sky, np.array([(-1.0, 0, 0)]))
    assert np.allclose(on_seam, 1.0)
    assert np.allclose(core_sky.colours(sky, np.array([(1.0, 0, 0)])), 0.0)
    assert core_sky.colours(sky, np.zeros((0, 3))).shape == (0, 3)


def test_the_mean_weights_rows_by_their_solid_angle():
    pixels = np.zeros((64, 8, 3), dtype=np.float32)
    pixels[32:] = 1.0  # the upper half bright
    assert np.allclose(core_sky.mean_radiance(pixels), 0.5, atol=1e-3)
    pixels[:] = 0.0
    pixels[-4:] = 1.0  # a thin band at the zenith covers little of the sphere
    assert core_sky.mean_radiance(pixels)[0] < 0.01


def test_the_reduced_copy_averages_whole_blocks():
    pixels = np.arange(4 * 8 * 4, dtype=np.float32).reshape(4, 8, 4)
    small = core_sky.reduced(pixels, width=4)
    assert small.shape == (2, 4, 3)
    assert np.allclose(small[0, 0], pixels[:2, :2, :3].mean(axis=(0, 1)))
