"""How much Exact would gain if the texels no pane image can show were ray cast: an upper bound, for the next step.

Usage: python tools/exact_unseen_bound.py RADIUS_CM [FACETS [SAMPLES]] (defaults 16 facets, 256 samples).

Builds the bench's emission-only room (R = RADIUS_CM, 128 x 16 smooth glass), updates it with Exact
and renders it against Cycles' mirror. Then, in numpy (core.exact.search on the pane images the update
drew), it finds the glass texels whose shown point does not lie on their reflected ray (rays that pass
in front of an occluder the pane's camera sees: the window's sill), casts those rays with Blender's
scene.ray_cast, shades the hits as the bench's scenes are (Emission nodes only: colour or image
texture at its nearest texel), writes them into the glass's image and renders again. Prints both PSNRs.
It reaches into the update (scene.draw.facet_views, render.exact_pass.search_image) to keep what they
saw. Measured 2026-12-20: R = 80 cm, 16 facets, 1,465 of 90,112 texels: 32.97 -> 36.08 dB; R = 100 cm
31.89 -> 33.29; R = 200 cm unchanged (texel-limited). Exact now casts such rays itself (core.exact.search's
unseen, scene/exact_casts.cast_unseen), so its own score is close to this bound; the tool stays as a check
of the casts' shading against the scenes' emission. Ends with os._exit (bpy 4.2/4.5 hang at exit).
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import cgr  # noqa: E402

addon = cgr.import_addon()
import bpy  # noqa: E402
import numpy as np  # noqa: E402
from mathutils import Vector  # noqa: E402
from mathutils.interpolate import poly_3d_calc  # noqa: E402

addon.register()
from curved_glass_reflections import compat  # noqa: E402
from curved_glass_reflections.benchmark import cases, curvature, curvature_scenes, imaging  # noqa: E402
from curved_glass_reflections.core import exact  # noqa: E402
from curved_glass_reflections.render import exact_pass, gpu_context  # noqa: E402
from curved_glass_reflections.scene import draw as scene_draw  # noqa: E402
from curved_glass_reflections.scene import exact_image  # noqa: E402
from curved_glass_reflections.scene.update import update_glass  # noqa: E402

SRGB_MARK = "srgb"


def kept_by_the_update(scene, glass):
    """Update the glass once; returns what its Exact pass saw: planned views, pane images, rows, surface, eye."""
    seen = {}
    search_image, facet_views = exact_pass.search_image, scene_draw.facet_views

    def keep_search(atlas_pixels, rows, quads, surface, eye_location, background, pool):
        out = search_image(atlas_pixels, rows, quads, surface, eye_location, background, pool)
        height, width = atlas_pixels.shape[:2]
        size = width * height * 4
        seen.update(atlas=atlas_pixels.copy(), rows=np.asarray(rows).copy(), eye=np.array(eye_location),
                    pos=compat.buffer_to_array(surface[0].read(), size).reshape(height, width, 4).copy(),
                    nor=compat.buffer_to_array(surface[1].read(), size).reshape(height, width, 4).copy())
        return out

    def keep_views(*args, **kwargs):
        seen["planned"] = facet_views(*args, **kwargs)
        return seen["planned"]

    exact_image.exact_pass.search_image, scene_draw.facet_views = keep_search, keep_views
    try:
        scene.frame_set(1)
        update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
    finally:
        exact_image.exact_pass.search_image, scene_draw.facet_views = search_image, facet_views
    return seen


def unseen_texels(seen):
    """(points, directions, texel rows and columns) of the glass texels whose shown point is off their ray."""
    depth, eye = seen["atlas"][..., 3], seen["eye"]
    points, directions, texels = [], [], []
    steps = np.concatenate(([0.0], np.geomspace(1e-3, 50.0, 200)))
    for group, view in enumerate(seen["planned"].views):
        if view is None:
            continue
        t = view.tile
        ys, xs = (a.ravel() for a in np.mgrid[t.y:t.y + t.height, t.x:t.x + t.width])
        on_glass = seen["pos"][ys, xs, 3] > 0.5
        ys, xs = ys[on_glass], xs[on_glass]
        p = seen["pos"][ys, xs, :3].astype(np.float64)
        n = seen["nor"][ys, xs, :3].astype(np.float64)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        d = exact.reflect((eye - p) / np.linalg.norm(eye - p, axis=1, keepdims=True), n)
        row = seen["rows"][group]
        uv, hit, outside, _world, _unseen = exact.search(row, lambda q: exact.nearest(depth, q), p, d)
        # The ray's own depth where its image passes closest to the shown point, against the depth shown there.
        m = np.column_stack((row[0:3, :3], row[5, :3]))
        h = (p @ m[:, :3].T + m[:, 3])[:, None, :] + steps[None, :, None] * (d @ m[:, :3].T)[:, None, :]
        nearest_step = np.argmin(np.linalg.norm(h[..., :2] / h[..., 2:3] - uv[:, None, :], axis=2), axis=1)
        ray_depth = h[np.arange(len(p)), nearest_step, 2]
        stored = exact.nearest(depth, uv)
        off = hit & ~outside & (np.abs(ray_depth - stored) > 0.1 * stored)
        points.append(p[off])
        directions.append(d[off])
        texels.append(np.column_stack((ys[off], xs[off])))
    return np.concatenate(points), np.concatenate(directions), np.concatenate(texels)


class EmissionShading:
    """The colour a ray's hit shows in the bench's emission-only scenes: its Emission node's colour or image."""

    def __init__(self, scene, depsgraph):
        self.scene, self.depsgraph, self.images = scene, depsgraph, {}

    def image_colour(self, image, uv):
        pixels = self.images.get(image.name)
        if pixels is None:
            pixels = np.array(image.pixels[:], dtype=np.float32).reshape(image.size[1], image.size[0], image.channels)
            if image.colorspace_settings.name.lower().startswith(SRGB_MARK):
                c = pixels[..., :3]
                pixels[..., :3] = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
            self.images[image.name] = pixels
        height, width = pixels.shape[:2]
        x = int(np.clip((uv[0] % 1.0) * width, 0, width - 1))
        y = int(np.clip((uv[1] % 1.0) * height, 0, height - 1))
        return pixels[y, x, :3]

    def colour(self, origin, direction):
        found, location, _normal, face, obj, _matrix = self.scene.ray_cast(self.depsgraph, Vector(origin),
                                                                           Vector(direction))
        if not found:
            return np.array(self.scene.world.color[:3]) if self.scene.world else np.zeros(3)
        mesh = obj.evaluated_get(self.depsgraph).data
        polygon = mesh.polygons[face]
        material = obj.material_slots[polygon.material_index].material if obj.material_slots else None
        node = (next((n for n in material.node_tree.nodes if n.type == "EMISSION"), None)
                if material is not None and material.node_tree is not None else None)
        if node is None:
            return np.zeros(3)
        colour, strength = node.inputs[0], node.inputs[1].default_value
        if not (colour.is_linked and colour.links[0].from_node.type == "TEX_IMAGE"):
            return np.array(colour.default_value[:3]) * strength
        weights = poly_3d_calc([mesh.vertices[v].co for v in polygon.vertices], obj.matrix_world.inverted() @ location)
        layer = mesh.uv_layers.active.data
        uv = sum((np.array(layer[loop].uv) * w for loop, w in zip(polygon.loop_indices, weights)), np.zeros(2))
        return self.image_colour(colour.links[0].from_node.image, uv) * strength


gpu_context.ensure_gpu()
radius = float(sys.argv[1])
facets = int(sys.argv[2]) if len(sys.argv) > 2 else 16
samples = int(sys.argv[3]) if len(sys.argv) > 3 else 256
build = (lambda: curvature_scenes.room_case(radius, 128, 16, (320, 240)))  # noqa: E731
reference, mask, _seconds = curvature._reference(build, samples)
scene, glass = build()
cases.facetize(glass, facets, 256)
cases.set_update_options(scene, True)
glass.curved_glass.correction = "PIXEL"
seen = kept_by_the_update(scene, glass)
ours, _ = imaging.render_linear(scene, 64, seed=1)
print(f"R = {radius:g} cm, {facets} facets: Exact {imaging.compare(ours, reference, mask)['psnr_db']:.2f} dB",
      flush=True)
points, directions, texels = unseen_texels(seen)
print(f"{len(points)} of {int((seen['pos'][..., 3] > 0.5).sum())} glass texels show a point off their ray", flush=True)
glass.hide_viewport = glass.hide_render = True
shading = EmissionShading(scene, bpy.context.evaluated_depsgraph_get())
colours = np.array([shading.colour(p + d * 1e-4, d) for p, d in zip(points, directions)], dtype=np.float32)
glass.hide_viewport = glass.hide_render = False
image = glass.curved_glass.image
pixels = np.array(image.pixels[:], dtype=np.float32).reshape(image.size[1], image.size[0], 4)
pixels[texels[:, 0], texels[:, 1], :3] = colours
image.pixels.foreach_set(pixels.ravel())
image.update()
ours, _ = imaging.render_linear(scene, 64, seed=1)
print(f"with those texels ray cast: {imaging.compare(ours, reference, mask)['psnr_db']:.2f} dB", flush=True)
sys.stdout.flush()
os._exit(0)
