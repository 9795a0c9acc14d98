"""Exact's search kept where nothing its rays read changed (core/exact_reuse.py, scene/exact_changes.py).

While the glass, the eye and a pane's row stand still, a texel's search reads only the pane image's texels
along its ray's image: the box of that path (core.exact_reuse.ray_boxes) must hold every lookup the search
makes, and a search that keeps every texel whose box misses what changed must give the image a search from
scratch gives, bit for bit, while drawing a small part of it.
"""

import types

import numpy as np
import pytest

from curved_glass_reflections.core import exact, exact_reuse
from test_exact import _pane, _scene_depth


def _bent_glass(count, seed):
    """Points on the pane (x in [-0.5, 0.5], z in [-0.25, 0.25]) with normals bent up to 30 degrees."""
    rng = np.random.default_rng(seed)
    points = np.column_stack((rng.uniform(-0.5, 0.5, count), np.zeros(count), rng.uniform(-0.25, 0.25, count)))
    normals = np.column_stack((rng.uniform(-0.5, 0.5, count), -np.ones(count), rng.uniform(-0.5, 0.5, count)))
    return points, normals


@pytest.mark.parametrize("scene", ["wall", "posts before the sky", "posts before a far wall"])
def test_the_ray_boxes_hold_every_lookup_the_search_makes(scene):
    facet, eye, tile, camera = _pane()
    width, height = 256, 128
    depth, _posts = _scene_depth(scene, camera, tile, width, height)
    row = exact.pane_row(camera, tile, width, height,
                         exact.mean_distance(depth[tile.y:tile.y + tile.height, tile.x:tile.x + tile.width],
                                             camera.near))
    points, normals = _bent_glass(4000, seed=3)
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    directions = exact.reflect((eye - points) / np.linalg.norm(eye - points, axis=1, keepdims=True), unit)
    lookups = []

    def sample_depth(uv):
        lookups.append(np.array(uv, dtype=np.float64))
        return exact.nearest(depth, uv)

    uv, hit, outside, _world, _unseen = exact.search(row, sample_depth, points, directions)
    boxes = exact_reuse.ray_boxes(row, points, normals, eye)
    finite = np.isfinite(boxes).all(axis=1)
    assert finite.mean() > 0.9, "most rays run away from the pane's camera: their boxes are bounded"
    size = np.array((width, height), dtype=np.float64)
    reach = exact_reuse.MARGIN - 1e-3  # every lookup lies on the path; the box adds the lookups' reach
    read = np.stack(lookups + [uv]) * size  # (lookups, rays, 2) in texels: the depths, then the colour's
    # The start's four next texels are read a texel off the path (the box's reach holds them too).
    reach = np.full((len(read), 1, 1), reach)
    reach[1:5] -= 1.0
    inside = ((read >= boxes[None, :, :2] + reach) & (read <= boxes[None, :, 2:] - reach)).all(axis=2)
    # Where the linear steps found no bracket, its refinement (the far end, then the secant steps: after the
    # start and its four next texels, the near and the linear samples and the near end) reads points off the
    # ray, which decide nothing: the ray shows its vanishing point's image.
    first = 5 + len(exact.sample_steps()) + 1
    refinement = slice(first, first + 1 + exact.SECANT_STEPS)
    inside[refinement] |= ~hit
    inside = inside.all(axis=0)
    assert inside[finite & ~outside].all(), f"{(~inside[finite & ~outside]).sum()} rays read outside their box"
    area = np.prod(boxes[finite, 2:] - boxes[finite, :2], axis=1)
    print(f"\n{len(lookups)} lookups per ray; boxes a median {np.median(area):.0f} texels "
          f"(the tile {tile.width * tile.height})")
    assert np.median(area) < 0.5 * tile.width * tile.height, "the boxes are smaller than the tile"


def test_a_box_meets_the_changed_texels_its_lookups_could_read():
    boxes = np.array([[10.0, 10.0, 20.0, 20.0]])
    assert exact_reuse.stale(boxes, (19.5, 19.5, 30.0, 30.0)).tolist() == [True]
    assert exact_reuse.stale(boxes, (21.0, 0.0, 30.0, 30.0)).tolist() == [False]
    assert exact_reuse.stale(boxes, (0.0, 0.0, 9.5, 9.5)).tolist() == [False]
    assert exact_reuse.stale(np.array([exact_reuse.EVERY_TEXEL]), (0.0, 0.0, 1.0, 1.0)).tolist() == [True]


# --- in Blender ----------------------------------------------------------------


def test_texels_differ_in_any_channel(addon):
    from curved_glass_reflections.scene import exact_changes

    rng = np.random.default_rng(1)
    a = rng.random((7, 9, 4)).astype(np.float32)
    b = a.copy()
    b[2, 3, 1] += 0.5
    b[5, 0, 3] = np.nan
    b[6, 8, 0] = -0.0 if a[6, 8, 0] == 0.0 else a[6, 8, 0]
    found = exact_changes.texels_differ(a, b)
    assert found.shape == (7, 9)
    assert np.array_equal(found, (a != b).any(axis=2))
    assert found.sum() == 2


def test_the_search_keeps_what_no_change_reaches_and_equals_a_search_from_scratch(addon):
    """Posts before a far wall, a block of the pane image changed: the texels whose rays read it are drawn
    again (one scissor rectangle), the rest kept; the image is the full search's of the changed atlas."""
    from curved_glass_reflections.render import exact_pass, exact_surface
    from curved_glass_reflections.render.atlas_renderer import OffscreenPool
    from curved_glass_reflections.render.gpu_context import ensure_gpu
    from curved_glass_reflections.scene import exact_changes, exact_image

    ensure_gpu()
    _facet, eye, tile, camera = _pane()
    width, height = 256, 128
    depth, _posts = _scene_depth("posts before a far wall", camera, tile, width, height)
    ys, xs = np.mgrid[0:height, 0:width]
    row = exact.pane_row(camera, tile, width, height,
                         exact.mean_distance(depth[tile.y:tile.y + tile.height, tile.x:tile.x + tile.width],
                                             camera.near))
    noise = np.random.default_rng(5).random(xs.shape)
    before = np.stack(((xs + 0.5) / width, (ys + 0.5) / height, noise, depth), axis=2).astype(np.float32)
    after = before.copy()
    block = (slice(tile.y + 40, tile.y + 48), slice(tile.x + 90, tile.x + 100))
    after[block] = (1.0, 0.0, 0.0, 1.2)  # a red thing nearer than the wall
    # The glass over the whole tile (as the update's tile quads), bent outwards, affine in (s, t).
    corners = np.array(((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)))
    uv = np.column_stack(((tile.x + corners[:, 0] * tile.width) / width,
                          (tile.y + corners[:, 1] * tile.height) / height)).astype(np.float32)
    points = np.column_stack((-0.5 + corners[:, 0], np.zeros(4), -0.25 + 0.5 * corners[:, 1]))
    normals = np.column_stack((0.3 * points[:, 0], -np.ones(4), 0.3 * points[:, 2]))
    quad = (uv, points.astype(np.float32), normals.astype(np.float32), np.zeros(4, np.float32),
            np.array(((0, 1, 2), (0, 2, 3)), np.int32))
    rows = exact.data_pixels([row])
    views = [types.SimpleNamespace(tile=tile)]
    quads = exact_image.TileQuads(uv[None], quad[1][None], np.array([[0.0, -1.0, 0.0]], np.float32),
                                  np.zeros(1, np.int64))
    pool = OffscreenPool()
    try:
        surface = exact_surface.surface_image(width, height, (quad[0], quad[1], quad[2], quad[4]), pool)
        search = lambda atlas, *more: exact_pass.search_image(atlas, rows, quad, surface, eye, (0.0, 0.0, 0.0),  # noqa
                                                               pool, *more)
        first, scratch = search(before), search(after)
        changed = exact_changes.changed_rects(after, before, views, {0}, {0})
        drawn = exact_changes.drawn_rects(changed, {}, rows, surface, quads, views, eye)
        again = search(after, changed, drawn)
    finally:
        pool.release()
    x, y, w, h = drawn[0]
    kept = first.copy()
    kept[y:y + h, x:x + w] = exact_pass.kept_over(again[y:y + h, x:x + w], first[y:y + h, x:x + w])
    moved = exact_changes.texels_differ(scratch, first)
    print(f"\nthe block changed {moved.sum()} texels of the glass's image; {w} x {h} drawn again "
          f"of the tile's {tile.width} x {tile.height}")
    assert changed[0] == (tile.x + 90, tile.y + 40, tile.x + 100, tile.y + 48)
    assert moved.sum() > 20, "the block shows in the reflection"
    assert moved[y:y + h, x:x + w].sum() == moved.sum(), "every texel it changed lies in the drawn rectangle"
    assert w * h < 0.5 * tile.width * tile.height
    assert np.array_equal(kept, scratch), "the kept search is the search from scratch, bit for bit"


def test_while_the_apple_falls_exact_searches_only_across_it_and_shows_a_fresh_updates_image(addon, monkeypatch):
    """The R = 80 cm room at 16 facets, every pane redrawn each frame: each update after the first searches a
    small part of the glass's image, and the image is the one an update from scratch draws."""
    import bpy

    from curved_glass_reflections.benchmark import cases, curvature_scenes
    from curved_glass_reflections.render import exact_pass
    from curved_glass_reflections.scene import exact_image
    from curved_glass_reflections.scene import update as scene_update
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = curvature_scenes.room_case(80.0, 128, 16, (160, 120))
    cases.facetize(glass, 16, 256)
    glass.curved_glass.correction = "PIXEL"
    cases.set_update_options(scene, True)
    drawn, real = [], exact_pass.search_image

    def recorded(atlas_pixels, *rest, **options):
        scissors = rest[-1] if len(rest) == 8 else None
        height, width = atlas_pixels.shape[:2]
        drawn.append(width * height if scissors is None else sum(w * h for _x, _y, w, h in scissors.values()))
        return real(atlas_pixels, *rest, **options)

    monkeypatch.setattr(exact_image.exact_pass, "search_image", recorded)
    image = glass.curved_glass
    for frame in range(1, 7):
        scene.frame_set(frame)
        scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
    atlas_area = drawn[0]
    pixels = np.empty(len(image.image.pixels), dtype=np.float32)
    image.image.pixels.foreach_get(pixels)
    RUNTIME.previous.clear()
    scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
    fresh = np.empty_like(pixels)
    image.image.pixels.foreach_get(fresh)
    shares = [round(area / atlas_area, 4) for area in drawn[1:-1]]
    print(f"\nshare of the glass's image searched again, frames 2-6: {shares}")
    assert len(shares) == 5 and max(shares) < 0.1, "the apple crosses a small part of the reflection"
    assert drawn[-1] == atlas_area, "nothing kept: the whole image is searched"
    assert np.abs(pixels - fresh).max() < 1e-5


def test_an_update_after_one_that_failed_mid_search_shows_a_fresh_updates_image(addon):
    """An update takes the last search's image from its state before changing it: one that fails after that
    leaves a state with no search to keep. The next update, with the defaults (only the panes the apple
    crosses redrawn), must then search every pane, not show the others as the background."""
    import bpy

    from curved_glass_reflections.benchmark import cases, curvature_scenes, imaging
    from curved_glass_reflections.scene import update as scene_update
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = curvature_scenes.room_case(80.0, 128, 16, (160, 120))
    cases.facetize(glass, 16, 256)
    glass.curved_glass.correction = "PIXEL"
    cases.set_update_options(scene, False)
    image = glass.curved_glass.image

    def update(frame):
        scene.frame_set(frame)
        stats = scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
        return stats, imaging.image_pixels(image)

    update(1)
    update(2)
    RUNTIME.previous[image.name][2].searched = None  # as an update that failed after taking it leaves it
    stats, after = update(3)
    assert 0 < stats.rendered < 16, "only the panes the apple crosses are redrawn"
    RUNTIME.previous.clear()
    _stats, fresh = update(3)
    assert np.abs(after - fresh).max() < 1e-5
