"""The world's equirectangular texture as reflections show it: a direction's colour, as Blender maps it.

A glass building mostly reflects the sky. A world whose Background colour
comes from an Environment Texture (an HDRI) was reflected as the socket's
unlinked grey. The panes draw the texture behind everything
(render/sky_pass.py), and the CPU's rays that meet nothing read it here.

Blender's equirectangular mapping (EEVEE's node_tex_environment_equirectangular,
Cycles' direction_to_equirectangular): for a direction t in the texture's
space, u = 0.5 - atan2(t.y, t.x) / 2 pi, v = 0.5 + atan2(t.z, |t.xy|) / pi.
Plain numpy.
"""

from dataclasses import dataclass

import numpy as np

# The reduced copy the CPU reads: wide enough for a reflection's colour, small enough to read at every load.
REDUCED_WIDTH = 512


@dataclass(frozen=True, eq=False)
class Sky:
    """An equirectangular world texture: texture direction = transform[:3, :3] @ d + transform[:3, 3]."""

    image_name: str  # the bpy image the GPU draws from (None: it draws texels)
    transform: np.ndarray  # (4, 4) float64, from a world direction to the texture's vector (the Mapping node)
    strength: float  # the Background node's strength
    pixels: np.ndarray  # (h, w, 3) float32 linear radiance, reduced (REDUCED_WIDTH), bottom row first
    key: tuple  # differs whenever what the sky shows does
    texels: np.ndarray = None  # (h, w, 4) float32, bottom row first: a baked world's full image, for the GPU

    def mean(self):
        """The sky's mean radiance over the sphere, times its strength: a diffuse surface's light from it."""
        return tuple(float(c) for c in mean_radiance(self.pixels) * self.strength)

    def light(self):
        """(coefficients (9, 3), sun): the light the sky gives a diffuse surface, times its strength, worked
        out once per sky: its sun (split_sun: (direction (3,), irradiance (3,)) or None) apart, the rest as
        irradiance_coefficients."""
        if self.key not in _light:
            _light.clear()  # one sky at a time
            d, solid_angle = equirectangular_directions(*self.pixels.shape[:2])
            radiance = colours(self, d).astype(np.float64)
            sun, rest = split_sun(d, solid_angle, radiance)
            _light[self.key] = (project_irradiance(d, solid_angle, rest), sun)
        return _light[self.key]


_light = {}  # sky key -> Sky.light()

# A sun: the sky's brightest direction, this many times its median, taken with what lies within
# SUN_RADIUS_DEGREES of it (wider than any sky model's disc spread by a bake's pixel filter).
SUN_CONTRAST = 50.0
SUN_RADIUS_DEGREES = 3.0
LUMINANCE = np.array((0.2126, 0.7152, 0.0722))

# Real spherical harmonics to order 2 (Ramamoorthi and Hanrahan, "An efficient representation for
# irradiance environment maps", 2001): Y(d) for unit directions d, in the order render/shaders.py reads.
SH_CONSTANTS = np.array((0.282095, 0.488603, 0.488603, 0.488603, 1.092548, 1.092548, 0.315392, 1.092548,
                         0.546274))
# The clamped cosine's factors per band (pi, 2 pi / 3, pi / 4), over pi: coefficients that give a white
# Lambertian surface's outgoing radiance, as a uniform world's colour does.
SH_COSINE = np.array((1.0, 2.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0, 0.25, 0.25, 0.25, 0.25, 0.25))


def sh_basis(d):
    """(N, 9) the order-2 real spherical harmonics at unit directions d (N, 3)."""
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    terms = np.stack([np.ones_like(x), y, z, x, x * y, y * z, 3.0 * z * z - 1.0, x * z, x * x - y * y], axis=1)
    return terms * SH_CONSTANTS


def equirectangular_directions(h, w):
    """(h * w, 3) unit directions of an (h, w) equirectangular image's pixel centres (bottom row first), as
    texture_uv maps them, and (h * w,) the solid angle each pixel covers."""
    u = (np.arange(w) + 0.5) / w
    v = (np.arange(h) + 0.5) / h
    azimuth = (0.5 - u) * 2.0 * np.pi  # texture_uv's inverse
    elevation = (v - 0.5) * np.pi
    d = np.stack(np.broadcast_arrays(np.cos(elevation)[:, None] * np.cos(azimuth)[None, :],
                                     np.cos(elevation)[:, None] * np.sin(azimuth)[None, :],
                                     np.sin(elevation)[:, None]), axis=-1).reshape(-1, 3)
    return d, np.repeat(np.cos(elevation) * (np.pi / h) * (2.0 * np.pi / w), w)


def project_irradiance(d, solid_angle, radiance):
    """(9, 3): what a white Lambertian surface facing n shows under radiance (N, 3) arriving along unit
    directions d (N, 3) of solid_angle (N,) each: sh_basis(n) @ them, the light over the hemisphere about n.

    Nine numbers per channel hold a diffuse surface's light to within a few per cent for a sky without a
    sun (split_sun takes it out: a sun's light is a clamped cosine, which they ring about); the sky's mean
    alone lit a sunlit street as if half of it were the dark ground below the horizon.
    """
    projected = sh_basis(d).T @ (radiance * solid_angle[:, None])
    return projected * SH_COSINE[:, None]


def irradiance_coefficients(pixels, transform):
    """project_irradiance of the equirectangular sky pixels (h, w, 3) through transform (Sky.transform), read
    along world directions, one per pixel, as colours reads them (a Mapping's location or scale moves
    texels off their directions)."""
    d, solid_angle = equirectangular_directions(*pixels.shape[:2])
    radiance = colours(Sky(None, np.asarray(transform, dtype=np.float64), 1.0, pixels, ()), d).astype(np.float64)
    return project_irradiance(d, solid_angle, radiance)


def split_sun(d, solid_angle, radiance):
    """(sun, rest): a sky's sun as a distant light, and the sky's radiance (N, 3) without it.

    sun: (unit direction towards it, irradiance (3,) it gives a surface facing it) or None where no
    direction stands out (SUN_CONTRAST). Taken as what its cap holds above the sky around it (the median of
    a ring twice as wide), which is left in the rest.
    """
    luminance = radiance @ LUMINANCE
    peak = int(np.argmax(luminance))
    if not luminance[peak] > SUN_CONTRAST * max(float(np.median(luminance)), 1e-6):
        return None, radiance
    cosine = d @ d[peak]
    cap = cosine > np.cos(np.radians(SUN_RADIUS_DEGREES))
    ring = (cosine > np.cos(np.radians(2.0 * SUN_RADIUS_DEGREES))) & ~cap
    around = np.median(radiance[ring], axis=0) if ring.any() else np.zeros(3)
    excess = np.maximum(radiance[cap] - around, 0.0)
    weights = excess * solid_angle[cap, None]
    toward = (d[cap] * weights.sum(axis=1)[:, None]).sum(axis=0)
    rest = radiance.copy()
    rest[cap] = np.minimum(radiance[cap], around)
    return (toward / max(np.linalg.norm(toward), 1e-12), weights.sum(axis=0)), rest


def diffuse_light(light, normals):
    """(N, 3) what white Lambertian surfaces facing normals (N, 3) show under a Sky.light(): its
    coefficients, and its sun as a distant light (irradiance / pi per unit cosine), as the shader lights."""
    coefficients, sun = light
    shown = np.maximum(sh_basis(normals) @ coefficients, 0.0)
    if sun is not None:
        direction, irradiance = sun
        shown = shown + np.maximum(normals @ direction, 0.0)[:, None] * irradiance / np.pi
    return shown


def uniform_coefficients(colour):
    """(9, 3) irradiance_coefficients of a uniform world of colour (3,): its first band alone."""
    coefficients = np.zeros((9, 3))
    coefficients[0] = np.asarray(colour[:3], dtype=np.float64) / SH_CONSTANTS[0]
    return coefficients


def texture_uv(directions, transform):
    """(N, 2) texture coordinates of world directions (N, 3) through transform (4, 4)."""
    t = np.asarray(directions, dtype=np.float64) @ transform[:3, :3].T + transform[:3, 3]
    u = 0.5 - np.arctan2(t[:, 1], t[:, 0]) / (2.0 * np.pi)
    v = 0.5 + np.arctan2(t[:, 2], np.hypot(t[:, 0], t[:, 1])) / np.pi
    return np.stack([u, v], axis=1)


def colours(sky, directions):
    """(N, 3) float32 radiance the sky shows along world directions (N, 3): bilinear, wrapping round in u."""
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if not len(directions):
        return np.zeros((0, 3), dtype=np.float32)
    h, w = sky.pixels.shape[:2]
    uv = texture_uv(directions, sky.transform)
    x = uv[:, 0] * w - 0.5
    y = np.clip(uv[:, 1] * h - 0.5, 0.0, h - 1.0)
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x1, y1 = (x0 + 1) % w, np.minimum(y0 + 1, h - 1)
    x0 %= w
    p = sky.pixels
    top = p[y0, x0] * (1.0 - fx) + p[y0, x1] * fx
    bottom = p[y1, x0] * (1.0 - fx) + p[y1, x1] * fx
    return ((top * (1.0 - fy) + bottom * fy) * sky.strength).astype(np.float32)


def mean_radiance(pixels):
    """(3,) mean of an equirectangular image (h, w, >= 3) over the sphere: rows weighted by their solid angle."""
    h = pixels.shape[0]
    latitude = (np.arange(h) + 0.5) / h * np.pi - np.pi / 2.0
    weights = np.cos(latitude)
    rows = pixels[..., :3].astype(np.float64).mean(axis=1)
    return (rows * weights[:, None]).sum(axis=0) / weights.sum()


def reduced(pixels, width=REDUCED_WIDTH):
    """pixels (h, w, C) averaged down by whole blocks to at most width columns (RGB, float32)."""
    h, w = pixels.shape[:2]
    step = max(1, int(np.ceil(w / width)))
    rows, columns = h // step, w // step
    if rows == 0 or columns == 0:
        return pixels[..., :3].astype(np.float32)
    blocks = pixels[:rows * step, :columns * step, :3].reshape(rows, step, columns, step, 3)
    return blocks.mean(axis=(1, 3)).astype(np.float32)
