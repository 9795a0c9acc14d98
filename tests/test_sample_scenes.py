"""Tests of the sample scene builders (paper room and façade)."""

import hashlib
import importlib.util
import math
import pathlib
import sys

import numpy as np
import pytest

import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

ROOT = pathlib.Path(__file__).resolve().parents[1]
_PACKAGE = "cgr_sample_scenes"


def _load_sample_scenes():
    if _PACKAGE in sys.modules:
        return sys.modules[_PACKAGE]
    pkg_dir = ROOT / "sample_scenes"
    spec = importlib.util.spec_from_file_location(
        _PACKAGE, pkg_dir / "__init__.py", submodule_search_locations=[str(pkg_dir)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[_PACKAGE] = module
    spec.loader.exec_module(module)
    return module


sample_scenes = _load_sample_scenes()
paper_room = sample_scenes.paper_room
facade = sample_scenes.facade

G = 9.81
Z0 = 2.2
APPLE_R = 0.08
WINDOW_Y = 2.0
WINDOW_X = (-0.6, 0.6)
WINDOW_Z = (0.9, 1.9)


@pytest.fixture(autouse=True)
def factory_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------

def world_vertices(obj):
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = np.array(obj.matrix_world, dtype=np.float64)
    return co @ m[:3, :3].T + m[:3, 3]


def world_polygons(obj):
    """[(unit normal, centre, world vertex array)] for every polygon."""
    verts = world_vertices(obj)
    normal_matrix = obj.matrix_world.to_3x3().inverted().transposed()
    out = []
    for poly in obj.data.polygons:
        n = np.array(normal_matrix @ poly.normal, dtype=np.float64)
        n /= np.linalg.norm(n)
        pv = verts[list(poly.vertices)]
        out.append((n, pv.mean(axis=0), pv))
    return out


def fit_circle(xy):
    """Algebraic least-squares circle fit: returns (centre, radius)."""
    x, y = xy[:, 0], xy[:, 1]
    a = np.column_stack([x, y, np.ones_like(x)])
    b = x * x + y * y
    (cx2, cy2, c), *_ = np.linalg.lstsq(a, b, rcond=None)
    cx, cy = cx2 / 2, cy2 / 2
    return np.array([cx, cy]), math.sqrt(c + cx * cx + cy * cy)


def polygon_total(result):
    return sum(len(o.data.polygons) for o in result["objects"] if o.type == 'MESH')


def scene_hash(result):
    h = hashlib.sha256()
    for obj in sorted(result["objects"], key=lambda o: o.name):
        h.update(obj.name.encode())
        h.update(np.array(obj.matrix_world, dtype=np.float64).tobytes())
        if obj.type == 'MESH':
            co = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
            obj.data.vertices.foreach_get("co", co)
            h.update(co.tobytes())
            for poly in obj.data.polygons:
                h.update(np.array(poly.vertices, dtype=np.int64).tobytes())
    return h.hexdigest()


def used_materials(result):
    mats = {}
    for obj in result["objects"]:
        if obj.type == 'MESH':
            for mat in obj.data.materials:
                mats[mat.name] = mat
    return mats


def surface_shader(mat):
    out = next(n for n in mat.node_tree.nodes if n.type == 'OUTPUT_MATERIAL')
    links = out.inputs["Surface"].links
    return links[0].from_node if links else None


def camera_view(scene, cam, point):
    return world_to_camera_view(scene, cam, Vector(point))


def in_view(co, margin=0.0):
    return (margin <= co.x <= 1 - margin and margin <= co.y <= 1 - margin and co.z > 0)


# ---------------------------------------------------------------------------
# package
# ---------------------------------------------------------------------------

def test_registry_and_dispatch(factory_scene):
    assert set(sample_scenes.SCENES) == {"paper_room", "facade"}
    assert set(sample_scenes.SCENE_DESCRIPTIONS) == set(sample_scenes.SCENES)
    assert all(isinstance(d, str) and d and "\n" not in d
               for d in sample_scenes.SCENE_DESCRIPTIONS.values())
    with pytest.raises(ValueError, match="no_such_scene"):
        sample_scenes.build("no_such_scene")
    result = sample_scenes.build("paper_room", scene=factory_scene, radius_cm=100.0)
    assert {"glass", "apple", "camera", "objects", "collection"} <= set(result)
    assert result["collection"].name == "Paper Room"


def test_dispatch_facade(factory_scene):
    result = sample_scenes.build("facade", panels_x=4, floors=2, flat_panels_x=2)
    assert {"glass", "flat_glass", "camera", "movers", "objects", "collection"} <= set(result)
    assert result["collection"].name == "Facade"


# ---------------------------------------------------------------------------
# paper room
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("radius_cm", [80.0, 200.0, None])
def test_room_polygon_count(radius_cm):
    result = paper_room.build(radius_cm=radius_cm)
    assert 1800 <= polygon_total(result) <= 2200


def test_room_setup(factory_scene):
    scene = factory_scene
    result = paper_room.build()
    coll = result["collection"]
    assert coll.name == "Paper Room"
    assert coll.name in scene.collection.children
    assert set(coll.objects) == set(result["objects"])
    names = {o.name for o in result["objects"]}
    assert {"Glass", "Apple", "Camera"} <= names
    assert scene.frame_start == 1 and scene.frame_end == 24 and scene.render.fps == 24
    assert (scene.render.resolution_x, scene.render.resolution_y) == (320, 240)
    assert scene.render.resolution_percentage == 100
    assert scene.unit_settings.system == 'METRIC'

    # Room box about 4 x 4 x 2.5 with the floor at z = 0.
    room = np.vstack([world_vertices(bpy.data.objects[n])
                      for n in ("Floor", "Ceiling", "Wall Back", "Wall Left",
                                "Wall Right", "Wall Window")])
    np.testing.assert_allclose(room.min(axis=0), [-2, -2, 0], atol=1e-6)
    np.testing.assert_allclose(room.max(axis=0), [2, 2, 2.5], atol=1e-6)

    cam = result["camera"]
    assert scene.camera == cam and cam.name == "Camera"
    assert cam.data.lens == pytest.approx(35.0)
    np.testing.assert_allclose(cam.matrix_world.translation, (0, 0, 1.6), atol=1e-6)
    view_dir = cam.matrix_world.to_3x3() @ Vector((0, 0, -1))
    np.testing.assert_allclose(view_dir, (0, 1, 0), atol=1e-6)
    up = cam.matrix_world.to_3x3() @ Vector((0, 1, 0))
    np.testing.assert_allclose(up, (0, 0, 1), atol=1e-6)

    glass = result["glass"]
    assert glass.name == "Glass" and glass.type == 'MESH'
    np.testing.assert_allclose(glass.matrix_world.translation, (0, 2, 1.4), atol=1e-6)
    assert [m.name for m in glass.data.materials] == ["Glass Base"]

    # The camera sees the whole window opening.
    for x in WINDOW_X:
        for z in WINDOW_Z:
            assert in_view(camera_view(scene, cam, (x, WINDOW_Y, z)))

    lights = [o for o in result["objects"] if o.type == 'LIGHT']
    assert len(lights) == 1 and lights[0].data.type == 'POINT'
    assert max(scene.world.color) < 0.1


def test_window_opening_in_wall():
    paper_room.build()
    wall = bpy.data.objects["Wall Window"]
    for _, centre, _ in world_polygons(wall):
        inside = (WINDOW_X[0] < centre[0] < WINDOW_X[1]
                  and WINDOW_Z[0] < centre[2] < WINDOW_Z[1])
        assert not inside, "wall polygon inside the window opening"
    assert np.allclose(world_vertices(wall)[:, 1], WINDOW_Y)


def test_room_textures_and_uvs():
    result = paper_room.build()
    for obj in result["objects"]:
        if obj.type == 'MESH':
            assert obj.data.uv_layers, f"{obj.name} has no UVs"
    textured = []
    for obj in result["objects"]:
        if obj.type != 'MESH':
            continue
        mat = obj.data.materials[0]
        shader = surface_shader(mat)
        if shader.type != 'BSDF_PRINCIPLED':
            continue
        links = shader.inputs["Base Color"].links
        if links and links[0].from_node.type == 'TEX_IMAGE':
            tex = links[0].from_node
            assert tex.image.source == 'GENERATED'
            assert tex.image.generated_type in {'UV_GRID', 'COLOR_GRID'}
            vec = tex.inputs["Vector"].links
            assert vec and vec[0].from_node.type == 'UVMAP'
            textured.append(obj.name)
    assert "Floor" in textured
    assert len([n for n in textured if n.startswith("Wall")]) >= 2
    # Walls of different colours.
    colours = set()
    for name in ("Wall Back", "Wall Left", "Wall Right", "Wall Window"):
        mat = bpy.data.objects[name].data.materials[0]
        tex = [n for n in mat.node_tree.nodes if n.type == 'TEX_IMAGE']
        colours.add(tex[0].image.name if tex else tuple(round(c, 3) for c in mat.diffuse_color))
    assert len(colours) == 4


@pytest.mark.parametrize("radius_cm", [200.0, 100.0, 80.0])
def test_glass_radius(radius_cm):
    result = paper_room.build(radius_cm=radius_cm)
    glass = result["glass"]
    radius = radius_cm / 100.0
    verts = world_vertices(glass)
    assert len(glass.data.polygons) == 96
    assert len(verts) == 2 * 97

    bottom = verts[np.isclose(verts[:, 2], WINDOW_Z[0])]
    top = verts[np.isclose(verts[:, 2], WINDOW_Z[1])]
    assert len(bottom) == len(top) == 97
    # Vertical axis: top and bottom rings coincide in x/y.
    np.testing.assert_allclose(np.sort(bottom[:, :2], axis=0),
                               np.sort(top[:, :2], axis=0), atol=1e-7)

    centre, fitted = fit_circle(verts[:, :2])
    assert fitted == pytest.approx(radius, abs=1e-3)
    dist = np.linalg.norm(verts[:, :2] - centre, axis=1)
    assert np.all(np.abs(dist - radius) < 1e-3)

    # Chord = window width, ends in the wall plane, bulging outward (+Y).
    assert verts[:, 0].min() == pytest.approx(WINDOW_X[0], abs=1e-6)
    assert verts[:, 0].max() == pytest.approx(WINDOW_X[1], abs=1e-6)
    ends = verts[np.isclose(np.abs(verts[:, 0]), 0.6, atol=1e-6)]
    np.testing.assert_allclose(ends[:, 1], WINDOW_Y, atol=1e-6)
    sagitta = radius - math.sqrt(radius * radius - 0.36)
    assert verts[:, 1].max() == pytest.approx(WINDOW_Y + sagitta, abs=1e-6)
    assert centre[1] < WINDOW_Y  # centre of curvature on the room side: concave from inside
    assert centre[0] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("segments", [1, 12, 33])
def test_glass_segments(segments):
    result = paper_room.build(radius_cm=100.0, glass_segments=segments)
    glass = result["glass"]
    assert len(glass.data.polygons) == segments
    assert all(len(p.vertices) == 4 for p in glass.data.polygons)


@pytest.mark.parametrize("radius_cm", [None, float("inf")])
def test_flat_glass(radius_cm):
    result = paper_room.build(radius_cm=radius_cm)
    verts = world_vertices(result["glass"])
    np.testing.assert_allclose(verts[:, 1], WINDOW_Y, atol=1e-7)
    np.testing.assert_allclose(verts.min(axis=0)[[0, 2]], (WINDOW_X[0], WINDOW_Z[0]), atol=1e-6)
    np.testing.assert_allclose(verts.max(axis=0)[[0, 2]], (WINDOW_X[1], WINDOW_Z[1]), atol=1e-6)
    assert "Window Bay" not in bpy.data.objects


def test_invalid_radius():
    with pytest.raises(ValueError):
        paper_room.build(radius_cm=50.0)


@pytest.mark.parametrize("radius_cm", [80.0, 200.0, None])
def test_glass_normals_face_camera(radius_cm):
    result = paper_room.build(radius_cm=radius_cm)
    cam = np.array(result["camera"].matrix_world.translation)
    for normal, centre, _ in world_polygons(result["glass"]):
        assert normal[1] < 0.0
        assert np.dot(normal, cam - centre) > 0.0


def test_bay_caps_close_the_bulge():
    paper_room.build(radius_cm=80.0)
    bay = bpy.data.objects["Window Bay"]
    polys = world_polygons(bay)
    assert len(polys) == 2
    zs = sorted((c[2], n[2]) for n, c, _ in polys)
    assert zs[0][0] == pytest.approx(WINDOW_Z[0]) and zs[0][1] == pytest.approx(1.0)
    assert zs[1][0] == pytest.approx(WINDOW_Z[1]) and zs[1][1] == pytest.approx(-1.0)


def test_apple_fall(factory_scene):
    scene = factory_scene
    result = paper_room.build()
    apple = result["apple"]
    assert apple.name == "Apple"
    assert 150 <= len(apple.data.polygons) <= 250
    local = np.array([v.co for v in apple.data.vertices])
    np.testing.assert_allclose(np.linalg.norm(local, axis=1), APPLE_R, atol=1e-6)
    base = apple.data.materials[0].node_tree.nodes["Principled BSDF"].inputs["Base Color"]
    r, g, b, _ = base.default_value
    assert r > 0.5 and g < 0.2 and b < 0.2

    fps = scene.render.fps / scene.render.fps_base
    for frame in (1, 5, 10):
        scene.frame_set(frame)
        t = (frame - 1) / fps
        assert apple.matrix_world.translation.z == pytest.approx(Z0 - 0.5 * G * t * t, abs=1e-4)
    previous = math.inf
    for frame in range(scene.frame_start, scene.frame_end + 1):
        scene.frame_set(frame)
        loc = apple.matrix_world.translation
        assert loc.x == pytest.approx(0.3, abs=1e-6) and loc.y == pytest.approx(-1.0, abs=1e-6)
        t = (frame - 1) / fps
        expected = max(Z0 - 0.5 * G * t * t, APPLE_R)
        assert loc.z == pytest.approx(expected, abs=1e-4)
        assert loc.z >= APPLE_R - 1e-6 and loc.z <= previous + 1e-9
        previous = loc.z
    scene.frame_set(scene.frame_end)
    assert apple.matrix_world.translation.z == pytest.approx(APPLE_R, abs=1e-6)
    scene.frame_set(scene.frame_end + 10)
    assert apple.matrix_world.translation.z == pytest.approx(APPLE_R, abs=1e-6)


def _flat_mirror_hit(mirror_cam, point):
    """Intersection of the segment mirrored camera -> point with the plane y = 2."""
    d = point - mirror_cam
    s = (WINDOW_Y - mirror_cam[1]) / d[1]
    return mirror_cam + s * d


def test_apple_reflection_visible(factory_scene):
    scene = factory_scene
    result = paper_room.build(radius_cm=None)
    cam, apple, glass = result["camera"], result["apple"], result["glass"]
    cam_loc = np.array(cam.matrix_world.translation)
    mirror_cam = cam_loc.copy()
    mirror_cam[1] = 2 * WINDOW_Y - cam_loc[1]

    upper_frames = [f for f in range(1, 25) if paper_room.apple_height(f) >= 1.0]
    assert len(upper_frames) >= 8
    for frame in upper_frames:
        scene.frame_set(frame)
        centre = np.array(apple.matrix_world.translation)
        # The apple itself is behind the camera.
        assert camera_view(scene, cam, centre).z < 0
        # Every extreme point of the apple is seen by the mirrored camera
        # through the window rectangle.
        for offset in np.vstack([np.eye(3), -np.eye(3)]) * APPLE_R:
            hit = _flat_mirror_hit(mirror_cam, centre + offset)
            assert WINDOW_X[0] < hit[0] < WINDOW_X[1], (frame, hit)
            assert WINDOW_Z[0] < hit[2] < WINDOW_Z[1], (frame, hit)
            assert in_view(camera_view(scene, cam, hit))

        # Nothing blocks the light path apple -> window -> camera.
        depsgraph = bpy.context.evaluated_depsgraph_get()
        hit = _flat_mirror_hit(mirror_cam, centre)
        to_glass = Vector(hit - cam_loc)
        ok, _, _, _, obj, _ = scene.ray_cast(depsgraph, Vector(cam_loc), to_glass.normalized())
        assert ok and obj.original.name == "Glass"
        start = Vector(hit) + Vector((0, -1e-4, 0))
        to_apple = Vector(centre) - start
        ok, _, _, _, obj, _ = scene.ray_cast(depsgraph, start, to_apple.normalized())
        assert ok and obj.original.name == "Apple", (frame, obj and obj.name)
    assert glass.name == "Glass"


@pytest.mark.parametrize("name,kwargs", [
    ("paper_room", {}),
    ("paper_room", {"radius_cm": None, "emission_only": True}),
    ("facade", {}),
])
def test_builds_identically_twice(name, kwargs):
    first = scene_hash(sample_scenes.build(name, **kwargs))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    second = scene_hash(sample_scenes.build(name, **kwargs))
    assert first == second


def test_hash_sees_geometry_changes():
    first = scene_hash(paper_room.build(radius_cm=80.0))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert scene_hash(paper_room.build(radius_cm=81.0)) != first


# ---------------------------------------------------------------------------
# façade
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("panels_x,floors,flat_panels_x", [(24, 6, 10), (5, 2, 3)])
def test_facade_panels(factory_scene, panels_x, floors, flat_panels_x):
    scene = factory_scene
    result = facade.build(panels_x=panels_x, floors=floors, flat_panels_x=flat_panels_x)
    glass, flat = result["glass"], result["flat_glass"]
    assert len(glass) == panels_x * floors
    assert len(flat) == flat_panels_x * floors
    assert {o.name for o in glass} == {f"Curtain.{c}.{f}" for c in range(panels_x)
                                       for f in range(floors)}
    assert {o.name for o in flat} == {f"Flat.{c}.{f}" for c in range(flat_panels_x)
                                      for f in range(floors)}
    for obj in glass + flat:
        assert len(obj.data.polygons) == 2
        assert [m.name for m in obj.data.materials] == ["Curtain Glass Base"]
    assert len({o.data.materials[0] for o in glass + flat}) == 1
    coll = result["collection"]
    assert coll.name == "Facade" and coll.name in scene.collection.children
    assert set(coll.objects) == set(result["objects"])
    assert scene.camera == result["camera"]
    assert (scene.render.resolution_x, scene.render.resolution_y) == (320, 240)


def test_flat_panels_coplanar():
    result = facade.build()
    normals, offsets = [], []
    for obj in result["flat_glass"]:
        for normal, _, pv in world_polygons(obj):
            normals.append(normal)
            offsets.extend(pv @ normal)
    normals = np.array(normals)
    assert np.all(np.abs(normals - normals[0]) < 1e-6)
    assert normals[0][1] < -0.999  # facing the street
    offsets = np.array(offsets)
    assert np.all(np.abs(offsets - offsets[0]) < 1e-6)


def test_curtain_panels_curved():
    panels_x, floors = 24, 6
    result = facade.build(panels_x=panels_x, floors=floors)
    by_name = {o.name: o for o in result["glass"]}
    camera = np.array(result["camera"].matrix_world.translation)
    panel_normals = []
    all_xy = []
    for c in range(panels_x):
        polys = world_polygons(by_name[f"Curtain.{c}.0"])
        normal = sum(n for n, _, _ in polys)
        normal /= np.linalg.norm(normal)
        panel_normals.append(normal)
        # Each panel is nearly planar: its two quads turn by half a panel step.
        kink = math.degrees(math.acos(min(1.0, float(np.dot(polys[0][0], polys[1][0])))))
        assert kink == pytest.approx(60.0 / panels_x / 2, abs=1e-3)
        # Facing the street and the camera.
        centre = np.mean([ce for _, ce, _ in polys], axis=0)
        assert normal[1] < 0 and np.dot(normal, camera - centre) > 0
        for f in range(floors):
            all_xy.append(world_vertices(by_name[f"Curtain.{c}.{f}"])[:, :2])
    panel_normals = np.array(panel_normals)
    # No two columns are coplanar; adjacent ones turn by 60 / panels_x degrees.
    dots = panel_normals @ panel_normals.T
    off_diag = dots[~np.eye(panels_x, dtype=bool)]
    assert np.all(off_diag < 1 - 1e-6)
    step = np.degrees(np.arccos(np.clip(np.sum(panel_normals[1:] * panel_normals[:-1], axis=1),
                                        -1, 1)))
    np.testing.assert_allclose(step, 60.0 / panels_x, atol=1e-3)
    total = np.degrees(np.arccos(np.clip(panel_normals[0] @ panel_normals[-1], -1, 1)))
    assert 50.0 < total < 60.0

    xy = np.vstack(all_xy)
    centre, radius = fit_circle(xy)
    assert radius == pytest.approx(12.0, abs=1e-3)
    assert np.all(np.abs(np.linalg.norm(xy - centre, axis=1) - 12.0) < 1e-3)
    assert centre[1] > xy[:, 1].max()  # axis behind the glass: convex toward the street


def test_facade_camera_sees_curtain_wall(factory_scene):
    scene = factory_scene
    result = facade.build()
    cam = result["camera"]
    loc = cam.matrix_world.translation
    assert 1.4 < loc.z < 2.0 and loc.y < -12.0
    centres = [np.array(o.matrix_world.translation) for o in result["glass"]]
    visible = sum(in_view(camera_view(scene, cam, c)) for c in centres)
    assert visible >= len(centres) // 2


def test_cars_move(factory_scene):
    scene = factory_scene
    result = facade.build()
    movers = result["movers"]
    assert 2 <= len(movers) <= 3
    positions = {}
    for frame in (1, 24, 48):
        scene.frame_set(frame)
        positions[frame] = [np.array(m.matrix_world.translation) for m in movers]
    for a, mid, b in zip(positions[1], positions[24], positions[48]):
        assert np.linalg.norm(b - a) > 10.0
        assert abs(b[1] - a[1]) < 1e-6 and abs(b[2] - a[2]) < 1e-6  # along the street
        np.testing.assert_allclose(mid, a + (b - a) * (23 / 47), atol=1e-3)  # linear


@pytest.mark.parametrize("name,glass_names", [
    ("paper_room", {"Glass Base"}),
    ("facade", {"Curtain Glass Base"}),
])
def test_emission_only(factory_scene, name, glass_names):
    scene = factory_scene
    result = sample_scenes.build(name, emission_only=True)
    mats = used_materials(result)
    assert glass_names <= set(mats)
    allowed = {'OUTPUT_MATERIAL', 'EMISSION', 'TEX_IMAGE', 'UVMAP'}
    for mat_name, mat in mats.items():
        shader = surface_shader(mat)
        if mat_name in glass_names:
            assert shader.type == 'BSDF_PRINCIPLED'
            continue
        types = {n.type for n in mat.node_tree.nodes}
        assert types <= allowed, (mat_name, types)
        assert shader.type == 'EMISSION'
        assert shader.inputs["Strength"].default_value == pytest.approx(1.0)
    assert not [o for o in result["objects"] if o.type == 'LIGHT']
    assert tuple(scene.world.color) == (0.0, 0.0, 0.0)
    textured = [m for m in mats.values()
                if any(n.type == 'TEX_IMAGE' for n in m.node_tree.nodes)]
    assert textured
    for mat in textured:
        links = surface_shader(mat).inputs["Color"].links
        assert links and links[0].from_node.type == 'TEX_IMAGE'


@pytest.mark.parametrize("name", ["paper_room", "facade"])
def test_lit_materials_are_principled(name):
    result = sample_scenes.build(name)
    for mat in used_materials(result).values():
        assert surface_shader(mat).type == 'BSDF_PRINCIPLED'
    assert [o for o in result["objects"] if o.type == 'LIGHT']
