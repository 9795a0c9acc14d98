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
