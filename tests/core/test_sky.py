"""core.sky: Blender's equirectangular mapping, the bilinear lookup, the mean and the reduced copy."""

import numpy as np

from curved_glass_reflections.core import sky as core_sky


def _sky(pixels, transform=None, strength=1.0):
    transform = np.eye(4) if transform is None else transform
    # The key differs whenever what the sky shows does, as world_sky's keys do.
    return core_sky.Sky("Sky", transform, strength, pixels, (transform.tobytes(), strength, pixels.tobytes()))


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


def _lambert(sky, normal, h=128, w=256):
    """A white Lambertian surface's radiance under sky, facing normal, by summing over directions."""
    d, solid_angle = core_sky.equirectangular_directions(h, w)
    return (core_sky.colours(sky, d) * (np.maximum(d @ normal, 0.0) * solid_angle)[:, None]).sum(axis=0) / np.pi


def test_a_uniform_world_lights_every_side_with_its_colour():
    coefficients = core_sky.irradiance_coefficients(np.full((64, 128, 3), 0.7), np.eye(4))
    normals = np.array([(0, 0, 1.0), (1.0, 0, 0), (0.3, -0.5, 0.8)])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    assert np.allclose(core_sky.sh_basis(normals) @ coefficients, 0.7, atol=1e-3)
    assert np.allclose(core_sky.sh_basis(normals) @ core_sky.uniform_coefficients((0.7, 0.7, 0.7)), 0.7)


def test_a_sky_over_the_horizon_lights_the_ground_and_not_the_ceiling():
    pixels = np.zeros((64, 128, 3))
    pixels[32:] = 1.0  # the upper half, bottom row first
    up_side_down = core_sky.sh_basis(np.array([(0, 0, 1.0), (1.0, 0, 0), (0, 0, -1.0)])) @ (
        core_sky.irradiance_coefficients(pixels, np.eye(4)))
    # Facing up: the whole hemisphere (1); on its side: half of it; facing down: none. The mean said 0.5.
    assert np.allclose(up_side_down[:, 0], (1.0, 0.5, 0.0), atol=0.01)
    assert np.isclose(core_sky.mean_radiance(pixels)[0], 0.5, atol=0.01)


def test_nine_coefficients_light_a_surface_as_the_whole_sky_does():
    rng = np.random.default_rng(7)
    cloudy = (rng.random((64, 128, 3)) ** 4).astype(np.float32)
    sunny = cloudy.copy()
    sunny[41, 21] = 900.0  # a sun, one texel as a sky model's is
    turn = np.eye(4)
    turn[:3, :3] = ((0, -1, 0), (1, 0, 0), (0, 0, 1))
    # A Mapping's location and a squashed scale move the texels off their directions (helper 28: the light
    # from above came out 0.40 where the sky gives 1.0). They squeeze a one-texel sun's solid angle too,
    # which no resampling keeps: those are tried on the cloudy sky.
    moved, squashed = np.eye(4), np.diag((1.0, 1.0, 2.0, 1.0))
    moved[:3, 3] = (0.0, 0.0, 0.5)
    for pixels, transform in ((sunny, np.eye(4)), (sunny, turn), (cloudy, moved), (cloudy, squashed)):
        sky = _sky(pixels, transform, strength=1.5)
        for normal in np.array([(0.2, -0.3, 0.93), (-0.8, 0.1, 0.3), (0.0, 0.6, -0.8)]):
            normal = normal / np.linalg.norm(normal)
            exact = _lambert(sky, normal)
            shown = core_sky.diffuse_light(sky.light(), normal[None])[0]
            # The sun as a distant light, the rest in nine numbers: within a few per cent of the sky's light.
            assert np.allclose(shown, exact, rtol=0.05, atol=0.01 * exact.max()), (transform[0], normal, shown, exact)


def test_a_sun_is_told_apart_from_its_sky():
    """A Sky Texture's sun is a clamped cosine of a thousand times the sky's light: nine numbers ring about it
    (a wall facing away from a low sun got 1.33 for Cycles' 0.61), so it is drawn as a distant light."""
    d, solid_angle = core_sky.equirectangular_directions(128, 256)
    radiance = np.full((len(d), 3), 0.3)
    toward = np.array([0.3, 0.9, 0.3]) / np.linalg.norm((0.3, 0.9, 0.3))
    disc = d @ toward > np.cos(np.radians(0.8))
    radiance[disc] += 5000.0
    sun, rest = core_sky.split_sun(d, solid_angle, radiance)
    direction, irradiance = sun
    assert np.degrees(np.arccos(np.clip(direction @ toward, -1, 1))) < 1.0  # within a texel (1.4 degrees)
    assert np.allclose(irradiance, 5000.0 * solid_angle[disc].sum(), rtol=1e-6)
    assert np.allclose(rest, 0.3)
    assert core_sky.split_sun(d, solid_angle, np.full((len(d), 3), 0.3))[0] is None
