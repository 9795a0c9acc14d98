"""Where a cut-out's image lets a ray through: its alpha at texture coordinates, clipped as the panes clip it.

A cut-out (a tree or a person on a plane) is drawn by the panes' shader
only where its image's filtered alpha is at least CUT_BELOW
(render/shaders.py); a ray cast into the scene passes through it where it
is not drawn, so the same lookup decides both.
"""

import numpy as np

CUT_BELOW = 0.5


def mapped_uv(uv, uv_transform, rotation):
    """Texture coordinates (N, 2) through an image's Mapping, as the shader's mapped_uv: turn(uv * scale) + location."""
    scaled = np.asarray(uv, dtype=np.float64) * np.asarray(uv_transform[:2], dtype=np.float64)
    c, s = np.cos(rotation), np.sin(rotation)
    turned = np.column_stack((c * scaled[:, 0] - s * scaled[:, 1], s * scaled[:, 0] + c * scaled[:, 1]))
    return turned + np.asarray(uv_transform[2:4], dtype=np.float64)


def bilinear_repeat(grid, uv):
    """grid (H, W), its first row at v = 0 (Blender's pixel order), sampled between texel centres at uv (N, 2),
    repeating, as a GPU's linear filter reads it."""
    height, width = grid.shape
    x = np.asarray(uv[:, 0], dtype=np.float64) * width - 0.5
    y = np.asarray(uv[:, 1], dtype=np.float64) * height - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    x0, y0 = x0.astype(np.int64) % width, y0.astype(np.int64) % height
    x1, y1 = (x0 + 1) % width, (y0 + 1) % height
    top = grid[y0, x0] * (1.0 - fx) + grid[y0, x1] * fx
    bottom = grid[y1, x0] * (1.0 - fx) + grid[y1, x1] * fx
    return top * (1.0 - fy) + bottom * fy


def cut_away(alpha, uv, uv_transform, rotation):
    """(N,) bool: whether the cut-out whose image has this alpha (H, W) is cut away at texture coordinates uv."""
    if not len(uv):
        return np.zeros(0, dtype=bool)
    return bilinear_repeat(alpha, mapped_uv(uv, uv_transform, rotation)) < CUT_BELOW
