"""The alpha of the images cut-outs use, read once from Blender for Exact's cast rays (core.cutout)."""

import numpy as np

_alphas = {}


def _key(image):
    return (image.name_full, tuple(image.size), image.filepath, image.source)


def image_alpha(image):
    """The image's alpha (H, W) float32, its first row at the bottom; fully opaque where it holds no pixels."""
    key = _key(image)
    alpha = _alphas.get(key)
    if alpha is None:
        width, height = image.size
        pixels = np.empty(width * height * 4, dtype=np.float32)
        try:
            image.pixels.foreach_get(pixels)
            alpha = pixels.reshape(height, width, 4)[..., 3].copy()
        except (RuntimeError, ValueError):
            alpha = np.ones((1, 1), dtype=np.float32)
        if not alpha.size:
            alpha = np.ones((1, 1), dtype=np.float32)
        _alphas[key] = alpha
    return alpha


def forget():
    """Drop the copies (a new file)."""
    _alphas.clear()
