"""render/atlas_renderer.render_atlas's partial draws: only the drawn rectangles cleared and read back, and the
draw order (opaque items nearest first)."""

import numpy as np
import pytest


def _room(bpy):
    """The paper room (R = 80 cm, 4 panes of 48 px): its planned views, draw items, lighting and background."""
    from curved_glass_reflections.benchmark import cases
    from curved_glass_reflections.render import scene_batches, shaders
    from curved_glass_reflections.render.gpu_context import ensure_gpu
    from curved_glass_reflections.scene.runtime import RUNTIME
    from curved_glass_reflections.scene.views import plan_views

    ensure_gpu()
    scene, built = cases.build_room(80.0, segments=16, size=(96, 72), rows=4)
    glass = built["glass"]
    cases.facetize(glass, 4, 48)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    planned = plan_views(glass, scene, depsgraph, culling=False, lod=False)
    cache, pool = RUNTIME.caches()
    items = scene_batches.collect_draw_items(depsgraph, cache, shaders.surface_shader(), {glass.name}, {})
    return (planned, [v for v in planned.views if v is not None], items, scene_batches.scene_lighting(scene, depsgraph),
            scene_batches.world_color(scene), pool)


@pytest.mark.parametrize("with_depth", [True, False])
def test_a_few_regions_read_back_alone_equal_the_whole_atlas_there(addon, with_depth):
    """Small regions (the sparse path: cleared and read back alone) hold what a whole draw holds there, to the bit;
    every other texel is the clear colour. Regions over most of the atlas (one read of all of it) do the same."""
    bpy = pytest.importorskip("bpy")
    from curved_glass_reflections.core import exact
    from curved_glass_reflections.render import atlas_renderer

    planned, views, items, lighting, background, pool = _room(bpy)
    width, height = planned.width, planned.height

    def draw(regions=None):
        return atlas_renderer.render_atlas(width, height, views, items, lighting, background, pool,
                                           with_depth=with_depth, regions=regions)

    whole, _ = draw()
    clear = np.array([*background[:3], exact.SKY_DEPTH if with_depth else 1.0], dtype=np.float32)
    small = [(v.tile.x + 3, v.tile.y + 5, v.tile.width // 3, v.tile.height // 4) if i % 2 == 0 else (0, 0, 0, 0)
             for i, v in enumerate(views)]
    large = [(v.tile.x, v.tile.y, v.tile.width, v.tile.height - 2) for v in views]
    assert sum(w * h for _x, _y, w, h in small) < atlas_renderer.SPARSE_SHARE * width * height
    assert sum(w * h for _x, _y, w, h in large) > atlas_renderer.SPARSE_SHARE * width * height
    for regions in (small, large):
        part, timings = draw(regions)
        assert timings.rendered == sum(1 for _x, _y, w, h in regions if w > 0 and h > 0)
        inside = np.zeros((height, width), dtype=bool)
        for x, y, w, h in regions:
            inside[y:y + h, x:x + w] = True
        assert np.array_equal(part[inside], whole[inside])
        assert (part[~inside] == clear).all()
        assert not (whole[inside] == clear).all(axis=1).all()  # the regions show the room, not the clear colour
        assert timings.extra.get("depth_in_alpha", False) == with_depth


def test_nothing_to_draw_is_the_clear_colour_without_the_gpu_pass(addon):
    """Every region empty: the clear colour everywhere (the view depth SKY_DEPTH in alpha), nothing drawn."""
    bpy = pytest.importorskip("bpy")
    from curved_glass_reflections.core import exact
    from curved_glass_reflections.render import atlas_renderer

    planned, views, items, lighting, background, pool = _room(bpy)
    pixels, timings = atlas_renderer.render_atlas(planned.width, planned.height, views, items, lighting, background,
                                                  pool, with_depth=True, regions=[(0, 0, 0, 0)] * len(views))
    assert pixels.shape == (planned.height, planned.width, 4) and pixels.dtype == np.float32
    assert (pixels == np.float32([*background[:3], exact.SKY_DEPTH])).all()
    assert timings.rendered == 0 and timings.draw_calls == 0 and timings.extra["depth_in_alpha"]


def test_front_to_back_orders_by_distance_and_keeps_ties_in_order():
    from curved_glass_reflections.render.atlas_renderer import front_to_back

    centres = np.array([[5.0, 0, 0], [1.0, 0, 0], [0, -3.0, 0], [0, 0, 1.0], [9.0, 9, 9]])
    assert front_to_back(centres, np.zeros(3)).tolist() == [1, 3, 2, 0, 4]
    assert front_to_back(centres, np.array([9.0, 9, 9])).tolist()[0] == 4
    assert front_to_back(np.zeros((0, 3)), np.zeros(3)).tolist() == []
