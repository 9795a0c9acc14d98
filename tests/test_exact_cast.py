"""Exact's cast rays: the texels whose ray meets what no texel of their pane's image shows.

Checked here: the ray scene names the triangle each ray hits (still and
moving objects); render/hit_colours.py shades points as the pane shader
does; in the paper's R = 80 cm room the casts beat the search alone against
Cycles' mirror; and a texel's cast is kept until something that could meet
its ray changed, giving the image a fresh update gives.
"""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from curved_glass_reflections.core.ray_scene import RayScene, RayTarget  # noqa: E402


def _wall(at, count):
    """count unit squares side by side from x = 0, in the plane y = at: (2 count, 3, 3) triangles."""
    out = []
    for k in range(count):
        a, b, c, d = ((k, 0.0, 0.0), (k + 1, 0.0, 0.0), (k + 1, 0.0, 1.0), (k, 0.0, 1.0))
        out += [(a, b, c), (a, c, d)]
    triangles = np.array(out, dtype=np.float64)
    triangles[..., 1] = at
    return triangles


def _target(name, triangles, matrix):
    return RayTarget((name, 0), (name, 1), triangles, matrix, matrix.tobytes())


def test_the_ray_scene_names_the_triangle_each_ray_hits():
    """Still targets (one shared tree) and moving ones (their own trees) both report the target's own triangle."""
    near, far = _wall(2.0, 3), _wall(5.0, 6)
    still_far = _target("far", far, np.identity(4))
    cache = {}
    RayScene([still_far, _target("near", near, np.identity(4))], cache)
    moved = np.identity(4)
    moved[:3, 3] = (1.0, 0.0, 0.0)  # the near wall moves one square along x: it is cast as a moving target
    scene = RayScene([still_far, _target("near", near, moved)], cache)
    assert scene.moving == [1]
    origins = np.array([[0.5, 0.0, 0.25], [2.5, 0.0, 0.75], [4.5, 0.0, 0.2], [1.8, 0.0, 0.9], [-3.0, 0.0, 0.5]])
    directions = np.tile((0.0, 1.0, 0.0), (len(origins), 1))
    hits = scene.cast(origins, directions, 100.0)
    # x = 0.5: the far wall's first square (the near wall moved off it); 2.5 and 1.8: the moved near wall's
    # squares 1 and 0; 4.5: the far wall's fifth square, lower triangle; -3: nothing.
    assert hits.hit.tolist() == [True, True, True, True, False]
    assert hits.target.tolist() == [0, 1, 0, 1, -1]
    square = lambda x, z: 2 * int(x) + (1 if z > x - int(x) else 0)  # noqa: E731 (a, c, d) above the diagonal
    assert hits.triangle.tolist() == [square(0.5, 0.25), square(1.5, 0.75), square(4.5, 0.2), square(0.8, 0.9), -1]
    assert np.allclose(hits.distance[:4], [5.0, 2.0, 5.0, 2.0])


def test_hit_colours_shade_as_the_pane_shader(addon):
    """Lit, textured, emissive and unlit looks, a point light and a sun: the colours the fragment's formula gives,
    each lit on the side its ray sees."""
    from curved_glass_reflections.render import hit_colours
    from curved_glass_reflections.render.atlas_renderer import OffscreenPool
    from curved_glass_reflections.render.gpu_context import ensure_gpu
    from curved_glass_reflections.render.scene_batches import Lighting
    from curved_glass_reflections.render.surface_looks import SurfaceLook

    ensure_gpu()
    width, height = 8, 4
    texels = np.random.default_rng(3).random((height, width, 4)).astype(np.float32)
    texels[..., 3] = 1.0
    image = bpy.data.images.new("cgr cast test", width, height, float_buffer=True)
    image.pixels.foreach_set(texels.ravel())
    image.update()
    looks = [SurfaceLook(base_color=(0.8, 0.5, 0.2, 1.0), emission=(0.05, 0.0, 0.1, 1.0)),
             SurfaceLook(base_color=(1.0, 1.0, 1.0, 1.0), image=image),
             SurfaceLook(base_color=(0.3, 0.6, 0.9, 1.0), unlit=True)]
    count = 60
    rng = np.random.default_rng(4)
    points = rng.normal(size=(count, 3))
    normals = rng.normal(size=(count, 3))
    which = np.arange(count) % 3
    # Texel centres: the bilinear lookup reads exactly one texel there.
    x, y = rng.integers(0, width, count), rng.integers(0, height, count)
    uv = np.column_stack(((x + 0.5) / width, (y + 0.5) / height))
    light_at, light_colour = np.array((0.5, 1.0, 2.0)), np.array((2.0, 1.5, 1.0))
    sun, sun_colour = np.array((0.0, 0.6, 0.8)), np.array((0.3, 0.3, 0.4))
    lighting = Lighting((0.1, 0.12, 0.15), [(*light_at, 1.0), (*sun, 0.0)], [(*light_colour, 0.0), (*sun_colour, 0.0)])
    rays = rng.normal(size=(count, 3))  # the ways the hits were met along: the side each ray sees is lit
    pool = OffscreenPool()
    try:
        got = hit_colours.hit_colours(points, normals, uv, which, looks, lighting, pool, rays=rays)
    finally:
        pool.release()
        bpy.data.images.remove(image)
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    n[np.einsum("ij,ij->i", n, rays) > 0.0] *= -1.0  # the side seen
    towards = light_at - points
    r2 = np.einsum("ij,ij->i", towards, towards)
    irradiance = (np.array((0.1, 0.12, 0.15)) + light_colour * (np.maximum(np.einsum("ij,ij->i", n, towards), 0.0)
                                                                / np.sqrt(r2) / r2)[:, None]
                  + sun_colour * np.maximum(n @ sun, 0.0)[:, None])
    base = np.array([looks[k].base_color[:3] for k in which])
    base[which == 1] *= texels[y[which == 1], x[which == 1], :3]
    expected = np.where((which == 2)[:, None], base, base * irradiance)
    expected[which == 0] += (0.05, 0.0, 0.1)
    assert np.abs(got - expected).max() < 2e-3 * max(1.0, float(expected.max()))


def _room(size):
    from curved_glass_reflections.benchmark import cases, curvature_scenes

    scene, glass = curvature_scenes.room_case(80.0, 128, 16, size)
    cases.facetize(glass, 16, 256)
    glass.curved_glass.correction = "PIXEL"
    return scene, glass


def _recording_casts(monkeypatch, cast=True):
    """Each update's (texels looked at, rays cast), in a list; cast False: the search's colours are kept."""
    from curved_glass_reflections.scene import exact_casts

    counts, real = [], exact_casts.cast_unseen

    def recorded(texels, surface, eye, background, scene_cast, pool, timings, *rest):
        if not cast:
            counts.append((int(texels.sum()), 0))
            return None, exact_casts.CastPixels(np.zeros(0, dtype=np.int64), np.zeros((0, 3), dtype=np.float32))
        out = real(texels, surface, eye, background, scene_cast, pool, timings, *rest)
        counts.append((timings.extra["cast"], timings.extra["recast"]))
        return out

    monkeypatch.setattr(exact_casts, "cast_unseen", recorded)
    return counts


def test_casts_show_what_the_sill_hides_from_the_panes(addon, monkeypatch):
    """The R = 80 cm room at 16 facets: rays passing just over the sill meet the wall 3 m away, which the panes'
    cameras see hidden by the sill. Cast, they score clearly better against Cycles' mirror than the search alone."""
    from curved_glass_reflections.benchmark import cases, imaging
    from curved_glass_reflections.scene import update as scene_update

    scores, counts = {}, {}
    for cast in (False, True):
        scene, glass = _room((200, 150))
        if not scores:
            reference, _ = cases.with_material(glass, imaging.mirror_material(),
                                               lambda: imaging.render_linear(scene, 24, seed=7))
            mask = imaging.glass_mask(scene, glass)
        counts[cast] = _recording_casts(monkeypatch, cast)
        scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
        ours, _ = imaging.render_linear(scene, 24, seed=7)
        scores[cast] = imaging.psnr(ours, reference, mask)
        monkeypatch.undo()
    print(f"\nR = 80 cm, 16 facets: {counts[True][0][1]} texels cast; search alone {scores[False]:.2f} dB, "
          f"with the casts {scores[True]:.2f} dB")
    assert counts[True][0][1] > 500
    assert scores[True] >= scores[False] + 1.5


def _glass_pixels(glass):
    image = glass.curved_glass.image
    pixels = np.empty(len(image.pixels), dtype=np.float32)
    image.pixels.foreach_get(pixels)
    return pixels


def test_casts_are_kept_until_something_they_could_meet_changes(addon, monkeypatch):
    """With the add-on's defaults (only what changed is redrawn): nothing changed, nothing is looked at; an object
    moved across no cast ray recasts none; one put across some cast rays recasts those, and the image is the one
    a fresh update (nothing kept) draws."""
    from curved_glass_reflections.benchmark import cases
    from curved_glass_reflections.scene import update as scene_update
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = _room((160, 120))
    cases.set_update_options(scene, False)

    def new_object(name, location, size):
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata([(x, y, z) for x in (0, size) for y in (0, size) for z in (0, size)], [],
                         [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
        obj = bpy.data.objects.new(name, mesh)
        obj.location = location
        scene.collection.objects.link(obj)
        return obj

    far_away = new_object("cgr far cube", (0.0, 0.0, -80.0), 0.5)
    counts = _recording_casts(monkeypatch)
    update = lambda: scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())  # noqa: E731
    update()
    unseen, cast = counts[-1]
    assert unseen > 500 and cast == unseen, "the first update casts every unseen texel"
    stats = RUNTIME.stats_for(glass.name)
    assert stats.correction.startswith(f"{unseen} texels ray cast ({unseen} cast this update)"), stats.correction
    assert update().rendered == 0 and len(counts) == 1, "nothing changed: nothing drawn, searched or cast"
    assert f"{unseen} texels ray cast (0 cast this update)" in RUNTIME.stats_for(glass.name).correction
    far_away.location.x += 1.0
    update()
    assert counts[-1] == (unseen, 0), "every unseen texel is looked at again; no ray crosses the moved cube"
    # A small block halfway along one cast ray that met the room.
    casts = RUNTIME.previous[glass.curved_glass.image.name][2].casts
    ray = int(np.nonzero(casts.hits.hit)[0][len(casts.texels) // 2])
    centre = casts.origins[ray] + 0.5 * casts.hits.distance[ray] * casts.directions[ray]
    new_object("cgr block", tuple(centre - 0.05), 0.1)
    update()
    looked, recast = counts[-1]
    print(f"\n{unseen} unseen texels; the block recast {recast} of the {looked} looked at")
    assert 0 < recast < looked
    incremental = _glass_pixels(glass)
    RUNTIME.previous.clear()
    update()
    assert counts[-1][1] == counts[-1][0], "nothing kept: every unseen texel cast"
    assert np.abs(_glass_pixels(glass) - incremental).max() < 1e-5


def test_casts_kept_while_the_unseen_texels_change_show_a_fresh_updates_image(addon, monkeypatch):
    """The street façade at 8 facets with the add-on's defaults: as the apple falls, texels become unseen and
    seen again, so the list of cast texels changes between updates, and only its changes are worked on (the rest
    carried over). Every update's image is the one a fresh update (nothing kept) draws."""
    from curved_glass_reflections.benchmark import cases, curvature_scenes
    from curved_glass_reflections.core import cast_rays
    from curved_glass_reflections.scene import update as scene_update
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = curvature_scenes.build_street_facade(128, 16, (160, 120))
    cases.facetize(glass, 8, 128)
    glass.curved_glass.correction = "PIXEL"
    cases.set_update_options(scene, False)
    counts = _recording_casts(monkeypatch)
    lists, real_list = [], cast_rays.texel_list

    def recorded_list(unseen, before, ray_key, rewritten=None):
        flat, at = real_list(unseen, before, ray_key, rewritten)
        lists.append((before is not None and len(flat) == len(before.texels) and bool((at >= 0).all()),
                      int((at >= 0).sum())))
        return flat, at

    monkeypatch.setattr(cast_rays, "texel_list", recorded_list)
    update = lambda: scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())  # noqa: E731
    changed_lists = 0
    for frame in range(1, 9):
        scene.frame_set(frame)
        update()
        incremental = _glass_pixels(glass)
        same, carried = lists[-1]
        changed_lists += int(not same and carried > 0)
        kept = RUNTIME.previous[glass.curved_glass.image.name]
        RUNTIME.previous.clear()
        update()
        assert counts[-1][1] == counts[-1][0], "nothing kept: every unseen texel cast"
        assert np.abs(_glass_pixels(glass) - incremental).max() < 1e-5, f"frame {frame}"
        RUNTIME.previous[glass.curved_glass.image.name] = kept  # the next frame builds on the incremental one
    print(f"\nthe list of cast texels changed (and was carried over) in {changed_lists} of 7 updates")
    assert changed_lists >= 2


def test_glass_read_afresh_every_update_keeps_no_cast(addon, monkeypatch):
    """Very large glass has no key to tell it unchanged (scene.mesh_io.CACHED_LOOPS): it may have changed
    unreported, so no cast ray of its texels is kept, whatever else stood still."""
    from curved_glass_reflections.scene import mesh_io
    from curved_glass_reflections.scene import update as scene_update

    monkeypatch.setattr(mesh_io, "CACHED_LOOPS", 0)
    scene, glass = _room((160, 120))
    counts = _recording_casts(monkeypatch)
    for _frame in range(2):
        scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
    (first_unseen, first_cast), (unseen, cast) = counts[0], counts[-1]
    assert first_unseen > 500 and first_cast == first_unseen
    assert cast == unseen == first_unseen, "every unseen texel cast again"


def test_hits_on_instances_take_their_own_instances_look_and_placement(addon):
    """Two instances of a collection (a two-material square) and the square itself: the ray targets and the drawn
    items name the same instances, and each cast hit is shaded with the material of the slot it hit."""
    from blender_support import emission_material, fresh_file, mesh_object

    from curved_glass_reflections.core.ray_scene import RayScene
    from curved_glass_reflections.render import hit_colours, shaders
    from curved_glass_reflections.render.atlas_renderer import OffscreenPool
    from curved_glass_reflections.render.gpu_context import ensure_gpu
    from curved_glass_reflections.render.scene_batches import BatchCache, Lighting, collect_draw_items
    from curved_glass_reflections.scene import exact_casts, ray_targets

    fresh_file()
    ensure_gpu()
    red, blue = emission_material("cgr red", (1.0, 0.0, 0.0)), emission_material("cgr blue", (0.0, 0.0, 1.0))
    kit = bpy.data.collections.new("cgr kit")
    # Two triangles in the plane y = 0 (x in [0, 2], z in [0, 1]): the left one red, the right one blue.
    square = mesh_object("cgr square", [(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1), (2, 0, 0), (2, 0, 1)],
                         [(0, 1, 2, 3), (1, 4, 5, 2)], collection=kit)
    square.data.materials.append(red)
    square.data.materials.append(blue)
    square.data.polygons[1].material_index = 1
    bpy.context.scene.collection.children.link(kit)
    placements = [(0.0, 5.0, 0.0), (10.0, 8.0, 0.0)]
    for k, at in enumerate(placements):
        holder = bpy.data.objects.new(f"cgr instance {k}", None)
        holder.instance_type, holder.instance_collection = "COLLECTION", kit
        holder.location = at
        bpy.context.scene.collection.objects.link(holder)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    items = collect_draw_items(depsgraph, BatchCache(), shaders.surface_shader(), set(), {})
    targets = ray_targets.collect_ray_targets(depsgraph, ray_targets.TriangleCache(with_surface=True), set(), set())
    assert [t.key for t in targets] == [(i.owner, k) for k, i in enumerate(items)] == [
        ("cgr square", 0), ("cgr square", 1), ("cgr square", 2)]
    scene = RayScene(targets)
    # Rays along +y from x = 0.5 (red) and 1.5 (blue) of the square itself, then of the first instance.
    origins = np.array([[0.5, -1.0, 0.6], [1.5, -1.0, 0.6], [10.5, 1.0, 0.6], [11.5, 1.0, 0.6]])
    directions = np.tile((0.0, 1.0, 0.0), (4, 1))
    hits = scene.cast(origins, directions, 100.0)
    assert hits.hit.all()
    assert np.allclose(hits.distance, [1.0, 1.0, 7.0, 7.0])
    normals, uv, which, looks = exact_casts._hit_looks(scene, hits, items, np.flatnonzero(hits.hit))
    pool = OffscreenPool()
    try:
        colours = hit_colours.hit_colours(hits.points, normals, uv, which, looks, Lighting((0, 0, 0), [], []), pool)
    finally:
        pool.release()
    assert np.allclose(colours, [(1, 0, 0), (0, 0, 1), (1, 0, 0), (0, 0, 1)], atol=1e-4)
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    assert np.allclose(np.abs(unit[:, 1]), 1.0)


def test_the_draw_walks_ray_targets_are_the_depsgraph_walks(addon):
    """One walk of the depsgraph serves the draw and the rays: the targets made from the drawn items equal the
    ones the ray targets' own walk makes (collection instances, other glass left out), until a mesh changes
    (then the walk builds it); what stands still keeps its bounds, what moved is bounded again."""
    from blender_support import fresh_file, mesh_object

    from curved_glass_reflections.core.ray_scene import world_bounds
    from curved_glass_reflections.render import shaders
    from curved_glass_reflections.render.gpu_context import ensure_gpu
    from curved_glass_reflections.render.scene_batches import BatchCache, collect_draw_items
    from curved_glass_reflections.scene import ray_targets

    fresh_file()
    ensure_gpu()
    kit = bpy.data.collections.new("cgr kit")
    mesh_object("cgr square", [(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)], [(0, 1, 2, 3)], collection=kit)
    bpy.context.scene.collection.children.link(kit)
    for k, at in enumerate([(0.0, 5.0, 0.0), (10.0, 8.0, 0.0)]):
        holder = bpy.data.objects.new(f"cgr instance {k}", None)
        holder.instance_type, holder.instance_collection = "COLLECTION", kit
        holder.location = at
        bpy.context.scene.collection.objects.link(holder)
    block = mesh_object("cgr block", [(0, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 3)], [(0, 1, 2), (0, 2, 3)])
    mesh_object("cgr other glass", [(0, 3, 0), (1, 3, 0), (1, 3, 1)], [(0, 1, 2)])
    see_through = {"cgr other glass": 0.25}
    batches, cache = BatchCache(), ray_targets.TriangleCache(with_surface=True)

    def both():
        depsgraph = bpy.context.evaluated_depsgraph_get()
        items = collect_draw_items(depsgraph, batches, shaders.surface_shader(), set(), see_through)
        return items, depsgraph

    items, depsgraph = both()
    assert ray_targets.targets_from_items(items, cache, see_through) is None  # nothing built yet
    walked = ray_targets.collect_ray_targets(depsgraph, cache, set(), see_through)
    made = ray_targets.targets_from_items(items, cache, see_through)
    assert [t.key for t in walked] == [t.key for t in made] == [
        ("cgr square", 0), ("cgr square", 1), ("cgr square", 2), ("cgr block", 0)]
    for a, b in zip(walked, made):
        assert a.mesh_key == b.mesh_key and a.state == b.state and a.triangles is b.triangles
        assert a.surface is b.surface and np.array_equal(a.matrix, b.matrix)
        assert np.array_equal(a.box_min, b.box_min) and np.array_equal(a.box_max, b.box_max)
    before = {t.key: t for t in made}

    block.location.x += 1.0  # moved: bounded again, the others keep their bounds
    items, depsgraph = both()
    moved = {t.key: t for t in ray_targets.targets_from_items(items, cache, see_through)}
    assert moved[("cgr square", 1)].box_min is before[("cgr square", 1)].box_min
    expected = world_bounds(moved[("cgr block", 0)].triangles, moved[("cgr block", 0)].matrix)
    assert np.array_equal(moved[("cgr block", 0)].box_min, expected[0])
    assert moved[("cgr block", 0)].box_min[0] == before[("cgr block", 0)].box_min[0] + 1.0

    block.data.vertices[3].co.z = 5.0  # deformed: its triangles are the walk's to build
    block.data.update()
    items, depsgraph = both()
    assert ray_targets.targets_from_items(items, cache, see_through) is None
    walked = ray_targets.collect_ray_targets(depsgraph, cache, set(), see_through)
    made = ray_targets.targets_from_items(items, cache, see_through)
    assert [t.state for t in walked] == [t.state for t in made]
    assert made[-1].box_max[2] == 5.0


def test_kept_casts_drop_hits_on_changed_targets_and_renumber_the_rest():
    """A hit on a target that changed is cast again even where its bounds miss the ray (a flat target's box
    holds its hits on its boundary); kept hits name their targets as the targets are numbered now."""
    from curved_glass_reflections.core import cast_rays
    from curved_glass_reflections.core.ray_scene import RayHits

    box = lambda low, high: (np.array(low, float), np.array(high, float))  # noqa: E731
    far_box = box((50, 50, 50), (51, 51, 51))  # on no ray
    before = cast_rays.TexelCasts(
        texels=np.array([3, 7, 9]), origins=np.zeros((3, 3)), directions=np.tile((0.0, 1.0, 0.0), (3, 1)),
        hits=RayHits(np.array([[0, 2, 0], [0, 4, 0], [0, 100, 0]], float), np.array([2.0, 4.0, 100.0]),
                     np.array([True, True, False]), np.array([0, 1, -1]), np.array([5, 0, -1])),
        colours=np.zeros((3, 3)), ray_key="eye", shade_key="looks",
        states={("wall", 0): ("still", *far_box), ("sign", 0): ("before", *far_box)})
    states = {("new", 0): ("came", *far_box), ("wall", 0): ("still", *far_box), ("sign", 0): ("after", *far_box)}
    kept = cast_rays.kept_casts(before, np.array([3, 7, 8, 9]), "eye", states)
    assert kept.tolist() == [0, -1, -1, 2], "the wall's hit and the miss kept; the sign's hit and a new texel cast"
    assert cast_rays.kept_casts(before, np.array([3]), "moved eye", states).tolist() == [-1]
    now = cast_rays.targets_now(before, states)
    assert now[before.hits.target].tolist() == [1, 2, -1], "the wall is target 1 now, behind the new one"


def test_a_ray_meets_the_same_point_alone_or_among_others_moving_or_still():
    """What Exact keeps must match a fresh cast to the bit: a ray's start offset is its own, and in world space
    a moved target is met exactly where it is met among the still ones."""
    near = _wall(2.0, 3)
    far_away = _target("far", _wall(5.0, 6), np.identity(4))
    moved = np.identity(4)
    moved[:3, 3] = (0.3, 0.0, 0.0)
    rng = np.random.default_rng(8)
    origins = np.column_stack((rng.uniform(0.5, 2.5, 40), np.full(40, -1.0), rng.uniform(0.1, 0.9, 40)))
    origins[0] = (1234.5, -1.0, 0.5)  # one origin far off: the batch's largest coordinate
    directions = rng.normal((0.0, 1.0, 0.0), 0.02, (40, 3))
    cache = {}
    RayScene([far_away, _target("near", near, np.identity(4))], cache)
    moving = RayScene([far_away, _target("near", near, moved)], cache, world_space=True)
    assert moving.moving == [1]
    together = moving.cast(origins, directions, 100.0)
    alone = [moving.cast(origins[k:k + 1], directions[k:k + 1], 100.0) for k in (1, 7, 20)]
    still = RayScene([far_away, _target("near", near, moved)], {}).cast(origins, directions, 100.0)
    assert together.hit.sum() > 30 and (together.target == 1).sum() > 10, "most meet a wall, many the moved one"
    for k, single in zip((1, 7, 20), alone):
        assert single.distance[0] == together.distance[k] and single.triangle[0] == together.triangle[k]
    assert np.array_equal(together.distance, still.distance), "moved, cast in world space, as if standing still"
    assert np.array_equal(together.triangle, still.triangle)
