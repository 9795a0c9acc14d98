"""Drawing the final view on the GPU: the room, then the glass with a reflection texture.

This is the paper's "drawing" row: the frame the viewer sees, drawn once the
reflection images exist. The room is drawn with the add-on's surface shader;
the glass with a small shader that either samples the facet atlas through the
ReflectionUV map (this method) or looks up the cube map by the reflection
vector of the interpolated normal (environment mapping).

A drawing is timed from the first command to a one-pixel readback, which waits
for the GPU to finish without the cost of reading the whole frame.
"""

import time

import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

from .. import compat
from ..core.matrices import to_matrix
from ..core.projection import VirtualCamera
from ..render import atlas_renderer, scene_batches, shaders
from ..render.gpu_context import ensure_gpu
from ..scene.glass_objects import facet_camera_names
from ..scene.mesh_io import UV_MAP
from ..scene.runtime import RUNTIME

VERTEX = """
void main()
{
  world_pos = pos;
  world_nor = nor;
  tex_uv = uv;
  gl_Position = view_projection * vec4(pos, 1.0);
}
"""

FRAGMENT = """
void main()
{
  vec3 c;
  if (params.x < 0.5) {
    c = texture(image, tex_uv).rgb;
  }
  else {
    vec3 d = normalize(world_pos - eye.xyz);
    vec3 n = normalize(world_nor);
    vec3 r = reflect(d, n);
    vec3 a = abs(r);
    int k;
    vec3 f;
    vec3 u;
    if (a.x >= a.y && a.x >= a.z) {
      k = r.x > 0.0 ? 0 : 1;
      f = vec3(sign(r.x), 0.0, 0.0);
      u = vec3(0.0, 0.0, 1.0);
    }
    else if (a.y >= a.z) {
      k = r.y > 0.0 ? 2 : 3;
      f = vec3(0.0, sign(r.y), 0.0);
      u = vec3(0.0, 0.0, 1.0);
    }
    else {
      k = r.z > 0.0 ? 4 : 5;
      f = vec3(0.0, 0.0, sign(r.z));
      u = vec3(0.0, 1.0, 0.0);
    }
    vec3 right = cross(f, u);
    float along = dot(r, f);
    vec2 xy = vec2(dot(r, right), dot(r, u)) / along;
    float face = params.y;
    vec2 px = clamp((xy * 0.5 + 0.5) * face, vec2(0.5), vec2(face - 0.5));
    vec2 origin = vec2(float(k % 3), float(k / 3)) * face;
    c = texture(image, (origin + px) / params.zw).rgb;
  }
  frag_color = vec4(c, 1.0);
}
"""

_shader = None


def glass_shader():
    """(shader, compile milliseconds); compiled once per session."""
    global _shader
    if _shader is not None:
        return _shader, 0.0
    start = time.perf_counter()
    info = shaders.mesh_shader_info("cgr_bench_glass_interface", VERTEX, FRAGMENT)
    info.push_constant("MAT4", "view_projection")
    info.push_constant("VEC4", "eye")
    info.push_constant("VEC4", "params")
    info.sampler(0, "FLOAT_2D", "image")
    _shader = gpu.shader.create_from_info(info)
    return _shader, (time.perf_counter() - start) * 1000.0


def view_camera(scene, camera):
    """The scene camera as a VirtualCamera, for the scene's render aspect."""
    m = np.array(camera.matrix_world.normalized())
    frame = [np.array(v) for v in camera.data.view_frame(scene=scene)]
    depth = -frame[0][2]
    xs = [v[0] / depth for v in frame]
    ys = [v[1] / depth for v in frame]
    data = camera.data
    return VirtualCamera(m, min(xs), max(xs), min(ys), max(ys), data.clip_start, data.clip_end,
                         np.array((0.0, 0.0, 0.0, 1.0)), "VIEW")


def glass_batch(glass, depsgraph, shader):
    """World-space triangles of the glass with corner normals and ReflectionUV."""
    evaluated = glass.evaluated_get(depsgraph)
    mesh = evaluated.data
    m = np.array(evaluated.matrix_world)
    mesh.calc_loop_triangles()
    count = len(mesh.loop_triangles)
    verts = np.empty(count * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", verts)
    loops = np.empty(count * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("loops", loops)
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    normals = compat.corner_normals(mesh).reshape(-1, 3).astype(np.float64) @ np.linalg.inv(m[:3, :3])
    layer = glass.data.uv_layers.get(UV_MAP)
    uv = np.zeros((len(mesh.loops), 2), dtype=np.float32)
    if layer is not None and len(layer.data) == len(mesh.loops):
        flat = np.empty(len(mesh.loops) * 2, dtype=np.float32)
        layer.data.foreach_get("uv", flat)
        uv = flat.reshape(-1, 2)
    return batch_for_shader(shader, "TRIS", {
        "pos": co[verts].astype(np.float32),
        "nor": normals[loops].astype(np.float32),
        "uv": uv[loops],
    })


def texture_from_pixels(pixels):
    height, width = pixels.shape[:2]
    data = gpu.types.Buffer("FLOAT", width * height * 4, np.ascontiguousarray(pixels, dtype=np.float32).ravel())
    return gpu.types.GPUTexture((width, height), format="RGBA32F", data=data)


class ViewDrawer:
    """Draws the scene camera's view of one glass at a resolution, again and again."""

    def __init__(self, scene, glass, depsgraph, width, height):
        ensure_gpu()
        self.width, self.height = int(width), int(height)
        self.shader, self.compile_ms = glass_shader()
        cache, _pool = RUNTIME.caches()
        surface = shaders.surface_shader()
        skip = {glass.name} | facet_camera_names(scene)
        self.items = scene_batches.collect_draw_items(depsgraph, cache, surface, skip, {})
        self.lighting = scene_batches.scene_lighting(scene, depsgraph)
        self.background = scene_batches.world_color(scene)
        self.camera = view_camera(scene, scene.camera)
        self.view_projection = self.camera.projection_matrix() @ self.camera.view_matrix()
        self.batch = glass_batch(glass, depsgraph, self.shader)
        self.offscreen = gpu.types.GPUOffScreen(self.width, self.height, format="RGBA32F")

    def free(self):
        self.offscreen.free()

    def draw(self, texture, mode, face=0, atlas_size=(1, 1), read=False):
        """One frame: mode 0 samples `texture` by UV, mode 1 as a cube map of `face` px.

        Returns (milliseconds, pixels or None); pixels (H, W, 4) rows bottom up.
        """
        surface = shaders.surface_shader()
        textures = atlas_renderer.ImageTextures()
        start = time.perf_counter()
        pixels = None
        with self.offscreen.bind():
            fb = gpu.state.active_framebuffer_get()
            fb.clear(color=(*self.background[:3], 1.0), depth=1.0)
            gpu.state.viewport_set(0, 0, self.width, self.height)
            gpu.state.depth_test_set("LESS_EQUAL")
            gpu.state.depth_mask_set(True)
            gpu.state.face_culling_set("NONE")
            surface.bind()
            block = atlas_renderer.scene_block(self.view_projection, self.camera.clip_plane, self.lighting,
                                               self.camera.location)
            surface.uniform_block("scene", block)
            atlas_renderer.draw_items(surface, self.items, textures)
            shader = self.shader
            shader.bind()
            shader.uniform_float("view_projection", to_matrix(self.view_projection))
            shader.uniform_float("eye", (*self.camera.location, 1.0))
            shader.uniform_float("params", (float(mode), float(face), float(atlas_size[0]), float(atlas_size[1])))
            shader.uniform_sampler("image", texture)
            self.batch.draw(shader)
            fb.read_color(0, 0, 1, 1, 4, 0, "FLOAT")
            elapsed = (time.perf_counter() - start) * 1000.0
            if read:
                buffer = fb.read_color(0, 0, self.width, self.height, 4, 0, "FLOAT")
                pixels = compat.buffer_to_array(buffer, self.width * self.height * 4).reshape(
                    self.height, self.width, 4).copy()
            gpu.state.depth_test_set("NONE")
            gpu.state.depth_mask_set(False)
        return elapsed, pixels

    def time_draws(self, texture, mode, face=0, atlas_size=(1, 1), repeats=5):
        """Median-ready list of draw times after one warm-up draw."""
        self.draw(texture, mode, face, atlas_size)
        return [self.draw(texture, mode, face, atlas_size)[0] for _ in range(repeats)]
