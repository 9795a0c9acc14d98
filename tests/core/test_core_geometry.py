"""Geometry of facets, mirrored eyes and texture coordinates (no bpy needed)."""

import numpy as np
import pytest

from curved_glass_reflections.core import atlas, facets, mirror, projection
from surfaces import cylinder_panel, flat_panel, rotation_to, triangulate

RNG = np.random.default_rng(20090401)


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def panel_surface(radius, axis=(0, 0, 1), segments=96, concave=True):
    positions, quads = cylinder_panel(radius, segments=segments, axis=axis, concave=concave)
    tris, face = triangulate(quads)
    return facets.surface_faces(positions, tris, face)


# --- mirror -----------------------------------------------------------------


def test_mirror_point_is_the_reflection():
    for _ in range(200):
        c, n, e = RNG.normal(size=3), unit(RNG.normal(size=3)), RNG.normal(size=3) * 5
        m = mirror.mirror_point(e, c, n)
        # Midpoint on the plane, offset along the normal.
        assert abs((0.5 * (e + m) - c) @ n) < 1e-9
        assert np.linalg.norm(np.cross(m - e, n)) < 1e-9
        assert abs(np.linalg.norm(m - c) - np.linalg.norm(e - c)) < 1e-9
        assert np.allclose(mirror.mirror_point(m, c, n), e, atol=1e-9)


def test_mirror_matrix_matches_mirror_point():
    c, n = RNG.normal(size=3), unit(RNG.normal(size=3))
    pts = RNG.normal(size=(10, 3))
    m = mirror.mirror_matrix(c, n)
    assert np.allclose((np.c_[pts, np.ones(10)] @ m.T)[:, :3], mirror.mirror_point(pts, c, n))
    assert np.isclose(np.linalg.det(m[:3, :3]), -1.0)


# --- eq.(7) -------------------------------------------------------------------

# Paper (Y-up) to Blender (Z-up): x stays, paper y becomes z, paper z becomes -y.
Y_UP_TO_Z_UP = np.array(((1.0, 0, 0), (0, 0, -1.0), (0, 1.0, 0)))


def test_paper_rotation_is_orthonormal_with_level_x_axis():
    for _ in range(200):
        k = unit(RNG.normal(size=3))
        r = projection.paper_rotation(k)
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(r), 1.0)
        assert abs(r[2, 0]) < 1e-12  # i has no up component
        assert np.allclose(r[:, 2], k)


def test_paper_rotation_equals_printed_eq7_after_axis_change():
    for _ in range(100):
        k_blender = unit(RNG.normal(size=3))
        k_paper = Y_UP_TO_Z_UP.T @ k_blender
        printed = projection.paper_rotation_y_up(k_paper)
        assert np.allclose(Y_UP_TO_Z_UP @ printed, projection.paper_rotation(k_blender), atol=1e-12)


def test_paper_rotation_singular_case_uses_north():
    r = projection.paper_rotation((0, 0, 1.0))
    assert np.all(np.isfinite(r))
    assert np.allclose(r.T @ r, np.eye(3))
    assert abs(r[:, 0] @ (0, 1, 0)) < 1e-12  # i is perpendicular to the fallback up axis


# --- facets -------------------------------------------------------------------


@pytest.mark.parametrize("radius,expected", [(2.0, 16), (1.0, 32), (0.8, 48)])
def test_automatic_strips_on_paper_windows(radius, expected):
    """Paper's R = 200/100/80 cm windows, 96 strips, 1° tolerance (paper: 20/36/40)."""
    surface = panel_surface(radius)
    index = facets.divide(surface, 0, "STRIPS", 1.0)
    assert index.max() + 1 == expected
    assert facets.max_deviation_deg(surface, index) <= 1.0
    fewer = facets.divide_strips(surface, expected - 1)
    assert facets.max_deviation_deg(surface, fewer) > 1.0


def test_strips_follow_any_cylinder_orientation():
    upright = panel_surface(1.0)
    for axis in ((1, 0, 0), (1, 1, 1), (0.2, -0.7, 0.4)):
        tilted = panel_surface(1.0, axis=axis)
        a = facets.divide(upright, 12, "STRIPS")
        b = facets.divide(tilted, 12, "STRIPS")
        # Same strips regardless of orientation (up to numbering direction).
        assert (a == b).all() or (a == 11 - b).all()
        for facet in facets.fit_facets(tilted, b):
            # The strip's long side lies along the cylinder axis.
            long_axis = facet.axis_v if facet.half_size[1] > facet.half_size[0] else facet.axis_u
            assert abs(long_axis @ unit(rotation_to(axis)[:, 2])) > 0.999
            assert max(facet.half_size) > 5 * min(facet.half_size)


def test_flat_glass_is_one_facet():
    positions, quads = flat_panel(nx=5, ny=4)
    tris, face = triangulate(quads)
    surface = facets.surface_faces(positions, tris, face)
    for method in ("STRIPS", "CLUSTER"):
        assert facets.divide(surface, 0, method, 0.1).max() == 0
    (facet,) = facets.fit_facets(surface, facets.divide(surface, 0))
    assert np.allclose(np.abs(facet.normal), (0, 1, 0))
    assert np.allclose(sorted(facet.half_size), (0.5, 0.6))


def test_cluster_divides_a_dome_into_connected_planar_regions():
    # A spherical cap: doubly curved, where strips do not apply.
    lat = np.linspace(0, np.radians(50), 9)
    lon = np.linspace(0, 2 * np.pi, 25)[:-1]
    pts = [(0.0, 0.0, 1.0)] + [
        (np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)) for a in lat[1:] for b in lon
    ]
    tris = []
    for j in range(24):
        tris.append((0, 1 + j, 1 + (j + 1) % 24))
    for i in range(len(lat) - 2):
        r0, r1 = 1 + i * 24, 1 + (i + 1) * 24
        for j in range(24):
            a, b, c, d = r0 + j, r0 + (j + 1) % 24, r1 + (j + 1) % 24, r1 + j
            tris += [(a, d, c), (a, c, b)]
    tris = np.array(tris)[:, ::-1]
    surface = facets.surface_faces(np.array(pts), tris, np.arange(len(tris)))
    index = facets.divide(surface, 0, "CLUSTER", 8.0)
    assert 5 < index.max() + 1 < len(tris)
    assert facets.max_deviation_deg(surface, index) <= 2 * 8.0
    neighbours = facets.face_adjacency(surface)
    for f in range(index.max() + 1):  # every region is connected
        members = set(np.flatnonzero(index == f))
        seen, stack = set(), [next(iter(members))]
        while stack:
            x = stack.pop()
            if x in seen:
                continue
            seen.add(x)
            stack.extend(y for y in neighbours[x] if y in members)
        assert seen == members
    counted = facets.divide(surface, 10, "CLUSTER")
    assert counted.max() + 1 <= 10


def test_bad_input_is_refused():
    empty = facets.surface_faces(np.zeros((3, 3)), np.array([[0, 1, 2]]), np.array([0]))
    with pytest.raises(facets.FacetError):
        facets.divide(empty, 0)
    surface = panel_surface(1.0)
    with pytest.raises(facets.FacetError):
        facets.divide(surface, facets.MAX_FACETS + 1)
    with pytest.raises(facets.FacetError):
        facets.divide(surface, 0, "STRIPS", 1e-6, max_facets=8)


# --- the key property: mirrored eye rays are reflected rays ---------------------


def reflected_ray_hits_camera_image(eye, facet, cam, samples=50):
    """For points X on the facet: reflecting E->X about the plane is the line E'->X."""
    pts = facet.centre + RNG.uniform(-1, 1, size=(samples, 1)) * facet.half_size[0] * facet.axis_u
    pts += RNG.uniform(-1, 1, size=(samples, 1)) * facet.half_size[1] * facet.axis_v
    incoming = pts - eye
    reflected = mirror.reflect_direction(incoming, facet.normal)
    from_virtual = pts - cam.location
    cross = np.cross(unit_rows(reflected), unit_rows(from_virtual))
    assert np.abs(cross).max() < 1e-9
    assert (np.einsum("ij,ij->i", reflected, from_virtual) > 0).all()
    # Where the line lands in the virtual image is the texture coordinate.
    far_point = pts + unit_rows(reflected) * 7.3
    return cam.project(pts), cam.project(far_point)


def unit_rows(a):
    return a / np.linalg.norm(a, axis=1, keepdims=True)


@pytest.mark.parametrize("radius", [2.0, 1.0, 0.8, 0.4])
@pytest.mark.parametrize("axis", [(0, 0, 1), (1, 0, 0), (0.3, 0.5, 0.8)])
@pytest.mark.parametrize("kind", ["WINDOW", "PAPER"])
def test_texture_coordinate_is_where_the_reflected_ray_lands(radius, axis, kind):
    surface = panel_surface(radius, axis=axis)
    index = facets.divide(surface, 8)
    eye = rotation_to(axis) @ np.array((0.2, -2.5, 0.3))
    for facet in facets.fit_facets(surface, index):
        cam = projection.facet_camera(kind, eye, facet)
        on_facet, further = reflected_ray_hits_camera_image(eye, facet, cam)
        assert np.allclose(on_facet, further, atol=1e-9)
        assert ((on_facet > -1e-9) & (on_facet < 1 + 1e-9)).all()


def test_window_corners_fill_the_image_exactly():
    surface = panel_surface(1.0)
    eye = np.array((0.4, -2.0, 0.2))
    for facet in facets.fit_facets(surface, facets.divide(surface, 6)):
        uv = projection.window_camera(eye, facet).project(facet.corners())
        assert np.allclose(sorted(map(tuple, np.round(uv, 9))), [(0, 0), (0, 1), (1, 0), (1, 1)])


def test_paper_uv_is_eq2_and_matches_the_camera_projection():
    surface = panel_surface(0.8)
    eye = np.array((0.3, -2.0, 0.4))
    for facet in facets.fit_facets(surface, facets.divide(surface, 5)):
        cam = projection.paper_camera(eye, facet)
        pts = facet.corners()
        assert np.allclose(projection.paper_uv(cam, pts), cam.project(pts), atol=1e-12)
        # The up vector of the paper's camera is level with world +Z.
        assert abs(cam.rotation[2, 0]) < 1e-12


def interpolation_error(kind, eye, facet):
    """Largest gap between linearly interpolated UVs and the exact projection."""
    cam = projection.facet_camera(kind, eye, facet)
    corners = facet.corners()
    uv = cam.project(corners)
    s, t = np.meshgrid(np.linspace(0, 1, 11), np.linspace(0, 1, 11))
    s, t = s.ravel()[:, None], t.ravel()[:, None]
    bilinear = lambda q: (1 - s) * (1 - t) * q[0] + s * (1 - t) * q[1] + s * t * q[2] + (1 - s) * t * q[3]  # noqa
    return float(np.abs(cam.project(bilinear(corners)) - bilinear(uv)).max())


def test_window_interpolation_is_exact_and_paper_is_not():
    positions, quads = flat_panel(width=1.0, height=1.0, nx=1, ny=1)
    tris, face = triangulate(quads)
    (facet,) = facets.fit_facets(facets.surface_faces(positions, tris, face), np.zeros(1, dtype=int))
    errors = []
    for angle in (0, 15, 30, 45, 60, 75):
        a = np.radians(angle)
        eye = np.array((np.sin(a), -np.cos(a), 0.0)) * 2.0  # obliquity of the view
        assert interpolation_error("WINDOW", eye, facet) < 1e-12
        errors.append(interpolation_error("PAPER", eye, facet))
    assert errors[0] < 1e-12  # head-on, the paper's plane is parallel to the facet
    assert all(b > a for a, b in zip(errors[1:], errors[2:]))  # grows with obliquity
    assert errors[-1] > 0.01
    print("PAPER interpolation error by obliquity 0-75°:", ["%.4f" % e for e in errors])


def test_window_camera_clips_behind_the_glass():
    surface = panel_surface(1.0)
    eye = np.array((0.0, -2.0, 0.0))
    facet = facets.fit_facets(surface, facets.divide(surface, 4))[1]
    cam = projection.window_camera(eye, facet)
    plane = cam.clip_plane
    assert plane[:3] @ eye + plane[3] > 0  # the viewer's side is kept
    behind = facet.centre - facet.normal * 0.5 * np.sign((eye - facet.centre) @ facet.normal)
    assert plane[:3] @ behind + plane[3] < 0
    # The near plane is the facet plane.
    depth = -((facet.centre - cam.location) @ cam.rotation[:, 2])
    assert np.isclose(depth, cam.near)


def test_eye_in_the_plane_is_degenerate():
    surface = panel_surface(1.0)
    facet = facets.fit_facets(surface, facets.divide(surface, 1))[0]
    with pytest.raises(projection.DegenerateView):
        projection.window_camera(facet.centre + facet.axis_u, facet)


@pytest.mark.parametrize("kind", ["PAPER", "WINDOW"])
def test_facets_or_eyes_that_are_not_finite_are_degenerate(kind):
    """Glass scaled flat fits a facet of NaN: its camera must not be made (it would draw anywhere)."""
    import dataclasses

    surface = panel_surface(1.0)
    facet = facets.fit_facets(surface, facets.divide(surface, 1))[0]
    eye = np.array((0.0, -2.0, 0.0))
    assert np.isfinite(projection.facet_camera(kind, eye, facet).matrix_world).all()
    for broken, where in ((dataclasses.replace(facet, normal=np.full(3, np.nan)), np.array(eye)),
                          (dataclasses.replace(facet, half_size=np.array([np.nan, 0.5])), np.array(eye)),
                          (facet, np.array((np.inf, -2.0, 0.0)))):
        with pytest.raises(projection.DegenerateView):
            projection.facet_camera(kind, where, broken)


# --- atlas --------------------------------------------------------------------


def test_atlas_tiles_do_not_overlap_and_follow_aspect():
    halves = [(0.05, 0.5), (0.5, 0.5), (0.3, 0.1)] * 7
    sizes = [atlas.tile_size(h, 128) for h in halves]
    assert sizes[0] == (13 + 4, 128 + 4)
    layout = atlas.pack(sizes)
    grid = np.zeros((layout.height, layout.width), dtype=int)
    for t, (w, h) in zip(layout.tiles, sizes):
        assert (t.width, t.height) == (w, h)
        grid[t.y : t.y + h, t.x : t.x + w] += 1
    assert grid.max() == 1
    assert layout.texels() < 1.6 * sum(w * h for w, h in sizes)


def test_atlas_refuses_oversize():
    with pytest.raises(atlas.AtlasError):
        atlas.pack([(100, 100)] * 4, max_size=150)
    with pytest.raises(atlas.AtlasError):
        atlas.tile_size((1, 1), 0)


@pytest.mark.parametrize("kind", ["WINDOW", "PAPER"])
def test_tile_frustum_has_square_pixels_and_a_gutter(kind):
    surface = panel_surface(0.8)
    eye = np.array((0.3, -2.0, 0.4))
    for facet in facets.fit_facets(surface, facets.divide(surface, 7)):
        w, h = atlas.tile_size(facet.half_size, 100)
        cam = projection.facet_camera(kind, eye, facet, (w, h, atlas.GUTTER))
        assert np.isclose((cam.right - cam.left) / w, (cam.top - cam.bottom) / h)
        pixels = cam.project(facet.corners()) * (w, h)
        g = atlas.GUTTER
        assert pixels.min() >= g - 1e-6
        assert pixels[:, 0].max() <= w - g + 1e-6 and pixels[:, 1].max() <= h - g + 1e-6
        # The rectangle fills the inner tile along at least one axis.
        filled = (np.ptp(pixels[:, 0]) / (w - 2 * g), np.ptp(pixels[:, 1]) / (h - 2 * g))
        assert max(filled) > 0.999 if kind == "WINDOW" else max(filled) > 0.9


def test_group_facet_frames_every_member_tightly():
    """A group's rectangle holds every member's corners and touches them on all four sides."""
    from curved_glass_reflections.core import planning

    rng = np.random.default_rng(5)
    normal = np.array((0.0, -1.0, 0.0))
    members = []
    for _ in range(12):
        angle = rng.uniform(0.0, np.pi)
        axis_u = np.array((np.cos(angle), 0.0, np.sin(angle)))
        axis_v = np.cross(normal, axis_u)
        centre = np.array((rng.uniform(-5, 5), 0.0, rng.uniform(0, 20)))
        members.append(facets.Facet(centre, normal, axis_u, axis_v, rng.uniform(0.1, 2.0, 2), np.array([0])))
    group = planning.group_facet(members)
    corners = np.concatenate([m.corners() for m in members]) - group.centre
    along = np.stack((corners @ group.axis_u, corners @ group.axis_v), axis=1)
    assert np.allclose(np.abs(along).max(axis=0), group.half_size, atol=1e-9)
    assert np.allclose(along.max(axis=0), -along.min(axis=0), atol=1e-9)
    assert np.allclose(corners @ group.normal, 0.0, atol=1e-9)
    assert planning.group_facet(members[:1]) is members[0]


def test_projection_behind_or_at_the_eye_is_not_finite_and_quiet():
    surface = panel_surface(0.8)
    facet = facets.fit_facets(surface, facets.divide(surface, 1))[0]
    cam = projection.window_camera(np.array((0.3, -2.0, 0.4)), facet)
    with np.errstate(all="raise"):
        uv = cam.project(np.array((cam.location, cam.location + (1.0, 0.0, 0.0), cam.location + (0.0, -1.0, 0.0))))
    assert uv.shape == (3, 2) and not np.isfinite(uv[:2]).all()


@pytest.mark.parametrize("kind", ["WINDOW", "PAPER"])
def test_camera_view_matrix_is_the_inverse_of_its_placement(kind):
    """The rigid inverse (transposed rotation) every reflection camera uses equals the general inverse."""
    facet = facets.Facet(np.array([0.3, 2.0, 1.1]), np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0]),
                         np.array([0.0, 0.0, 1.0]), np.array([0.2, 0.5]), np.arange(1))
    rotation = rotation_to(np.array([0.3, -0.2, 0.9]))
    moved = facets.Facet(rotation @ facet.centre, rotation @ facet.normal, rotation @ facet.axis_u,
                         rotation @ facet.axis_v, facet.half_size, facet.faces)
    camera = projection.facet_camera(kind, np.array([-0.4, -1.5, 1.4]), moved)
    view = camera.view_matrix()
    assert np.allclose(view, np.linalg.inv(camera.matrix_world), atol=1e-12)
    assert np.allclose(view @ camera.matrix_world, np.eye(4), atol=1e-12)
    skewed = camera.matrix_world.copy()
    skewed[:3, 0] *= 2.0  # not a rotation: the rigid inverse is not its inverse
    assert not np.allclose(projection.rigid_inverse(skewed) @ skewed, np.eye(4), atol=1e-6)


def thin_solid_surface(radius=5.0, thickness=0.02, segments=40):
    """A curved panel as a closed thin solid: the front, a back `thickness` behind it, and the edges."""
    positions, quads = cylinder_panel(radius, chord=5.0, height=2.5, segments=segments, concave=False)
    n = len(positions)
    axis_point = np.array((0.0, -radius * np.cos(np.arcsin(2.5 / radius)), 0.0))
    radial = positions - axis_point
    radial[:, 2] = 0.0
    back = positions - thickness * radial / np.linalg.norm(radial, axis=1)[:, None]
    row = segments + 1
    rim = [(i, i + 1, n + i + 1, n + i) for i in range(segments)]  # bottom
    rim += [(row + i + 1, row + i, n + row + i, n + row + i + 1) for i in range(segments)]  # top
    rim += [(0, n, n + row, row), (segments, row + segments, n + row + segments, n + segments)]  # the sides
    faces = np.concatenate((quads, quads[:, ::-1] + n, np.array(rim)))
    tris, face = triangulate(faces)
    return facets.surface_faces(np.concatenate((positions, back)), tris, face)


def test_a_closed_thin_solid_is_refused_by_strips_with_what_to_do():
    """Glass exported as a thin solid (front, back and edges in one mesh): strips mixed its sides in a pane (8
    asked, 5 made, 21.5 dB), and the automatic count said more than 256 would be needed. Strips say why and what
    to do; Clusters cut it, each pane on one side; one sheet of it, or a whole glass tube, is cut as before."""
    solid = thin_solid_surface()
    for count in (0, 8):
        with pytest.raises(facets.FacetError, match="closed solid.*Clusters"):
            facets.divide(solid, count)
    index = facets.divide(solid, 0, "CLUSTER", 1.0)
    assert facets.max_deviation_deg(solid, index) <= 1.0
    sheet = panel_surface(5.0)
    assert facets.divide(sheet, 8).max() == 7 and facets.is_closed(solid) and not facets.is_closed(sheet)
    positions, quads = cylinder_panel(1.0, chord=2.0, segments=64, concave=False)  # half a tube
    tube_positions = np.concatenate((positions, positions * (-1, -1, 1)))
    tube = facets.surface_faces(tube_positions, *triangulate(np.concatenate((quads, quads + len(positions)))))
    assert facets.max_deviation_deg(tube, facets.divide(tube, 16)) < 15.0
