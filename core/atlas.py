"""Packing facet tiles into one reflection atlas, so an update is one readback."""

import math
from dataclasses import dataclass

import numpy as np

# A gutter of real reflection around each tile: the tile's frustum is widened
# by these texels, so bilinear filtering at a facet's border reads its own
# reflection, never the neighbouring tile.
GUTTER = 2
MAX_ATLAS_SIZE = 16384
MIN_RESOLUTION, MAX_RESOLUTION = 8, 4096  # pixels along a pane's long side: the bounds of every Resolution setting
# The most texels a supersampled atlas is drawn at (colour RGBA32F and depth: 20 bytes each, 320 MiB).
MAX_SUPERSAMPLED_TEXELS = 2**24


class AtlasError(ValueError):
    pass


@dataclass
class Tile:
    x: int
    y: int
    width: int
    height: int

    def raster(self, gutter=GUTTER):
        """(width, height, gutter): what a facet camera's frustum is fitted to."""
        return (self.width, self.height, gutter)


def scaled_tile(tile, scale):
    """The tile in an atlas drawn scale times larger along each axis."""
    return Tile(tile.x * scale, tile.y * scale, tile.width * scale, tile.height * scale)


@dataclass
class TileView:
    """What one reflection camera draws: its camera (core.projection.VirtualCamera) into a raster of its tile."""

    tile: Tile  # the raster actually drawn, at the tile's corner
    camera: object


@dataclass
class AtlasLayout:
    width: int
    height: int
    tiles: list

    def texels(self):
        return self.width * self.height

    def to_atlas_uv(self, facet, tile_uv):
        """Tile image coordinates (N, 2) of one facet to atlas coordinates."""
        t = self.tiles[facet]
        uv = np.asarray(tile_uv, dtype=np.float64)
        out = np.empty((len(uv), 2))
        out[:, 0] = (t.x + uv[:, 0] * t.width) / self.width
        out[:, 1] = (t.y + uv[:, 1] * t.height) / self.height
        return out


def tile_size(half_size, resolution, gutter=GUTTER):
    """Tile pixels for a facet: its long side gets `resolution` texels."""
    if resolution < 1:
        raise AtlasError("resolution must be at least 1 pixel")
    hu, hv = float(half_size[0]), float(half_size[1])
    long_side = max(hu, hv)
    w = max(1, round(resolution * hu / long_side))
    h = max(1, round(resolution * hv / long_side))
    return w + 2 * gutter, h + 2 * gutter


def supersampling_factor(width, height, wanted, max_size=MAX_ATLAS_SIZE, max_texels=MAX_SUPERSAMPLED_TEXELS):
    """Samples per texel along each axis an atlas of width x height is drawn with: wanted (a power of 2), or less.

    Halved until the drawn atlas (width and height times the factor) fits the
    GPU's largest texture (max_size) and the texel budget.
    """
    factor = max(1, int(wanted))
    while factor > 1 and (factor * max(width, height) > max_size or factor * factor * width * height > max_texels):
        factor //= 2
    return factor


def pack(sizes, max_size=MAX_ATLAS_SIZE):
    """Shelf packing: tallest tiles first, rows of a width near sqrt(area)."""
    if not sizes:
        raise AtlasError("no tiles to pack")
    sizes = [(int(w), int(h)) for w, h in sizes]
    area = sum(w * h for w, h in sizes)
    width = max(max(w for w, _ in sizes), int(math.ceil(math.sqrt(area))))
    width = min(max_size, int(math.ceil(width / 4.0) * 4))
    order = sorted(range(len(sizes)), key=lambda i: (-sizes[i][1], i))
    tiles = [None] * len(sizes)
    x = y = row_height = 0
    for i in order:
        w, h = sizes[i]
        if w > width:
            raise AtlasError(f"a tile of {w} px does not fit an atlas of at most {max_size} px")
        if x + w > width:
            x, y, row_height = 0, y + row_height, 0
        tiles[i] = Tile(x, y, w, h)
        x += w
        row_height = max(row_height, h)
    height = y + row_height
    if height > max_size:
        raise AtlasError(
            f"the atlas would be {width}x{height} px, over the maximum of {max_size} px: lower the resolution"
        )
    return AtlasLayout(width, height, tiles)
