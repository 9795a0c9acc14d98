"""Exact's pane frusta fitted to where their glass's rays meet the scene, in Blender (bpy module)."""

import numpy as np
import pytest


def _frusta(scene, glass, with_rays=True):
    """(left, right, bottom, top) of every pane camera of glass's set under Exact, as an update plans them."""
    import bpy
    from curved_glass_reflections.scene import draw, glass_sets, views
    from curved_glass_reflections.scene.eye import current_eye
    from curved_glass_reflections.scene.runtime import RUNTIME

    glass.curved_glass.correction = "PIXEL"
    depsgraph = bpy.context.evaluated_depsgraph_get()
    members = glass_sets.set_members(glass, scene)
    settings = glass_sets.read_settings(members, scene)
    skip = {m.name for m in members}
    rays = draw.ray_scene(depsgraph, skip, {}, glass.name, shaded=True) if with_rays else None
    RUNTIME.rays.clear()
    planned = views.facet_views(members, current_eye(scene, depsgraph), settings, depsgraph, RUNTIME, rays)
    return np.array([(v.camera.left, v.camera.right, v.camera.bottom, v.camera.top) for v in planned.views])


def test_glass_meshed_as_one_row_gets_the_frusta_of_many_rows(addon, monkeypatch):
    from curved_glass_reflections.benchmark import cases, curvature_scenes
    from curved_glass_reflections.core import pane_fit

    def frusta(rows):
        scene, glass = curvature_scenes.room_case(100.0, 64, rows, (64, 48))
        cases.facetize(glass, 16, 64)
        return _frusta(scene, glass)

    many = frusta(16)
    widths = many[:, 1] - many[:, 0]
    gap = np.abs((frusta(1) - many)).max() / widths.min()
    assert gap < 0.03, "rays from inside each pane, not only its ends"
    # Cast from the mesh's corners alone, one row of quads sees only the floor and ceiling's hits.
    monkeypatch.setattr(pane_fit, "SAMPLES_PER_PANE", 1)
    corners_only = np.abs((frusta(1) - many)).max() / widths.min()
    assert corners_only > 3 * max(gap, 0.01)


def test_an_open_street_spreads_no_pane_over_what_its_rays_do_not_meet(addon):
    from curved_glass_reflections.benchmark import cases, curvature_scenes

    scene, glass = curvature_scenes.build_street_facade(64, 2, (64, 48))
    cases.facetize(glass, 16, 64)
    fitted, bounded = _frusta(scene, glass), _frusta(scene, glass, with_rays=False)
    area = lambda f: (f[:, 1] - f[:, 0]) * (f[:, 3] - f[:, 2])  # noqa: E731
    # Towards where the rays leave the scene's bounds, the panes reach past what they meet: the middle
    # panes, whose rays meet the street's buildings, spread over a fifth less.
    ratio = area(fitted) / area(bounded)
    assert (ratio <= 1.0 + 1e-6).all() and (ratio <= 0.85).mean() >= 0.25 and ratio.min() < 0.8


def test_clear_forgets_the_frustum_rays(addon):
    """Exact's frustum rays are kept between updates; clearing the glass leaves none of them behind."""
    import bpy
    from blender_support import select_only
    from curved_glass_reflections.benchmark import cases, curvature_scenes
    from curved_glass_reflections.scene.runtime import EXACT_FRUSTA, RUNTIME

    scene, glass = curvature_scenes.build_convex_panel(32, 1, (64, 48))
    cases.facetize(glass, 8, 32)
    glass.curved_glass.correction = "PIXEL"
    select_only(glass)
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert glass.name + EXACT_FRUSTA in RUNTIME.rays, "the update cast the frusta's rays"
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    assert not [key for key in RUNTIME.rays if key.startswith(glass.name)]
