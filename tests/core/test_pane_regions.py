"""Where a change can show in a pane's tile (core.pane_regions), numpy only."""

import numpy as np

from curved_glass_reflections.core import atlas, pane_regions
from curved_glass_reflections.core.projection import VirtualCamera


def _camera():
    """A camera at the origin looking down -Z, its frustum 1 wide and 1 high at unit depth."""
    return VirtualCamera(np.eye(4), -0.5, 0.5, -0.5, 0.5, 0.1, 100.0, np.array((0.0, 0.0, -1.0, -0.1)), "WINDOW")


def _box(low, high):
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    return np.array([[(high if (k >> a) & 1 else low)[a] for a in range(3)] for k in range(8)])


def _rect(boxes, tile=atlas.Tile(40, 20, 100, 50), pad=pane_regions.PAD):
    cam = _camera()
    return pane_regions.covered_rect(cam.projection_matrix() @ cam.view_matrix(), tile, boxes, pad)


def _texels_hit(tile, points):
    """The tile texels (x, y) the camera sees the world points at, as the GPU's viewport maps them."""
    cam = _camera()
    clip = np.c_[points, np.ones(len(points))] @ (cam.projection_matrix() @ cam.view_matrix()).T
    ndc = clip[:, :2] / clip[:, 3:]
    return np.floor((ndc + 1.0) * 0.5 * (tile.width, tile.height)).astype(int) + (tile.x, tile.y)


def test_the_rect_holds_every_point_of_the_box_and_little_more():
    tile = atlas.Tile(40, 20, 100, 50)
    box = _box((-0.1, 0.05, -2.0), (0.05, 0.2, -1.5))
    x, y, w, h = _rect([box], tile)
    rng = np.random.default_rng(3)
    inside = box.min(axis=0) + rng.random((2000, 3)) * (box.max(axis=0) - box.min(axis=0))
    texels = _texels_hit(tile, inside)
    assert (texels[:, 0] >= x).all() and (texels[:, 0] < x + w).all()
    assert (texels[:, 1] >= y).all() and (texels[:, 1] < y + h).all()
    # Tight: the corners' own texels reach within the pad (and a texel's rounding) of the rect's sides.
    corners = _texels_hit(tile, box)
    assert corners[:, 0].min() - x <= pane_regions.PAD and x + w - 1 - corners[:, 0].max() <= pane_regions.PAD + 1
    assert corners[:, 1].min() - y <= pane_regions.PAD and y + h - 1 - corners[:, 1].max() <= pane_regions.PAD + 1
    assert w * h < 0.2 * tile.width * tile.height


def test_two_boxes_give_the_rect_of_both_and_it_stays_in_the_tile():
    tile = atlas.Tile(40, 20, 100, 50)
    left, right = _box((-0.3, -0.1, -2.0), (-0.25, -0.05, -1.9)), _box((0.2, 0.1, -2.0), (0.25, 0.15, -1.9))
    both = _rect([left, right], tile)
    one, other = _rect([left], tile), _rect([right], tile)
    assert both[0] == one[0] and both[0] + both[2] == other[0] + other[2]
    assert both[1] == one[1] and both[1] + both[3] == other[1] + other[3]
    # Reaching past the frustum's side: clamped to the tile.
    wide = _rect([_box((-5.0, -0.1, -2.0), (0.0, 0.0, -1.9))], tile)
    assert wide[0] == tile.x and wide[2] <= tile.width


def test_a_box_beside_the_frustum_covers_nothing_and_one_reaching_behind_the_eye_covers_all():
    tile = atlas.Tile(0, 0, 64, 64)
    beside = _rect([_box((3.0, 0.0, -2.0), (3.5, 0.5, -1.0))], tile)
    assert beside[2] == 0 or beside[3] == 0
    assert _rect([], tile)[2:] == (0, 0)
    # A corner behind the camera's eye: its image is unbounded, the whole tile is drawn.
    assert _rect([_box((-0.1, -0.1, -1.0), (0.1, 0.1, 0.5))], tile) is None
    assert _rect([_box((-0.1, -0.1, -1.0), (0.1, 0.1, 0.0))], tile) is None
    assert pane_regions.is_whole(None, tile)
    assert pane_regions.is_whole((0, 0, 64, 64), tile) and not pane_regions.is_whole((0, 0, 63, 64), tile)


def test_no_finite_image_covers_all():
    tile = atlas.Tile(0, 0, 64, 64)
    bad = _box((-0.1, -0.1, -2.0), (0.1, 0.1, -1.0))
    bad[0, 0] = np.nan
    assert _rect([bad], tile) is None


def test_boxes_meeting_a_rect_are_those_whose_image_lands_in_it():
    tile = atlas.Tile(40, 20, 100, 50)
    cam = _camera()
    view_projection = cam.projection_matrix() @ cam.view_matrix()
    left, right = _box((-0.3, -0.1, -2.0), (-0.25, -0.05, -1.9)), _box((0.2, 0.1, -2.0), (0.25, 0.15, -1.9))
    behind = _box((-0.1, -0.1, -1.0), (0.1, 0.1, 0.5))
    rect = _rect([right], tile)
    meets = pane_regions.meeting(view_projection, tile, np.array([left, right, behind]), rect)
    # The right box lands in its own rect, the left one does not; one reaching behind the eye may land anywhere.
    assert meets.tolist() == [False, True, True]
    # Any texel of the rect shared is enough; none is not.
    x, y, w, h = _rect([left], tile)
    assert pane_regions.meeting(view_projection, tile, left[None], (x + w - 1, y + h - 1, 5, 5)).tolist() == [True]
    assert pane_regions.meeting(view_projection, tile, left[None], (x + w, y, 5, h)).tolist() == [False]
