"""The environment-mapping baseline: a cube map rendered from the glass centre.

Six 90-degree VirtualCameras at one point draw the scene with the add-on's own
renderer (render_atlas) into a 3 x 2 atlas of square faces. A glass pixel is
then looked up by its reflection vector alone, as environment mapping does:
the map has no parallax, which is what the paper's near-field room exposes.

The reflection vector of a pixel comes from the camera ray, cast to the glass
with a BVHTree, and the glass's interpolated (smooth) corner normal there.
The same face convention is used by the GLSL lookup in viewdraw.
"""

import numpy as np
from mathutils import Vector
from mathutils.bvhtree import BVHTree

from ..core import atlas
from ..core.atlas import TileView
from ..core.projection import VirtualCamera
from ..render import atlas_renderer, scene_batches, shaders
from ..render.gpu_context import ensure_gpu
from ..scene.glass_objects import facet_camera_names
from ..scene.runtime import RUNTIME

# (forward, up) of the six faces, +X -X +Y -Y +Z -Z. right = forward x up.
FACES = (
    ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
)


def face_frames():
    """(6, 3, 3): rows right, up, forward of each face."""
    out = np.zeros((6, 3, 3))
    for k, (forward, up) in enumerate(FACES):
        f, u = np.array(forward), np.array(up)
        out[k] = (np.cross(f, u), u, f)
    return out


def layout(face):
    """The 3 x 2 atlas of faces of `face` pixels: face k at column k % 3, row k // 3."""
    tiles = [atlas.Tile((k % 3) * face, (k // 3) * face, face, face) for k in range(6)]
    return atlas.AtlasLayout(3 * face, 2 * face, tiles)


def cube_cameras(centre, near=0.01, far=200.0):
    cams = []
    for right, up, forward in face_frames():
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, up, -forward, centre
        cams.append(VirtualCamera(m, -1.0, 1.0, -1.0, 1.0, near, far, np.array((0.0, 0.0, 0.0, 1.0)), "CUBE"))
    return cams


def glass_centre(glass):
    """Area-weighted centre of the glass surface in world space."""
    m = np.array(glass.matrix_world)
    mesh = glass.data
    centres = np.empty(len(mesh.polygons) * 3)
    mesh.polygons.foreach_get("center", centres)
    areas = np.empty(len(mesh.polygons))
    mesh.polygons.foreach_get("area", areas)
    local = (centres.reshape(-1, 3) * areas[:, None]).sum(axis=0) / areas.sum()
    return local @ m[:3, :3].T + m[:3, 3]


def render_cubemap(scene, depsgraph, glass, face, centre=None):
    """Draw the six faces; returns (pixels (2F, 3F, 4) float32, RenderTimings, centre).

    The glass and the add-on's facet cameras are left out, as in an update.
    """
    ensure_gpu()
    centre = glass_centre(glass) if centre is None else np.asarray(centre, dtype=np.float64)
    cache, pool = RUNTIME.caches()
    shader = shaders.surface_shader()
    skip = {glass.name} | facet_camera_names(scene)
    items = scene_batches.collect_draw_items(depsgraph, cache, shader, skip, {})
    lighting = scene_batches.scene_lighting(scene, depsgraph)
    background = scene_batches.world_color(scene)
    grid = layout(face)
    views = [TileView(t, c) for t, c in zip(grid.tiles, cube_cameras(centre))]
    pixels, timings = atlas_renderer.render_atlas(grid.width, grid.height, views, items, lighting, background, pool)
    return pixels, timings, centre


def lookup(pixels, face, directions, centre=None):
    """Bilinear cube-map lookup of world directions (N, 3); returns (N, 3) radiance."""
    d = np.asarray(directions, dtype=np.float64)
    frames = face_frames()
    forward = frames[:, 2]
    k = np.argmax(d @ forward.T, axis=1)
    fr = frames[k]
    along = np.einsum("ij,ij->i", d, fr[:, 2])
    x = np.einsum("ij,ij->i", d, fr[:, 0]) / along
    y = np.einsum("ij,ij->i", d, fr[:, 1]) / along
    # Texel centres at (i + 0.5); clamp inside the face so no neighbour bleeds in.
    px = np.clip((x * 0.5 + 0.5) * face - 0.5, 0.0, face - 1.0)
    py = np.clip((y * 0.5 + 0.5) * face - 0.5, 0.0, face - 1.0)
    x0 = np.floor(px).astype(np.int64)
    y0 = np.floor(py).astype(np.int64)
    x1 = np.minimum(x0 + 1, face - 1)
    y1 = np.minimum(y0 + 1, face - 1)
    fx, fy = (px - x0)[:, None], (py - y0)[:, None]
    ox, oy = (k % 3) * face, (k // 3) * face
    rgb = pixels[..., :3]

    def at(yy, xx):
        return rgb[oy + yy, ox + xx].astype(np.float64)

    return (at(y0, x0) * (1 - fx) * (1 - fy) + at(y0, x1) * fx * (1 - fy)
            + at(y1, x0) * (1 - fx) * fy + at(y1, x1) * fx * fy)


def camera_rays(scene, camera, width, height, subsamples=2):
    """World rays of the scene camera through a subsamples^2 grid in every pixel.

    Returns origin (3,), directions (H, W, S*S, 3); row 0 is the bottom row.
    """
    m = np.array(camera.matrix_world.normalized())
    frame = [np.array(v) for v in camera.data.view_frame(scene=scene)]
    xs = [v[0] for v in frame]
    ys = [v[1] for v in frame]
    z = frame[0][2]
    offsets = (np.arange(subsamples) + 0.5) / subsamples
    u = (np.arange(width)[:, None] + offsets[None, :]).ravel() / width  # (W*S,)
    v = (np.arange(height)[:, None] + offsets[None, :]).ravel() / height
    lx = min(xs) + u * (max(xs) - min(xs))
    ly = min(ys) + v * (max(ys) - min(ys))
    local = np.empty((height * subsamples, width * subsamples, 3))
    local[..., 0] = lx[None, :]
    local[..., 1] = ly[:, None]
    local[..., 2] = z
    world = local @ m[:3, :3].T
    world /= np.linalg.norm(world, axis=2, keepdims=True)
    s = subsamples
    world = world.reshape(height, s, width, s, 3).transpose(0, 2, 1, 3, 4).reshape(height, width, s * s, 3)
    return m[:3, 3].copy(), world


class GlassSurface:
    """World triangles of the evaluated glass with their corner normals, for ray casts."""

    def __init__(self, glass, depsgraph):
        evaluated = glass.evaluated_get(depsgraph)
        mesh = evaluated.data
        m = np.array(evaluated.matrix_world)
        mesh.calc_loop_triangles()
        co = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", co)
        co = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
        count = len(mesh.loop_triangles)
        verts = np.empty(count * 3, dtype=np.int64)
        mesh.loop_triangles.foreach_get("vertices", verts)
        loops = np.empty(count * 3, dtype=np.int64)
        mesh.loop_triangles.foreach_get("loops", loops)
        normals = np.empty(len(mesh.loops) * 3, dtype=np.float32)
        mesh.corner_normals.foreach_get("vector", normals)
        normal_matrix = np.linalg.inv(m[:3, :3]).T
        normals = normals.reshape(-1, 3).astype(np.float64) @ normal_matrix.T
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        self.triangles = co[verts.reshape(-1, 3)]  # (T, 3, 3)
        self.normals = normals[loops.reshape(-1, 3)]  # (T, 3, 3)
        self.tree = BVHTree.FromPolygons(co.tolist(), verts.reshape(-1, 3).tolist(), all_triangles=True)

    def cast(self, origin, directions):
        """Hit points (N, 3), smooth normals (N, 3) and a hit flag (N,) for each ray."""
        o = Vector(origin)
        n = len(directions)
        points = np.zeros((n, 3))
        tri = np.full(n, -1, dtype=np.int64)
        ray_cast = self.tree.ray_cast
        for i, d in enumerate(directions.tolist()):
            loc, _normal, index, _dist = ray_cast(o, Vector(d))
            if index is not None:
                points[i] = loc
                tri[i] = index
        hit = tri >= 0
        normals = np.zeros((n, 3))
        if hit.any():
            t = self.triangles[tri[hit]]
            bary = _barycentric(points[hit], t)
            smooth = np.einsum("ij,ijk->ik", bary, self.normals[tri[hit]])
            normals[hit] = smooth / np.linalg.norm(smooth, axis=1, keepdims=True)
        return points, normals, hit


def _barycentric(p, tri):
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1, v2 = b - a, c - a, p - a
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    denom = np.where(np.abs(d00 * d11 - d01 * d01) > 1e-30, d00 * d11 - d01 * d01, 1e-30)
    v = (d11 * d20 - d01 * d21) / denom
    w = (d00 * d21 - d01 * d20) / denom
    return np.stack((1 - v - w, v, w), axis=1)


def reflect(directions, normals):
    return directions - 2.0 * np.einsum("ij,ij->i", directions, normals)[:, None] * normals


def reflection_image(scene, camera, glass, depsgraph, mask, pixels, face, fill, subsamples=2):
    """The cube map's picture of the glass: fill (H, W, 4) with lookups at the masked pixels.

    Each masked pixel averages subsamples^2 rays (a box filter over the pixel).
    """
    height, width = mask.shape
    origin, rays = camera_rays(scene, camera, width, height, subsamples)
    picked = rays[mask].reshape(-1, 3)
    surface = GlassSurface(glass, depsgraph)
    _points, normals, hit = surface.cast(origin, picked)
    colours = np.zeros((len(picked), 3))
    colours[hit] = lookup(pixels, face, reflect(picked[hit], normals[hit]))
    weights = hit.reshape(-1, subsamples * subsamples).astype(np.float64)
    summed = (colours.reshape(-1, subsamples * subsamples, 3) * weights[..., None]).sum(axis=1)
    counts = weights.sum(axis=1)
    out = np.array(fill, dtype=np.float32, copy=True)
    got = counts > 0
    values = np.zeros((len(counts), 3))
    values[got] = summed[got] / counts[got, None]
    rows = out[mask]
    rows[got, :3] = values[got]
    out[mask] = rows
    return out, float(1.0 - got.mean())
