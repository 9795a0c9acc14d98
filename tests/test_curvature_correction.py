"""Curvature correction (Object.curved_glass.correction = 'VERTEX').

Checked here: it leaves planar glass as it was; on a smooth cylinder it puts
a small object's image where the exact reflection puts it, and flat panes do
not; rays to the sky keep finite coordinates inside their tile; it beats flat
panes against Cycles' mirror on the smooth glass; and re-casting only the rays
that something moved across gives the same coordinates as re-casting all.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from mathutils.bvhtree import BVHTree  # noqa: E402

from blender_support import emission_material, fresh_file, image_pixels, mesh_object, select_only  # noqa: E402

# --- core, without a scene ---------------------------------------------------


def test_reflected_ray_obeys_the_mirror_law():
    from curved_glass_reflections.core.correction import reflect_rays

    eye = np.array([0.0, -3.0, 0.0])
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    normals = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 0.0]])
    out, valid = reflect_rays(eye, points, normals)
    assert np.allclose(out[0], (0.0, -1.0, 0.0))
    assert valid.tolist() == [True, False]


def test_segment_box_test_respects_length_and_direction():
    from curved_glass_reflections.core.correction import segments_meet_box

    origins = np.zeros((3, 3))
    directions = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    lengths = np.array([10.0, 10.0, 1.0])
    hit = segments_meet_box(origins, directions, lengths, np.array([2.0, -1.0, -1.0]), np.array([3.0, 1.0, 1.0]))
    assert hit.tolist() == [True, False, False]


def test_the_segment_box_test_with_kept_bounds_answers_as_without():
    """segment_bounds' boxes only spare the slab test rays that cannot meet a box: the answers are the same,
    for rays along the axes, rays ending on a box's face and rays as long as the far distance."""
    from curved_glass_reflections.core.correction import segment_bounds, segments_meet_box

    rng = np.random.default_rng(11)
    count = 4000
    origins = rng.uniform(-5.0, 5.0, (count, 3))
    directions = rng.normal(size=(count, 3))
    directions[:500, 1:] = 0.0  # along x
    directions[500:800, 0] = 0.0  # in a plane x = const
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    lengths = rng.uniform(0.0, 8.0, count)
    lengths[800:1200] = 1e4  # misses: the far distance
    box_min, box_max = np.array([-1.0, -0.5, -2.0]), np.array([1.5, 0.5, 0.0])
    # Rays that end exactly on the box's top face.
    lengths[1200:1300] = np.abs((box_max[2] - origins[1200:1300, 2]) / np.where(directions[1200:1300, 2] == 0.0, 1.0,
                                                                            directions[1200:1300, 2]))
    bounds = segment_bounds(origins, directions, lengths)
    for low, high in ((box_min, box_max), (box_min - 3.0, box_max - 3.0), (np.full(3, -0.1), np.full(3, 0.1)),
                      (np.array([-1.0, -1.0, -np.inf]), np.array([1.0, 1.0, np.inf]))):
        plain = segments_meet_box(origins, directions, lengths, low, high)
        kept = segments_meet_box(origins, directions, lengths, low, high, bounds)
        assert np.array_equal(plain, kept)
        assert 0 < plain.sum() < count
    # Several boxes in one pass: the rays that meet any of them, with the kept bounds or without.
    boxes = [(box_min, box_max), (box_min - 3.0, box_max - 3.0), (np.full(3, -0.1), np.full(3, 0.1)),
             (np.array([4.0, 4.0, 4.0]), np.array([4.5, 6.0, 4.2]))]
    each = np.zeros(count, dtype=bool)
    for low, high in boxes:
        each |= segments_meet_box(origins, directions, lengths, low, high, bounds)
    lows, highs = [b[0] for b in boxes], [b[1] for b in boxes]
    assert np.array_equal(segments_meet_box(origins, directions, lengths, lows, highs, bounds), each)
    assert np.array_equal(segments_meet_box(origins, directions, lengths, lows, highs), each)
    assert each.sum() > segments_meet_box(origins, directions, lengths, box_min, box_max).sum()


def test_widening_holds_the_points_within_the_margin():
    from curved_glass_reflections.core.correction import widened_facet
    from curved_glass_reflections.core.facets import Facet

    facet = Facet(np.zeros(3), np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]),
                  np.array([0.5, 0.5]), np.arange(1))
    virtual_eye = np.array([0.0, 2.0, 0.0])  # the eye at y = -2, mirrored
    near = np.array([[0.75 * 2, -2.0, 0.0]])  # crosses the plane at u = 0.75
    grown, grew = widened_facet(facet, virtual_eye, near, margin=2.0)
    assert grew and np.allclose(grown.half_size, (0.75, 0.5))
    far_out = np.array([[10.0, -2.0, 0.0]])
    capped, _ = widened_facet(facet, virtual_eye, far_out, margin=1.0)
    assert np.allclose(capped.half_size, (1.0, 0.5))
    same, grew = widened_facet(facet, virtual_eye, np.array([[0.1, -2.0, 0.0]]), margin=2.0)
    assert not grew and same is facet


# --- in Blender ----------------------------------------------------------------


def _uv(obj):
    layer = obj.data.uv_layers["ReflectionUV"]
    out = np.empty(len(layer.data) * 2, dtype=np.float32)
    layer.data.foreach_get("uv", out)
    return out.reshape(-1, 2)


def _update(glass, correction):
    from curved_glass_reflections.scene.runtime import RUNTIME

    glass.curved_glass.correction = correction
    select_only(glass)
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    return _uv(glass).copy(), RUNTIME.stats_for(glass.name)


def _room(radius_cm, segments, rows, smooth, size=(160, 120)):
    from curved_glass_reflections.benchmark import cases

    scene, built = cases.build_room(radius_cm, emission_only=True, segments=segments, size=size, smooth=smooth,
                                    rows=rows)
    return scene, built["glass"], built


@pytest.mark.parametrize("radius_cm, segments, rows, facets", [(80.0, 16, 1, 16), (float("inf"), 4, 4, 1)])
def test_planar_facets_are_left_as_they_were(addon, radius_cm, segments, rows, facets):
    from curved_glass_reflections.benchmark import cases

    scene, glass, _ = _room(radius_cm, segments, rows, smooth=False)
    cases.facetize(glass, facets, 128)
    flat, _ = _update(glass, "NONE")
    corrected, stats = _update(glass, "VERTEX")
    worst = float(np.abs(corrected - flat).max())
    print(f"\nplanar glass, {facets} facets: correction moves UVs by at most {worst:.2e}; {stats.correction}")
    assert worst < 1e-5
    assert "0 frusta widened" in stats.correction and stats.correction_ms > 0.0


def _convex_scene():
    """A smooth vertical cylinder panel seen from 3 m, and a small bright cube beside the eye."""
    fresh_file()
    scene = bpy.context.scene
    radius, height, columns, rows = 1.0, 1.0, 96, 16
    angles = np.linspace(math.radians(-45), math.radians(45), columns + 1)
    positions = [(radius * math.sin(a), -radius * math.cos(a), 1.0 - height / 2 + height * r / rows)
                 for r in range(rows + 1) for a in angles]
    # Wound so that the normals face the eye (-Y).
    faces = [(r * (columns + 1) + i, r * (columns + 1) + i + 1, (r + 1) * (columns + 1) + i + 1,
              (r + 1) * (columns + 1) + i) for r in range(rows) for i in range(columns)]
    glass = mesh_object("Convex Glass", positions, faces, material=emission_material("base"))
    glass.data.polygons.foreach_set("use_smooth", [True] * len(glass.data.polygons))
    glass.data.update()
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -4.0, 1.0)  # 3 m from the glass's apex
    cam.rotation_euler = (math.radians(90), 0.0, 0.0)
    scene.camera = cam
    return scene, glass, cam


def _add_marker_on_wall(centre, facing, size=0.06):
    """A bright square at centre, on a dark wall behind it, both facing `facing` (a unit vector).

    The wall gives the rays around the marker a depth like the marker's own,
    as a real surrounding would.
    """
    facing = np.asarray(facing, dtype=np.float64)
    u = np.cross(facing, (0.0, 0.0, 1.0))
    u /= np.linalg.norm(u)
    v = np.cross(u, facing)

    def square(middle, half):
        return [middle + half * (su * u + sv * v) for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))]

    mesh_object("Wall", square(np.asarray(centre) - 0.002 * facing, 2.0), [(0, 1, 2, 3)],
                material=emission_material("Wall", (0.1, 0.1, 0.1)))
    mesh_object("Marker", square(np.asarray(centre), size / 2), [(0, 1, 2, 3)],
                material=emission_material("Marker", (0.0, 1.0, 0.0), strength=5.0))


def _exact_reflection_point(eye, target, radius=1.0):
    """Where the smooth cylinder x^2 + y^2 = r^2 reflects target to eye: the shortest path eye -> P -> target.

    On a convex mirror the reflection point minimises the path length;
    found by zooming grids over the angle and the height.
    """
    theta, z = 0.0, 1.0
    span_t, span_z = math.radians(45), 0.5
    for _ in range(12):
        ts = np.linspace(theta - span_t, theta + span_t, 81)
        zs = np.linspace(z - span_z, z + span_z, 81)
        tt, zz = np.meshgrid(ts, zs)
        p = np.stack((radius * np.sin(tt), -radius * np.cos(tt), zz), axis=-1)
        length = np.linalg.norm(p - eye, axis=-1) + np.linalg.norm(p - target, axis=-1)
        j, i = np.unravel_index(np.argmin(length), length.shape)
        theta, z = ts[i], zs[j]
        span_t, span_z = span_t / 8, span_z / 8
    return np.array((radius * math.sin(theta), -radius * math.cos(theta), z))


def _uv_at(glass, point):
    """The ReflectionUV the mesh interpolates at the surface point nearest `point`, and that face."""
    mesh = glass.data
    mesh.calc_loop_triangles()
    matrix = np.array(glass.matrix_world)
    co = np.array([matrix[:3, :3] @ v.co + matrix[:3, 3] for v in mesh.vertices])
    tris = [tuple(t.vertices) for t in mesh.loop_triangles]
    tree = BVHTree.FromPolygons(co.tolist(), tris)
    location, _normal, index, _distance = tree.find_nearest(point)
    tri = mesh.loop_triangles[index]
    a, b, c = (co[v] for v in tri.vertices)
    # Barycentric weights of the nearest point in its triangle.
    v0, v1, v2 = b - a, c - a, np.array(location) - a
    d00, d01, d11, d20, d21 = v0 @ v0, v0 @ v1, v1 @ v1, v2 @ v0, v2 @ v1
    denom = d00 * d11 - d01 * d01
    wb = (d11 * d20 - d01 * d21) / denom
    wc = (d00 * d21 - d01 * d20) / denom
    uv = _uv(glass)
    la, lb, lc = tri.loops
    return (1 - wb - wc) * uv[la] + wb * uv[lb] + wc * uv[lc], tri.polygon_index


def _marker_centre_in_tile(glass, polygon):
    """Centroid (in atlas pixels) of the marker's green texels inside the tile of that polygon's facet."""
    settings = glass.curved_glass
    attr = glass.data.attributes["facet_index"]
    facet = attr.data[polygon].value
    x, y, w, h = settings.facet_data[facet].tile
    pixels = image_pixels(settings.image)
    tile = pixels[y:y + h, x:x + w]
    green = (tile[..., 1] > 0.5) & (tile[..., 0] < 0.2)
    if not green.any():
        return None, (w, h)
    rows, cols = np.nonzero(green)
    weights = tile[rows, cols, 1]
    return np.array((x + np.average(cols, weights=weights) + 0.5, y + np.average(rows, weights=weights) + 0.5)), (w, h)


def test_follows_the_exact_reflection_on_a_smooth_cylinder(addon):
    from curved_glass_reflections.benchmark import cases

    scene, glass, cam = _convex_scene()
    eye = np.array(cam.location)
    target = np.array((1.1, -2.6, 1.35))
    exact = _exact_reflection_point(eye, target)
    _add_marker_on_wall(target, (exact - target) / np.linalg.norm(exact - target))
    cases.facetize(glass, 8, 256)
    results = {}
    for correction in ("NONE", "VERTEX"):
        _update(glass, correction)
        width, height = glass.curved_glass.image.size
        uv, polygon = _uv_at(glass, exact)
        looked_up = uv * (width, height)
        seen, _tile = _marker_centre_in_tile(glass, polygon)
        results[correction] = float(np.linalg.norm(looked_up - seen)) if seen is not None else math.inf
    print(f"\nexact reflection of the marker at {np.round(exact, 4)}: the UV there is "
          f"{results['VERTEX']:.2f} texels from its image with correction, {results['NONE']:.2f} without")
    assert results["VERTEX"] <= 1.0
    assert results["NONE"] > 3.0


def test_rays_to_the_sky_keep_finite_coordinates_inside_their_tile(addon):
    from curved_glass_reflections.benchmark import cases

    scene, glass, cam = _convex_scene()  # nothing around: nearly every ray meets nothing
    cases.facetize(glass, 6, 64)
    uv, stats = _update(glass, "VERTEX")
    assert np.isfinite(uv).all()
    settings = glass.curved_glass
    width, height = settings.image.size
    facet_of_face = np.array([a.value for a in glass.data.attributes["facet_index"].data])
    loop_face = np.repeat(np.arange(len(glass.data.polygons)),
                          [p.loop_total for p in glass.data.polygons])
    tiles = np.array([tuple(item.tile) for item in settings.facet_data], dtype=np.float64)
    x, y, w, h = (tiles[facet_of_face[loop_face]][:, i] for i in range(4))
    inside = ((uv[:, 0] * width >= x - 1e-3) & (uv[:, 0] * width <= x + w + 1e-3)
              & (uv[:, 1] * height >= y - 1e-3) & (uv[:, 1] * height <= y + h + 1e-3))
    print(f"\nsky: {stats.correction}")
    assert inside.all(), f"{int((~inside).sum())} corners left their tile"
    missed = stats.correction_stats.missed
    assert missed > 0.9 * len(glass.data.vertices)


def test_beats_flat_panes_against_the_mirror_on_smooth_glass(addon):
    from curved_glass_reflections.benchmark import cases, imaging

    scene, glass, _ = _room(80.0, 128, 16, smooth=True)
    reference, _ = cases.with_material(glass, imaging.mirror_material(),
                                       lambda: imaging.render_linear(scene, 32, seed=7))
    mask = imaging.glass_mask(scene, glass)
    cases.facetize(glass, 16, 256)
    scores = {}
    for correction in ("NONE", "VERTEX"):
        _update(glass, correction)
        ours, _ = imaging.render_linear(scene, 4, seed=1)
        scores[correction] = imaging.psnr(ours, reference, mask)
    print(f"\npaper room R=80, 16 facets, against Cycles' mirror on the smooth glass: "
          f"{scores['NONE']:.1f} dB flat, {scores['VERTEX']:.1f} dB with correction")
    assert scores["VERTEX"] >= 25.0
    assert scores["VERTEX"] >= scores["NONE"] + 5.0


def test_recasting_what_changed_equals_recasting_everything(addon):
    from curved_glass_reflections.benchmark import cases
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass, built = _room(80.0, 32, 8, smooth=True)
    cases.facetize(glass, 8, 64)
    glass.curved_glass.correction = "VERTEX"
    total_recast, total_rays = 0, 0
    for step, frame in enumerate((1, 6, 10, 13, 16)):
        scene.frame_set(frame)  # the apple falls behind the camera, in view of the reflections
        incremental, stats = _update(glass, "VERTEX")
        recast = stats.correction_stats.recast
        if step:
            total_recast += recast
            total_rays += stats.correction_stats.rays
        RUNTIME.rays.clear()
        RUNTIME.bvh.clear()
        full, _ = _update(glass, "VERTEX")
        assert np.allclose(incremental, full, atol=1e-6), f"frame {frame}: incremental UVs differ from a full cast"
    print(f"\nfalling apple: {total_recast} of {total_rays} rays re-cast over 4 frames")
    assert 0 < total_recast < total_rays / 4


@pytest.mark.parametrize("edit", ["flat shading", "sharp edges"])
def test_a_shading_edit_alone_is_seen_by_the_next_update(addon, edit):
    """The glass's last read is kept while nothing changed: its corner normals are part of what says so."""
    from curved_glass_reflections.benchmark import cases
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass, _built = _room(80.0, 32, 4, smooth=True)
    cases.facetize(glass, 8, 64)
    smooth, _ = _update(glass, "VERTEX")
    assert np.array_equal(_update(glass, "VERTEX")[0], smooth), "nothing changed: the same coordinates"
    if edit == "flat shading":
        glass.data.polygons.foreach_set("use_smooth", [False] * len(glass.data.polygons))
        glass.data.update()
    else:
        # Faces still smooth-shaded, every edge marked sharp: only the corner normals differ.
        sharp = glass.data.attributes.get("sharp_edge") or glass.data.attributes.new("sharp_edge", "BOOLEAN", "EDGE")
        sharp.data.foreach_set("value", [True] * len(glass.data.edges))
        glass.data.update()
    edited, _ = _update(glass, "VERTEX")
    RUNTIME.meshes.clear()
    RUNTIME.set_geometry.clear()
    fresh, _ = _update(glass, "VERTEX")
    assert np.allclose(edited, fresh, atol=1e-7), "the update after the edit read the glass anew"
    assert np.abs(edited - smooth).max() > 1e-3, "flat-shaded corners reflect as the flat panes do"


def test_glass_too_dense_for_rays_stays_flat_and_says_so(addon, monkeypatch):
    from curved_glass_reflections.benchmark import cases
    from curved_glass_reflections.core import correction

    scene, glass, _ = _room(80.0, 32, 4, smooth=True)
    cases.facetize(glass, 4, 64)
    flat, _ = _update(glass, "NONE")
    monkeypatch.setattr(correction, "MAX_CORNERS", 100)
    capped, stats = _update(glass, "VERTEX")
    assert "left flat, over 100 corners: Glass" in stats.correction
    assert np.array_equal(capped, flat)
