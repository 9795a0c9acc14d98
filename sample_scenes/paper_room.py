"""The room scene of Hirano et al.: a falling apple reflected in a curved window.

Layout (metres, Z up):

* closed box room x, y in [-2, 2], z in [0, 2.5], floor at z = 0;
* window opening in the +Y wall, 1.2 m wide, 1.0 m tall, sill at 0.9 m;
* "Glass" fills the window: flat, or a vertical cylindrical segment of radius
  ``radius_cm`` whose chord is the window width, bulging outward (+Y) so it is
  concave seen from the room; its face normals point into the room;
* "Camera" at the room centre, eye height 1.6 m, looking along +Y;
* "Apple" falls freely behind and beside the camera so that it is seen in the
  window by reflection.

With the default arguments the scene has 2,009 polygons, like the paper's.
"""

import math

from . import _common as C

ROOM_HALF = 2.0          # room spans [-2, 2] in x and y
ROOM_HEIGHT = 2.5
WINDOW_WIDTH = 1.2
WINDOW_HEIGHT = 1.0
WINDOW_SILL = 0.9
WINDOW_CENTER = (0.0, ROOM_HALF, WINDOW_SILL + WINDOW_HEIGHT / 2)

CAMERA_LOCATION = (0.0, 0.0, 1.6)
CAMERA_LENS = 35.0

GRAVITY = 9.81
FPS = 24
FRAME_END = 24
APPLE_RADIUS = 0.08
APPLE_START = (0.3, -1.0, 2.2)   # x, y, z0


def apple_height(frame, fps=FPS):
    """Apple centre height at ``frame``: free fall from z0, resting on the floor."""
    t = (frame - 1) / fps
    return max(APPLE_START[2] - 0.5 * GRAVITY * t * t, APPLE_RADIUS)


def _glass_profile(radius, segments):
    """(x, y) of the glass columns, local to the window centre."""
    half = WINDOW_WIDTH / 2
    if radius is None:
        return [(-half + WINDOW_WIDTH * i / segments, 0.0) for i in range(segments + 1)]
    depth = math.sqrt(radius * radius - half * half)   # axis lies at y = -depth
    theta_max = math.asin(half / radius)
    pts = []
    for i in range(segments + 1):
        theta = -theta_max + 2.0 * theta_max * i / segments
        pts.append((radius * math.sin(theta), radius * math.cos(theta) - depth))
    return pts


def _glass_mesh(profile, rows=1):
    """Rows of quads; normals toward -Y (into the room)."""
    md = C.MeshData()
    n = len(profile) - 1
    half_h = WINDOW_HEIGHT / 2
    verts = [(x, y, -half_h + WINDOW_HEIGHT * r / rows) for r in range(rows + 1) for x, y in profile]
    faces, uvs = [], []
    for r in range(rows):
        base, v0, v1 = r * (n + 1), r / rows, (r + 1) / rows
        for i in range(n):
            faces.append((base + i, base + i + 1, base + n + 1 + i + 1, base + n + 1 + i))
            uvs += [(i / n, v0), ((i + 1) / n, v0), ((i + 1) / n, v1), (i / n, v1)]
    md.add_indexed(verts, faces, uvs)
    return md


def _bay_caps(profile):
    """Sill and head n-gons closing the bulge between the wall and the glass."""
    md = C.MeshData()
    cx, cy, cz = WINDOW_CENTER
    half = WINDOW_WIDTH / 2
    depth = max(y for _, y in profile) or 1.0
    arc = [(cx + x, cy + y) for x, y in reversed(profile)]  # +x -> -x: CCW from above

    def uv(p):
        return ((p[0] - cx + half) / WINDOW_WIDTH, (p[1] - cy) / depth)

    z_sill = cz - WINDOW_HEIGHT / 2
    z_head = cz + WINDOW_HEIGHT / 2
    md.add_face([(x, y, z_sill) for x, y in arc], [uv(p) for p in arc])          # normal +Z
    md.add_face([(x, y, z_head) for x, y in reversed(arc)],
                [uv(p) for p in reversed(arc)])                                   # normal -Z
    return md


def _room_surfaces():
    """Floor, ceiling and walls, all with normals facing into the room."""
    h = ROOM_HALF
    span = C.breakpoints([(-h, h, 20)])
    wall_z = C.breakpoints([(0.0, ROOM_HEIGHT, 10)])
    win_half = WINDOW_WIDTH / 2
    win_x = C.breakpoints([(-h, -win_half, 7), (-win_half, win_half, 6), (win_half, h, 7)])
    win_z = C.breakpoints([(0.0, WINDOW_SILL, 4),
                           (WINDOW_SILL, WINDOW_SILL + WINDOW_HEIGHT, 4),
                           (WINDOW_SILL + WINDOW_HEIGHT, ROOM_HEIGHT, 2)])

    def in_window(i, j):
        return 7 <= i < 13 and 4 <= j < 8

    return {
        "Floor": C.grid((0, 0, 0), (1, 0, 0), (0, 1, 0), span, span),
        "Ceiling": C.grid((0, 0, ROOM_HEIGHT), (0, 1, 0), (1, 0, 0), span, span),
        "Wall Back": C.grid((0, -h, 0), (-1, 0, 0), (0, 0, 1), span, wall_z),
        "Wall Left": C.grid((-h, 0, 0), (0, 1, 0), (0, 0, 1), span, wall_z),
        "Wall Right": C.grid((h, 0, 0), (0, -1, 0), (0, 0, 1), span, wall_z),
        "Wall Window": C.grid((0, h, 0), (1, 0, 0), (0, 0, 1), win_x, win_z, skip=in_window),
    }


def _table(cx, cy):
    md = C.MeshData()
    w, d, top_z, t, leg = 1.2, 0.7, 0.75, 0.04, 0.05
    md.merge(C.box((cx, cy, top_z - t / 2), (w, d, t)))
    leg_h = top_z - t
    for sx in (-1, 1):
        for sy in (-1, 1):
            md.merge(C.box((cx + sx * (w / 2 - 0.06), cy + sy * (d / 2 - 0.06), leg_h / 2),
                           (leg, leg, leg_h)))
    return md


def _chair(cx, cy):
    md = C.MeshData()
    s, seat_z, t, leg = 0.42, 0.45, 0.04, 0.04
    md.merge(C.box((cx, cy, seat_z - t / 2), (s, s, t)))
    leg_h = seat_z - t
    for sx in (-1, 1):
        for sy in (-1, 1):
            md.merge(C.box((cx + sx * (s / 2 - 0.03), cy + sy * (s / 2 - 0.03), leg_h / 2),
                           (leg, leg, leg_h)))
    back_h = 0.45
    md.merge(C.box((cx, cy - s / 2 + 0.02, seat_z + back_h / 2), (s, 0.04, back_h)))
    return md


def _shelf(x0, x1, y0, y1, height):
    md = C.MeshData()
    depth, t = x1 - x0, 0.03
    cx = (x0 + x1) / 2
    for y in (y0 + t / 2, y1 - t / 2):
        md.merge(C.box((cx, y, height / 2), (depth, t, height)))
    inner = (y1 - y0) - 2 * t
    for z in (0.05, 0.5, 0.95, 1.4, height - t / 2):
        md.merge(C.box((cx, (y0 + y1) / 2, z), (depth, inner, t)))
    md.merge(C.box((x1 - 0.01, (y0 + y1) / 2, height / 2), (0.02, inner, height)))
    return md


def _picture_frame(y, z, width=0.8, height=0.6):
    """Frame of four boxes on the left wall (x = -2); returns (frame, canvas)."""
    x = -ROOM_HALF + 0.015
    bar = 0.05
    frame = C.MeshData()
    frame.merge(C.box((x, y, z + height / 2 + bar / 2), (0.03, width + 2 * bar, bar)))
    frame.merge(C.box((x, y, z - height / 2 - bar / 2), (0.03, width + 2 * bar, bar)))
    frame.merge(C.box((x, y - width / 2 - bar / 2, z), (0.03, bar, height)))
    frame.merge(C.box((x, y + width / 2 + bar / 2, z), (0.03, bar, height)))
    canvas = C.grid((-ROOM_HALF + 0.01, y, z), (0, 1, 0), (0, 0, 1),
                    [-width / 2, width / 2], [-height / 2, height / 2])
    return frame, canvas


def build(scene=None, radius_cm=80.0, emission_only=False, glass_segments=96, glass_rows=1):
    """Build the paper room; see the module docstring.

    ``radius_cm`` None or inf gives flat glass.  Returns a dict with "glass",
    "apple", "camera", "objects" and "collection". ``glass_rows`` cuts the
    glass across its height too: flat-pane reflections do not need it, the
    curvature correction is as accurate as the glass mesh is dense.
    """
    if radius_cm is None or math.isinf(radius_cm):
        radius = None
    else:
        radius = float(radius_cm) / 100.0
        if not radius > WINDOW_WIDTH / 2:
            raise ValueError(
                f"radius_cm must exceed half the window width "
                f"({WINDOW_WIDTH * 50:.0f} cm), got {radius_cm!r}")
    glass_segments = int(glass_segments)
    if glass_segments < 1:
        raise ValueError(f"glass_segments must be >= 1, got {glass_segments}")

    scene = C.resolve_scene(scene)
    C.setup_scene(scene, frame_end=FRAME_END, fps=FPS)
    coll = C.new_collection(scene, "Paper Room")
    objects = []
    em = bool(emission_only)

    def add(name, md, mat, **kw):
        obj = C.mesh_object(name, md, coll, mat, **kw)
        objects.append(obj)
        return obj

    # Materials ----------------------------------------------------------
    mats = {
        "Floor": C.surface_material("Floor", (0.8, 0.8, 0.8), em,
                                    C.grid_image("Floor Grid", 'UV_GRID', 512)),
        "Ceiling": C.surface_material("Ceiling", (0.9, 0.9, 0.88), em),
        "Wall Back": C.surface_material("Wall Back", (0.8, 0.8, 0.8), em,
                                        C.grid_image("Back Wall Grid", 'COLOR_GRID', 512)),
        "Wall Left": C.surface_material("Wall Left", (0.8, 0.8, 0.8), em,
                                        C.grid_image("Left Wall Grid", 'UV_GRID', 256)),
        "Wall Right": C.surface_material("Wall Right", (0.35, 0.6, 0.4), em),
        "Wall Window": C.surface_material("Wall Window", (0.4, 0.5, 0.75), em),
    }
    table_mat = C.surface_material("Table Wood", (0.45, 0.28, 0.15), em, roughness=0.4)
    chair_mat = C.surface_material("Chair", (0.75, 0.55, 0.2), em)
    shelf_mat = C.surface_material("Shelf", (0.6, 0.45, 0.3), em)
    frame_mat = C.surface_material("Picture Frame", (0.08, 0.06, 0.04), em)
    canvas_mat = C.surface_material("Picture", (0.8, 0.8, 0.8), em,
                                    C.grid_image("Picture Grid", 'COLOR_GRID', 256))
    rug_mat = C.surface_material("Rug", (0.6, 0.12, 0.18), em, roughness=0.9)
    apple_mat = C.surface_material("Apple", (0.8, 0.03, 0.02), em, roughness=0.35)
    glass_mat = C.glass_base_material("Glass Base")

    # Room ------------------------------------------------------------------
    for name, md in _room_surfaces().items():
        add(name, md, mats[name])

    profile = _glass_profile(radius, glass_segments)
    glass = add("Glass", _glass_mesh(profile, max(1, int(glass_rows))), glass_mat, location=WINDOW_CENTER)
    if radius is not None:
        add("Window Bay", _bay_caps(profile), mats["Wall Window"])

    # Furniture -------------------------------------------------------------
    add("Table", _table(-1.0, 1.0), table_mat)
    add("Chair", _chair(-1.0, 0.35), chair_mat)
    add("Shelf", _shelf(1.65, 1.98, -1.6, -0.6, 1.8), shelf_mat)
    frame_md, canvas_md = _picture_frame(-0.6, 1.5)
    add("Picture Frame", frame_md, frame_mat)
    add("Picture", canvas_md, canvas_mat)
    add("Rug", C.grid((-1.0, 0.7, 0.004), (1, 0, 0), (0, 1, 0),
                      [-0.8, 0.0, 0.8], [-0.6, 0.0, 0.6]), rug_mat)

    # Apple -----------------------------------------------------------------
    apple = add("Apple", C.uv_sphere(APPLE_RADIUS, 16, 12), apple_mat,
                location=(APPLE_START[0], APPLE_START[1], APPLE_START[2]), smooth=True)
    C.key_locations(apple, [
        (f, (APPLE_START[0], APPLE_START[1], apple_height(f, FPS)))
        for f in range(1, FRAME_END + 1)
    ])

    # Camera, light, world --------------------------------------------------
    camera = C.camera_object("Camera", coll, CAMERA_LOCATION,
                             rotation=(math.pi / 2, 0.0, 0.0), lens=CAMERA_LENS)
    objects.append(camera)
    scene.camera = camera
    if em:
        C.make_world(scene, "Paper Room World", (0.0, 0.0, 0.0), strength=0.0)
    else:
        light = C.light_object("Room Light", coll, 'POINT', (-0.8, 0.6, 2.2), 150.0,
                               color=(1.0, 0.95, 0.85))
        light.data.shadow_soft_size = 0.1
        objects.append(light)
        C.make_world(scene, "Paper Room World", (0.03, 0.03, 0.035))

    scene.frame_set(1)
    return {
        "glass": glass,
        "apple": apple,
        "camera": camera,
        "objects": objects,
        "collection": coll,
    }
