"""The alpha of the images cut-outs use, read from Blender for Exact's cast rays (core.cutout).

Each is read once and kept while Live draws frame after frame: a 4k image's pixels take a quarter of a
gigabyte to read.
"""

import numpy as np

_alphas = {}  # image name -> (_key, alpha)


def _key(image):
    # Blender reports no pixel edit to the depsgraph: an edit leaves the image dirty, which the key sees once;
    # an Update or a render reads every image afresh (scene/update.py).
    return (tuple(image.size), image.filepath, image.source, image.is_dirty)


def image_alpha(image):
    """The image's alpha (H, W) float32, its first row at the bottom; fully opaque where it holds no pixels."""
    key = _key(image)
    kept_key, alpha = _alphas.get(image.name_full, (None, None))
    if kept_key != key:
        width, height = image.size
        pixels = np.empty(width * height * 4, dtype=np.float32)
        try:
            image.pixels.foreach_get(pixels)
            alpha = pixels.reshape(height, width, 4)[..., 3].copy()
        except (RuntimeError, ValueError):
            alpha = np.ones((1, 1), dtype=np.float32)
        if not alpha.size:
            alpha = np.ones((1, 1), dtype=np.float32)
        _alphas[image.name_full] = (key, alpha)
    return alpha


def forget():
    """Drop the copies (a new file, an Update, a render)."""
    _alphas.clear()
