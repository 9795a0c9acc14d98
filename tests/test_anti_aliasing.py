"""Anti-aliased pane images (render/downsample.py): k x k samples per texel, averaged, the depth the nearest.

Renders (the add-on's Render operators, batch renders, bakes) draw with the
set's Render anti-aliasing, everything else with its Viewport one.
"""

import numpy as np
import pytest


def _blender():
    return pytest.importorskip("bpy")


def test_a_supersampled_atlas_is_the_atlas_drawn_k_times_larger_and_box_filtered(addon):
    """The same cameras into tiles k times larger, averaged by numpy: the colour to float rounding, the depth the
    least of each texel's samples. One sample per texel (Off) is told apart from both."""
    bpy = _blender()
    from curved_glass_reflections.benchmark import cases
    from curved_glass_reflections.core import atlas
    from curved_glass_reflections.render import atlas_renderer, scene_batches, shaders
    from curved_glass_reflections.render.gpu_context import ensure_gpu
    from curved_glass_reflections.scene.runtime import RUNTIME
    from curved_glass_reflections.scene.views import plan_views

    ensure_gpu()
    scene, built = cases.build_room(80.0, emission_only=True, segments=16, size=(96, 72), rows=4)
    glass = built["glass"]
    cases.facetize(glass, 4, 48)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    planned = plan_views(glass, scene, depsgraph, culling=False, lod=False)
    views = [v for v in planned.views if v is not None]
    cache, pool = RUNTIME.caches()
    items = scene_batches.collect_draw_items(depsgraph, cache, shaders.surface_shader(), {glass.name}, {})
    lighting, background = scene_batches.scene_lighting(scene, depsgraph), scene_batches.world_color(scene)
    width, height, k = planned.width, planned.height, 4

    def draw(w, h, drawn, factor=1):
        return atlas_renderer.render_atlas(w, h, drawn, items, lighting, background, pool, with_depth=True,
                                           supersampling=factor)

    sampled, timings = draw(width, height, views, k)
    assert timings.extra["supersampling"] == k
    large_views = [atlas.TileView(atlas.Tile(*(k * v for v in (t.x, t.y, t.width, t.height))), view.camera)
                   for view in views for t in (view.tile,)]
    blocks = draw(k * width, k * height, large_views)[0].reshape(height, k, width, k, 4)
    single = draw(width, height, views)[0]
    inside = np.zeros((height, width), dtype=bool)
    for view in views:
        t = view.tile
        inside[t.y:t.y + t.height, t.x:t.x + t.width] = True
    mean = blocks[..., :3].mean(axis=(1, 3))
    nearest = blocks[..., 3].min(axis=(1, 3))
    apart = np.abs(sampled[..., :3] - mean)[inside]
    point_sampled = np.abs(single[..., :3] - mean)[inside]
    mixed = inside & (blocks[..., 3].max(axis=(1, 3)) > 1.2 * nearest)  # texels across a silhouette
    print(f"\n{k} x {k}: {apart.max():.2e} from the box-filtered large atlas; one sample per texel "
          f"{point_sampled.mean():.4f} (mean); {mixed.sum()} texels across a silhouette")
    assert apart.max() <= 1e-5 * max(1.0, float(mean.max()))
    assert np.array_equal(sampled[..., 3][inside], nearest[inside])
    assert mixed.sum() > 20
    assert point_sampled.mean() > 100 * max(float(apart.mean()), 1e-7)


def _smooth_room(radius):
    """The paper room of smooth glass (64 x 4), its Cycles mirror reference (16 samples) and glass mask, 16 panes of
    256 px."""
    from curved_glass_reflections.benchmark import cases, curvature_scenes, imaging

    scene, glass = curvature_scenes.room_case(radius, 64, 4, (320, 240))
    reference, _ = cases.with_material(glass, imaging.mirror_material(),
                                       lambda: imaging.render_linear(scene, 16, seed=7))
    mask = imaging.glass_mask(scene, glass)
    cases.facetize(glass, 16, 256)
    return scene, glass, reference, mask


def test_renders_draw_with_the_render_anti_aliasing_and_score_higher(addon):
    """The paper room, R = 100 cm, smooth glass, 16 panes of 256 px, Exact, against Cycles' mirror.

    The viewport's update draws with Viewport anti-aliasing (Off), the render's with Render (4 x 4); each
    switch redraws every pane although nothing moved (a tile drawn with other anti-aliasing is not kept).
    """
    bpy = _blender()
    from curved_glass_reflections.benchmark import imaging
    from curved_glass_reflections.scene.update import update_glass

    scene, glass, reference, mask = _smooth_room(100.0)
    settings = glass.curved_glass
    settings.correction = "PIXEL"
    assert (settings.viewport_anti_aliasing, settings.render_anti_aliasing) == ("1", "4")  # the defaults
    scene.curved_glass.use_dirty = True  # change tracking on, as by default: it must not keep those panes
    scores, factors = {}, []
    for for_render in (False, True, False):
        stats = update_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), for_render=for_render)
        factors.append((stats.supersampling, stats.pane_scale))
        assert stats.rendered == stats.groups, "a pane drawn with other anti-aliasing was kept"
        ours, _ = imaging.render_linear(scene, 16, seed=7)
        scores.setdefault(for_render, imaging.psnr(ours, reference, mask))
    print(f"\nExact, R = 100 cm, 16 panes: viewport (Off) {scores[False]:.2f} dB, render (4 x 4) {scores[True]:.2f} dB")
    # Exact spends the render's 4 x 4 on panes (and its image) of twice the texels, each drawn with 2 x 2 samples.
    assert factors == [(1, 1), (2, 2), (1, 1)]
    assert scores[True] >= scores[False] + 0.5


def test_exact_renders_search_finer_panes_and_score_higher(addon, monkeypatch):
    """R = 200 cm, where the concave glass spreads each pane's rays over twice its width: Exact's render
    spends its 4 x 4 samples on panes and a glass image of twice the texels, and scores above the same samples
    spent on 1x panes."""
    bpy = _blender()
    from curved_glass_reflections.benchmark import imaging
    from curved_glass_reflections.core.set_settings import SetSettings
    from curved_glass_reflections.scene.update import update_glass

    scene, glass, reference, mask = _smooth_room(200.0)
    glass.curved_glass.correction = "PIXEL"
    scores = {}
    for scale in (2, 1):
        if scale == 1:
            monkeypatch.setattr(SetSettings, "pane_scale", property(lambda self: 1))
        stats = update_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
        assert (stats.pane_scale, stats.supersampling * stats.pane_scale) == (scale, 4)
        assert stats.rendered == stats.groups
        # The glass's image is the search's, at the panes' scale: the material reads it through the same coordinates.
        assert tuple(glass.curved_glass.image.size) == tuple(scale * n for n in glass.curved_glass.atlas_size)
        ours, _ = imaging.render_linear(scene, 16, seed=7)
        scores[scale] = imaging.psnr(ours, reference, mask)
    print(f"\nExact, R = 200 cm, 16 panes, 4 x 4: 1x panes {scores[1]:.2f} dB, 2x panes {scores[2]:.2f} dB")
    assert scores[2] >= scores[1] + 1.0
