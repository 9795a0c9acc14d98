"""The planning moved into core/: corners, groups, cameras, coordinates, the eye. Plain Python, no bpy."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from curved_glass_reflections.core import atlas, eye as core_eye, facets, planning, projection, set_planning, set_settings
from curved_glass_reflections.core.set_settings import SetSettings
from surfaces import cylinder_panel


def _eye(location, target=(0.0, 2.0, 1.0), screen=(640, 480)):
    """A perspective Eye at location looking at target (a test stand-in for the camera's)."""
    location = np.asarray(location, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - location
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    to_world = np.eye(4)
    to_world[:3, 0], to_world[:3, 1], to_world[:3, 2], to_world[:3, 3] = right, up, -forward, location
    n, f, t = 0.1, 100.0, 0.5
    aspect = screen[0] / screen[1]
    projection_matrix = np.array(((1 / (t * aspect), 0, 0, 0), (0, 1 / t, 0, 0),
                                  (0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)), (0, 0, -1, 0)))
    return core_eye.Eye(location, projection_matrix @ np.linalg.inv(to_world), screen, 200.0, core_eye.CAMERA, "test")


def _panel_facets(count, flip=False):
    positions, faces = cylinder_panel(0.8, segments=24, centre=(0.0, 2.0, 1.0))
    faces = [tuple(reversed(f)) for f in faces] if flip else faces
    triangles, owner = [], []
    for index, face in enumerate(faces):
        for k in range(1, len(face) - 1):
            triangles.append((face[0], face[k], face[k + 1]))
            owner.append(index)
    surface = facets.surface_faces(positions, np.array(triangles), np.array(owner), len(faces))
    index = facets.divide(surface, count, "STRIPS", 1.0)
    return facets.fit_facets(surface, index)


def test_corners_of_faces_in_no_pane_belong_to_no_group():
    """Faces too degenerate for a pane (facet index -1) give their corners to no group's frustum."""
    loop_face = np.repeat([0, 1, 2], 4)
    groups = set_planning.corner_groups(np.array([0, -1, 1]), loop_face, np.array([0, 1]))
    assert groups.tolist() == [0] * 4 + [-1] * 4 + [1] * 4
    points = np.arange(12 * 3, dtype=np.float64).reshape(12, 3)
    per_group = set_planning.points_per_group([groups], [(points, np.ones(12, dtype=bool))], 2)
    assert per_group[0].tolist() == points[0:4].tolist()
    assert per_group[1].tolist() == points[8:12].tolist(), "only the last pane's own corners"
    assert set_planning.points_per_group([groups], [None], 2) == [None, None]


def test_points_per_group_gathers_each_groups_valid_points_member_by_member():
    rng = np.random.default_rng(3)
    members = [(rng.integers(-1, 4, size=n), rng.random((n, 3)), rng.random(n) > 0.3) for n in (40, 0, 25)]
    per_group = set_planning.points_per_group([m[0] for m in members], [(m[1], m[2]) for m in members], 5)
    for group in range(5):
        expected = [points[valid & (groups == group)] for groups, points, valid in members]
        expected = np.concatenate(expected)
        if len(expected):
            assert per_group[group].tolist() == expected.tolist(), f"group {group}"
        else:
            assert per_group[group] is None, "a group no valid point falls in has none"


def test_group_spans_cover_every_grouped_corner_once():
    groups = np.array([2, 0, -1, 2, 1, 0, -1, 2])
    order, spans = set_planning.group_spans(groups)
    covered = np.concatenate([order[a:b] for _g, a, b in spans])
    assert sorted(covered.tolist()) == [i for i, g in enumerate(groups) if g >= 0]
    for group, a, b in spans:
        assert (groups[order[a:b]] == group).all()
    assert set_planning.group_spans(np.zeros(0, dtype=np.int64))[1] == []


@pytest.mark.parametrize("flip", [False, True])
@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_a_pane_gets_the_same_camera_wound_either_way_seen_from_either_side(flip, side):
    """Two-sided glass: the winding says nothing; culling and the camera follow the eye's side."""
    wound = _panel_facets(8, flip)
    reference = _panel_facets(8, False)
    eye = _eye((0.3, 2.0 + 2.5 * side, 1.1))
    settings = SetSettings(culling=True, lod=False)
    tile = atlas.Tile(0, 0, 64, 64)
    for facet, same in zip(wound, reference):
        got = set_planning.plan_group_view(facet, [facet], tile, eye, settings)
        want = set_planning.plan_group_view(same, [same], tile, eye, settings)
        assert got.view is not None and got.visible, "no pane is back-facing to a two-sided glass"
        np.testing.assert_allclose(got.view.camera.matrix_world, want.view.camera.matrix_world, atol=1e-9)
        # The camera sits at the eye mirrored across the pane, on the far side from the eye.
        mirrored = eye.location - 2 * ((eye.location - facet.centre) @ facet.normal) * facet.normal
        np.testing.assert_allclose(got.view.camera.location, mirrored, atol=1e-9)


def test_winding_based_culling_would_cull_every_pane_seen_from_behind():
    """The test above can fail: one-sided culling culls the panes seen from their back."""
    panes = _panel_facets(8)
    eye = _eye((0.3, 2.0 + 2.5, 1.1))
    one_sided = planning.visible_on_screen_many(panes, eye.location, eye.view_projection, *eye.screen)[0]
    two_sided = planning.visible_on_screen_many(panes, eye.location, eye.view_projection, *eye.screen,
                                                two_sided=True)[0]
    assert one_sided.sum() != two_sided.sum()


def test_loop_coordinates_put_each_corner_in_its_groups_tile():
    panes = _panel_facets(2)
    eye = _eye((0.0, -1.0, 1.0))
    layout = atlas.AtlasLayout(128, 64, [atlas.Tile(0, 0, 64, 64), atlas.Tile(64, 0, 64, 64)])
    settings = SetSettings(culling=False, lod=False)
    views = [set_planning.plan_group_view(f, [f], t, eye, settings).view for f, t in zip(panes, layout.tiles)]
    corners = np.array([panes[0].centre, panes[1].centre])
    order, spans = set_planning.group_spans(np.array([0, 1]))
    uv, kept_flat = set_planning.loop_coordinates(corners, order, spans, views, layout)
    assert kept_flat == 0
    assert 0.0 < uv[0, 0] < 0.5 < uv[1, 0] < 1.0, "each corner lands in its own group's half of the atlas"


def test_distant_eye_stands_in_for_an_orthographic_view():
    to_world = np.eye(4)
    to_world[:3, 3] = (1.0, 2.0, 3.0)
    location, distance = core_eye.distant_eye(to_world, 10.0)
    assert np.allclose(location, (1.0, 2.0, 3.0 + distance))
    # Rays from it reach the view's edge within the tolerance of parallel.
    assert np.degrees(np.arctan(5.0 / distance)) <= core_eye.PARALLEL_TOLERANCE_DEG + 1e-9


def test_a_distant_eye_stands_behind_the_glass_wherever_its_view_stands_on_the_axis():
    """Parallel rays reflect the same from anywhere along their axis: views on one axis get one eye, at the
    distant eye's distance behind the panes' centre; a perspective eye stays where it is."""
    panes = [(np.array((0.5, 0.0, 0.0)), np.array((0.0, 0.0, 1.0))), (np.array((-0.5, 0.2, 0.0)), np.array((0.0, 0.0, 1.0)))]
    eyes = []
    for back in (3.0, 50.0, 1000.0):
        to_world = np.eye(4)
        to_world[:3, 3] = (0.1, 0.05, back)  # looking down -Z at the panes, from ever farther
        location, distance = core_eye.distant_eye(to_world, 4.0)
        eye = core_eye.Eye(location=location, view_projection=np.eye(4), screen=(64, 48), far=10.0, source="CAMERA",
                           label="", parallel=True, backwards=tuple(core_eye.view_backwards(to_world)),
                           distance=distance)
        eyes.append(eye.reaching(np.full(3, -1.0), np.full(3, 1.0), panes))
    assert np.allclose(eyes[0].location, eyes[1].location) and np.allclose(eyes[0].location, eyes[2].location)
    assert np.allclose(eyes[0].location, (0.1, 0.05, distance))  # the panes lie at z = 0
    assert eyes[0].far >= distance, "its cameras reach back past the glass"
    perspective = core_eye.Eye(location=np.array((0.0, 0.0, 3.0)), view_projection=np.eye(4), screen=(64, 48),
                               far=10.0, source="CAMERA", label="")
    assert np.allclose(perspective.reaching(np.full(3, -1.0), np.full(3, 1.0), panes).location, (0.0, 0.0, 3.0))


def test_view_eye_of_perspective_and_orthographic_views():
    view = np.eye(4)
    view[:3, 3] = (0.0, 0.0, -5.0)  # the eye at z = +5 looking down -Z
    window = np.diag((1.0, 1.0, -1.0, 1.0))
    state = core_eye.ViewState(tuple(map(tuple, view)), tuple(map(tuple, window)), 100, 80, True, False, "V")
    assert np.allclose(core_eye.view_eye(state).location, (0.0, 0.0, 5.0))
    ortho = core_eye.view_eye(SimpleNamespace(**{**state.__dict__, "perspective": False}))
    assert ortho.parallel and ortho.location[2] > 1000.0, "an orthographic view is drawn for a distant eye"


def test_set_settings_decide_the_curvature_mode_in_one_place():
    assert SetSettings(correction="VERTEX").corrected and not SetSettings().corrected
    assert not SetSettings(correction="VERTEX", correction_margin=0.0).widens
    assert not SetSettings(draw_mode="VIEWPORT").tracks_changes
    assert SetSettings().with_overrides(culling=False, lod=None).culling is False
    assert projection.facet_camera  # the camera builder the plans use


def test_an_orthographic_views_panes_may_widen_further():
    """Parallel rays see each pane through a narrow tube: its frustum may widen four times as far (at most 8)."""
    settings = SetSettings(correction="PIXEL", correction_margin=2.0, culling=False, lod=False)
    assert settings.frustum_margin(False) == 2.0
    assert settings.frustum_margin(True) == set_settings.MAX_MARGIN == 8.0
    assert SetSettings(correction_margin=0.5).frustum_margin(True) == 0.5 * set_settings.PARALLEL_MARGIN_SCALE
    assert SetSettings(correction_margin=0.0).frustum_margin(True) == 0.0

    pane = _panel_facets(8)[4]
    perspective = _eye(pane.centre - 3.0 * pane.normal, target=pane.centre)
    parallel = replace(perspective, parallel=True)
    # What the curve reflects reaches six half sizes to the side of the pane, seen from its mirrored eye.
    virtual_eye = perspective.location - 2 * ((perspective.location - pane.centre) @ pane.normal) * pane.normal
    wide = pane.centre + pane.axis_u * 6.0 * pane.half_size[0]
    points = np.array([virtual_eye + (wide - virtual_eye) * 1.5])
    # The tile has the pane's shape, so its square texels show the pane and no more.
    tile = atlas.Tile(0, 0, 2 * atlas.GUTTER + int(round(60 * pane.half_size[0] / pane.half_size[1])),
                      2 * atlas.GUTTER + 60)

    def extent(eye, mode_settings, hits=False):
        camera = set_planning.plan_group_view(pane, [pane], tile, eye, mode_settings, points, None, hits).view.camera
        return camera.left, camera.right, camera.top - camera.bottom

    # Fitted to the same tile (its gutter grows every frustum alike), in half sizes of the pane at depth 3.
    half = pane.half_size[0] / 3.0
    follow = replace(settings, correction="VERTEX")
    for eye, reach in ((perspective, 3.0), (parallel, 6.0)):
        # Follow Curve grows about the pane's centre, to the margin's cap (1 + 2 half sizes, or all six).
        left, right, height = extent(eye, follow)
        assert (right - left) == pytest.approx(2.0 * reach * half * _gutter_growth(tile), rel=1e-6)
        # Exact, from where the rays leave the scene, or from their hits: the same, about the same centre.
        for hits in (False, True):
            exact_left, exact_right, exact_height = extent(eye, settings, hits)
            assert (exact_left, exact_right) == pytest.approx((left, right), rel=1e-6)
        # A pane widened sideways keeps its height: square pixels would have grown it as much as its width.
        for h in (height, exact_height):
            assert h < 1.1 * 2.0 * pane.half_size[1] / 3.0


def _gutter_growth(tile):
    return tile.width / (tile.width - 2 * atlas.GUTTER)


def test_group_sights_of_a_whole_set_are_each_groups_own():
    """One visibility test over every member of the set gives each group what testing its members alone gives."""
    panes = _panel_facets(12)
    eye = _eye((0.3, -0.5, 1.1), target=(1.5, 2.0, 1.0))  # panes 0-4 lie off-screen, 5-11 on it
    tiny = replace(panes[6], half_size=panes[6].half_size * 1e-4)
    groups = [panes[0:3], [tiny], panes[4:6], [], panes[7:12]]  # unseen, sub-pixel, half seen, empty, seen
    sights = set_planning.group_sights(groups, eye)
    assert sights[3] is None
    for group, sight in zip(groups, sights):
        if not group:
            continue
        shown, reasons, pixels = planning.visible_on_screen_many(group, eye.location, eye.view_projection,
                                                                 *eye.screen, two_sided=True)
        assert sight.seen == bool(shown.any()) and sight.extent == pytest.approx(float(pixels.max()))
        assert sight.reason == ("" if shown.any() else reasons[0])
    assert {s.seen for s in sights if s is not None} == {True, False}, "the set mixes seen and unseen groups"
    assert sights[1].reason == "sub-pixel"


def test_cross_is_numpys():
    rng = np.random.default_rng(3)
    for a, b in rng.normal(size=(20, 2, 3)):
        np.testing.assert_allclose(projection.cross(a, b), np.cross(a, b), atol=1e-12)
