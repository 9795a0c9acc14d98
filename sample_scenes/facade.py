"""An architect's street scene: a curved glass curtain wall facing a street.

Layout (metres, Z up, street along X, building on the +Y side):

* the flat façade plane is y = 0, facing the street (-Y);
* a cylindrical curtain wall (vertical axis, radius 12 m, 60 degrees) spans
  x in [0, 12] and bulges toward the street (convex, apex at y = -1.6);
  it is made of ``panels_x`` x ``floors`` separate panel objects
  "Curtain.<col>.<floor>", each two quads wide;
* a flat curtain wall of ``flat_panels_x`` x ``floors`` coplanar panel objects
  "Flat.<col>.<floor>" lies in the plane y = 0 at x < 0;
* across the street: pavements, other buildings, trees, and cars driving
  along the street over frames 1-48;
* the camera stands on the far pavement at eye height looking at the façade.
"""

import math

from . import _common as C

CURTAIN_RADIUS = 12.0
CURTAIN_ARC = math.radians(60.0)
CURTAIN_CENTER_X = 6.0
AXIS_Y = CURTAIN_RADIUS * math.cos(CURTAIN_ARC / 2)   # axis behind the facade plane
FLOOR_HEIGHT = 3.5
FLAT_PANEL_WIDTH = 1.5

FPS = 24
FRAME_END = 48

CAMERA_LOCATION = (2.0, -15.5, 1.7)
CAMERA_TARGET = (2.0, -0.5, 8.0)
CAMERA_LENS = 24.0


def curtain_point(theta, z):
    """Point of the curtain-wall cylinder at angle ``theta`` (0 = apex)."""
    return (CURTAIN_CENTER_X + CURTAIN_RADIUS * math.sin(theta),
            AXIS_Y - CURTAIN_RADIUS * math.cos(theta),
            z)


def _panel(corner_columns, z0, z1):
    """Panel through the given (x, y) columns, one quad per column gap.

    Returns (MeshData in local coordinates, origin).  Quads are ordered so the
    normal points to the street side of the columns' direction of travel.
    """
    (xa, ya), (xb, yb) = corner_columns[0], corner_columns[-1]
    origin = ((xa + xb) / 2, (ya + yb) / 2, (z0 + z1) / 2)
    ox, oy, oz = origin
    n = len(corner_columns) - 1
    verts = ([(x - ox, y - oy, z0 - oz) for x, y in corner_columns]
             + [(x - ox, y - oy, z1 - oz) for x, y in corner_columns])
    faces, uvs = [], []
    for i in range(n):
        faces.append((i, i + 1, n + 2 + i, n + 1 + i))
        uvs += [(i / n, 0.0), ((i + 1) / n, 0.0), ((i + 1) / n, 1.0), (i / n, 1.0)]
    md = C.MeshData()
    md.add_indexed(verts, faces, uvs)
    return md, origin


def _curtain_frame(panels_x, floors):
    """Mullions (radial boxes) and slab edges (chord boxes) of the curved wall."""
    md = C.MeshData()
    height = floors * FLOOR_HEIGHT
    step = CURTAIN_ARC / panels_x
    for c in range(panels_x + 1):
        theta = -CURTAIN_ARC / 2 + step * c
        x, y, _ = curtain_point(theta, 0.0)
        md.merge(C.box((x, y, height / 2), (0.08, 0.2, height), rotation_z=theta))
    for f in range(floors + 1):
        z = f * FLOOR_HEIGHT
        for c in range(panels_x):
            t0 = -CURTAIN_ARC / 2 + step * c
            t1 = t0 + step
            xa, ya, _ = curtain_point(t0, z)
            xb, yb, _ = curtain_point(t1, z)
            chord = math.hypot(xb - xa, yb - ya)
            md.merge(C.box(((xa + xb) / 2, (ya + yb) / 2, z), (chord + 0.02, 0.3, 0.3),
                           rotation_z=(t0 + t1) / 2))
    return md


def _flat_frame(flat_panels_x, floors):
    md = C.MeshData()
    height = floors * FLOOR_HEIGHT
    x0 = -FLAT_PANEL_WIDTH * flat_panels_x
    for c in range(flat_panels_x + 1):
        md.merge(C.box((x0 + FLAT_PANEL_WIDTH * c, 0.0, height / 2), (0.08, 0.2, height)))
    width = FLAT_PANEL_WIDTH * flat_panels_x
    for f in range(floors + 1):
        md.merge(C.box((x0 + width / 2, 0.0, f * FLOOR_HEIGHT), (width + 0.08, 0.3, 0.3)))
    return md


def _car_mesh():
    md = C.MeshData()
    md.merge(C.box((0.0, 0.0, 0.7), (4.2, 1.8, 0.8)))
    md.merge(C.box((-0.2, 0.0, 1.4), (2.2, 1.6, 0.6)))
    for sx in (-1.3, 1.3):
        for sy in (-0.85, 0.85):
            md.merge(C.box((sx, sy, 0.32), (0.64, 0.25, 0.64)))
    return md


# (x centre, width, depth, height) of the buildings across the street.
_OPPOSITE_BUILDINGS = (
    (-34.0, 14.0, 12.0, 15.0),
    (-18.0, 12.0, 14.0, 24.0),
    (-4.0, 11.0, 12.0, 12.0),
    (9.0, 13.0, 13.0, 19.0),
    (24.0, 12.0, 12.0, 28.0),
    (38.0, 12.0, 14.0, 10.0),
)
# (x, y) of the trees on both pavements.
_TREES = ((-20.0, -2.8), (-8.5, -2.8), (16.0, -2.8), (24.0, -2.8),
          (-22.0, -15.0), (-12.0, -15.0), (14.0, -15.0), (26.0, -15.0))
# (name, colour, y of the lane, x at frame 1, x at frame 48)
_CARS = (
    ("Car Red", (0.7, 0.05, 0.04), -6.0, -30.0, 30.0),
    ("Car Blue", (0.05, 0.15, 0.6), -10.5, 26.0, -24.0),
    ("Car Yellow", (0.85, 0.65, 0.05), -6.0, -48.0, 4.0),
)


def build(scene=None, panels_x=24, floors=6, flat_panels_x=10, emission_only=False):
    """Build the façade scene; see the module docstring.

    Returns a dict with "glass" (curved panels), "flat_glass", "camera",
    "movers", "objects" and "collection".
    """
    panels_x, floors, flat_panels_x = int(panels_x), int(floors), int(flat_panels_x)
    if panels_x < 1 or floors < 1 or flat_panels_x < 0:
        raise ValueError(
            f"need panels_x >= 1, floors >= 1, flat_panels_x >= 0; "
            f"got {panels_x}, {floors}, {flat_panels_x}")

    scene = C.resolve_scene(scene)
    C.setup_scene(scene, frame_end=FRAME_END, fps=FPS)
    coll = C.new_collection(scene, "Facade")
    objects = []
    em = bool(emission_only)

    def add(name, md, mat, **kw):
        obj = C.mesh_object(name, md, coll, mat, **kw)
        objects.append(obj)
        return obj

    # Materials ---------------------------------------------------------
    glass_mat = C.glass_base_material("Curtain Glass Base")
    frame_mat = C.surface_material("Mullion", (0.12, 0.13, 0.14), em, roughness=0.3)
    body_mat = C.surface_material("Building Concrete", (0.55, 0.53, 0.5), em,
                                  C.grid_image("Concrete Grid", 'UV_GRID', 256))
    opposite_mat = C.surface_material("Opposite Buildings", (0.7, 0.7, 0.7), em,
                                      C.grid_image("Facade Grid", 'COLOR_GRID', 512))
    road_mat = C.surface_material("Asphalt", (0.06, 0.06, 0.065), em, roughness=0.8)
    pavement_mat = C.surface_material("Pavement", (0.6, 0.6, 0.6), em,
                                      C.grid_image("Pavement Grid", 'UV_GRID', 512))
    ground_mat = C.surface_material("Ground", (0.2, 0.35, 0.15), em)
    trunk_mat = C.surface_material("Tree Trunk", (0.25, 0.15, 0.08), em)
    crown_mat = C.surface_material("Tree Crown", (0.1, 0.4, 0.1), em)

    height = floors * FLOOR_HEIGHT

    # Curved curtain wall ---------------------------------------------------
    glass = []
    step = CURTAIN_ARC / panels_x
    for f in range(floors):
        z0, z1 = f * FLOOR_HEIGHT, (f + 1) * FLOOR_HEIGHT
        for c in range(panels_x):
            t0 = -CURTAIN_ARC / 2 + step * c
            cols = [curtain_point(t0 + step * k / 2, 0.0)[:2] for k in range(3)]
            md, origin = _panel(cols, z0, z1)
            glass.append(add(f"Curtain.{c}.{f}", md, glass_mat, location=origin))

    # Flat curtain wall (all panels in the plane y = 0) ---------------------
    flat_glass = []
    x_start = -FLAT_PANEL_WIDTH * flat_panels_x
    for f in range(floors):
        z0, z1 = f * FLOOR_HEIGHT, (f + 1) * FLOOR_HEIGHT
        for c in range(flat_panels_x):
            xa = x_start + FLAT_PANEL_WIDTH * c
            cols = [(xa + FLAT_PANEL_WIDTH * k / 2, 0.0) for k in range(3)]
            md, origin = _panel(cols, z0, z1)
            flat_glass.append(add(f"Flat.{c}.{f}", md, glass_mat, location=origin))

    # Frames, building body ------------------------------------------------
    add("Curtain Frame", _curtain_frame(panels_x, floors), frame_mat)
    if flat_panels_x:
        add("Flat Frame", _flat_frame(flat_panels_x, floors), frame_mat)
    west = x_start - 2.0
    east = CURTAIN_CENTER_X + CURTAIN_RADIUS * math.sin(CURTAIN_ARC / 2) + 2.0
    body = C.MeshData()
    body.merge(C.box(((west + east) / 2, 8.3, (height + 1.0) / 2),
                     (east - west, 16.0, height + 1.0)))
    body.merge(C.box((west + 1.0, 0.0, (height + 1.0) / 2), (2.0, 0.6, height + 1.0)))
    body.merge(C.box((east - 1.0, 0.0, (height + 1.0) / 2), (2.0, 0.6, height + 1.0)))
    add("Building", body, body_mat)

    # Street ------------------------------------------------------------------
    add("Ground", C.grid((0, 0, -0.02), (1, 0, 0), (0, 1, 0),
                         [-80.0, 80.0], [-50.0, 50.0]), ground_mat)
    add("Road", C.grid((0, 0, 0), (1, 0, 0), (0, 1, 0),
                       C.breakpoints([(-80.0, 80.0, 16)]), [-13.0, -4.0]), road_mat)
    add("Pavement Near", C.box((0.0, -2.0 - 0.15, 0.075), (160.0, 4.3, 0.15)), pavement_mat)
    add("Pavement Far", C.box((0.0, -15.0, 0.075), (160.0, 4.0, 0.15)), pavement_mat)
    opposite = C.MeshData()
    for x, w, d, h in _OPPOSITE_BUILDINGS:
        opposite.merge(C.box((x, -17.5 - d / 2, h / 2), (w, d, h)))
    add("Opposite Buildings", opposite, opposite_mat)
    for i, (x, y) in enumerate(_TREES):
        add(f"Tree.{i}.Trunk", C.cone((x, y, 0.15), 0.15, 0.15, 2.6, 8), trunk_mat)
        add(f"Tree.{i}.Crown", C.cone((x, y, 2.0), 1.6, 0.0, 4.5, 12), crown_mat)

    movers = []
    car_md = _car_mesh()
    for name, color, lane_y, x_first, x_last in _CARS:
        mat = C.surface_material(name, color, em, roughness=0.25)
        car = add(name, car_md, mat, location=(x_first, lane_y, 0.0))
        C.key_locations(car, [(1, (x_first, lane_y, 0.0)),
                              (FRAME_END, (x_last, lane_y, 0.0))])
        if x_last < x_first:
            car.rotation_euler = (0.0, 0.0, math.pi)
        movers.append(car)

    # Camera, light, world --------------------------------------------------
    camera = C.camera_object("Camera", coll, CAMERA_LOCATION, target=CAMERA_TARGET,
                             lens=CAMERA_LENS)
    objects.append(camera)
    scene.camera = camera
    if em:
        C.make_world(scene, "Facade World", (0.0, 0.0, 0.0), strength=0.0)
    else:
        sun = C.light_object("Sun", coll, 'SUN', (0.0, -20.0, 30.0), 3.0,
                             color=(1.0, 0.96, 0.9),
                             rotation=(math.radians(50.0), 0.0, math.radians(20.0)))
        objects.append(sun)
        C.make_world(scene, "Facade World", (0.45, 0.6, 0.85))

    scene.frame_set(1)
    return {
        "glass": glass,
        "flat_glass": flat_glass,
        "camera": camera,
        "movers": movers,
        "objects": objects,
        "collection": coll,
    }
