"""Renders, the glass mask, image metrics and PNG output for the benchmark.

Everything is linear scene radiance until it is compared: PSNR and SSIM are
taken on display-encoded values (sRGB transfer, clipped to [0, 1]), the way a
viewer sees the frame.
"""

import os
import shutil
import tempfile
import time

import bpy
import numpy as np

from .. import compat


# Renders -------------------------------------------------------------------


def image_pixels(image):
    width, height = image.size
    out = np.empty(width * height * 4, dtype=np.float32)
    image.pixels.foreach_get(out)
    return out.reshape(height, width, 4)


def render_linear(scene, samples=16, engine="CYCLES", seed=1):
    """Render the scene; returns (linear RGBA (H, W, 4) float32, seconds).

    Rows run bottom to top, as in every Blender image. The time is the
    render call alone (the EXR it writes to a temporary folder included).
    Renders with the same seed share their pixel-filter samples; a reference
    meant to be independent of another render uses another seed.
    """
    scene.render.engine = engine
    if engine == "CYCLES":
        scene.cycles.device = "CPU"
        scene.cycles.samples = int(samples)
        scene.cycles.use_denoising = False
        scene.cycles.use_adaptive_sampling = False
        scene.cycles.blur_glossy = 0.0
        scene.cycles.max_bounces = 4
        scene.cycles.seed = int(seed)
    else:
        scene.eevee.taa_render_samples = int(samples)
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    folder = tempfile.mkdtemp(prefix="cgr-bench-")
    path = os.path.join(folder, "frame.exr")
    scene.render.filepath = path
    try:
        start = time.perf_counter()
        bpy.ops.render.render(write_still=True, scene=scene.name)
        seconds = time.perf_counter() - start
        image = bpy.data.images.load(path)
        try:
            return image_pixels(image).copy(), seconds
        finally:
            bpy.data.images.remove(image)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _node_material(name):
    mat = bpy.data.materials.new(name)
    compat.enable_nodes(mat)
    mat.node_tree.nodes.clear()
    return mat


def emission_material(name, color=(1.0, 1.0, 1.0), strength=1.0):
    mat = _node_material(name)
    nodes = mat.node_tree.nodes
    out = nodes.new("ShaderNodeOutputMaterial")
    emit = nodes.new("ShaderNodeEmission")
    emit.inputs["Color"].default_value = (*color, 1.0)
    emit.inputs["Strength"].default_value = strength
    mat.node_tree.links.new(emit.outputs[0], out.inputs[0])
    return mat


def mirror_material(name="Bench Perfect Mirror"):
    """A perfect mirror: white Glossy BSDF, roughness 0, nothing transmitted."""
    mat = _node_material(name)
    nodes = mat.node_tree.nodes
    out = nodes.new("ShaderNodeOutputMaterial")
    glossy = nodes.new("ShaderNodeBsdfGlossy")
    glossy.inputs["Color"].default_value = (1, 1, 1, 1)
    glossy.inputs["Roughness"].default_value = 0.0
    mat.node_tree.links.new(glossy.outputs[0], out.inputs[0])
    return mat


def set_materials(obj, mat):
    for slot in obj.material_slots:
        slot.material = mat


def glass_mask(scene, glass, samples=4):
    """Pixels fully covered by the glass: it alone, white on black, eroded by 2 px."""
    others = [o for o in scene.objects if o is not glass and not o.hide_render]
    saved = [slot.material for slot in glass.material_slots]
    world = scene.world
    white = emission_material("Bench Mask")
    try:
        for o in others:
            o.hide_render = True
        scene.world = None
        set_materials(glass, white)
        pixels, _ = render_linear(scene, samples=samples)
    finally:
        for o in others:
            o.hide_render = False
        for slot, mat in zip(glass.material_slots, saved):
            slot.material = mat
        scene.world = world
        bpy.data.materials.remove(white)
    return erode(pixels[..., 0] > 0.999, 2)


def erode(mask, pixels):
    out = mask.copy()
    for dy in range(-pixels, pixels + 1):
        for dx in range(-pixels, pixels + 1):
            out &= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    return out


# Metrics -------------------------------------------------------------------


def to_display(linear):
    """Linear to sRGB-encoded values in [0, 1]."""
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def psnr(a, b, mask):
    """PSNR in dB over the masked pixels, on display-encoded RGB (peak 1)."""
    diff = to_display(a[..., :3])[mask] - to_display(b[..., :3])[mask]
    if diff.size == 0:
        raise ValueError("the mask selects no pixels")
    mse = float(np.mean(diff * diff))
    return float("inf") if mse == 0 else 10.0 * float(np.log10(1.0 / mse))


def luminance(linear):
    """Rec.709 luma of the display-encoded image, (H, W)."""
    d = to_display(linear[..., :3])
    return d @ np.array((0.2126, 0.7152, 0.0722))


def _gaussian_filter(image, sigma=1.5, radius=5):
    """Separable Gaussian blur, edges replicated."""
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    w = np.exp(-0.5 * (x / sigma) ** 2)
    w /= w.sum()
    padded = np.pad(image, radius, mode="edge")
    rows = sum(w[i] * padded[:, i : i + image.shape[1]] for i in range(len(w)))
    return sum(w[i] * rows[i : i + image.shape[0], :] for i in range(len(w)))


def ssim(a, b, mask, sigma=1.5):
    """Mean SSIM (Wang et al. 2004) over the masked pixels, on luminance.

    Gaussian window sigma 1.5 (11 x 11), K1 = 0.01, K2 = 0.03, peak 1.
    The window is evaluated over the whole frame; the map is averaged over
    the mask, so pixels next to the glass edge see a little of the room.
    """
    x, y = luminance(a), luminance(b)
    c1, c2 = 0.01**2, 0.03**2
    mu_x, mu_y = _gaussian_filter(x, sigma), _gaussian_filter(y, sigma)
    sxx = _gaussian_filter(x * x, sigma) - mu_x * mu_x
    syy = _gaussian_filter(y * y, sigma) - mu_y * mu_y
    sxy = _gaussian_filter(x * y, sigma) - mu_x * mu_y
    value = ((2 * mu_x * mu_y + c1) * (2 * sxy + c2)) / ((mu_x**2 + mu_y**2 + c1) * (sxx + syy + c2))
    picked = value[mask]
    if picked.size == 0:
        raise ValueError("the mask selects no pixels")
    return float(np.mean(picked))


def compare(image, reference, mask):
    return {"psnr_db": round(psnr(image, reference, mask), 3), "ssim": round(ssim(image, reference, mask), 5),
            "pixels": int(mask.sum())}


# PNG output ----------------------------------------------------------------


def save_png(rgba, path):
    """Save display-ready RGBA values in [0, 1] (rows top to bottom) as an 8-bit PNG."""
    rgba = np.clip(np.asarray(rgba, dtype=np.float32), 0.0, 1.0)
    height, width = rgba.shape[:2]
    name = "CGR Bench PNG"
    image = bpy.data.images.new(name, width, height, alpha=True, float_buffer=False)
    try:
        image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1]).ravel())
        image.filepath_raw = path
        image.file_format = "PNG"
        image.save()
    finally:
        bpy.data.images.remove(image)
    return path


def display_rgba(linear):
    """Linear radiance (rows bottom to top) to display RGBA (rows top to bottom)."""
    out = np.ones(linear.shape[:2] + (4,), dtype=np.float32)
    out[..., :3] = to_display(linear[..., :3])
    return out[::-1]


def difference_rgba(image, reference, mask, gain=4.0):
    """|display(image) - display(reference)| x gain, grey outside the mask."""
    diff = np.abs(to_display(image[..., :3]) - to_display(reference[..., :3])).mean(axis=2) * gain
    out = np.ones(image.shape[:2] + (4,), dtype=np.float32)
    heat = np.clip(diff, 0.0, 1.0)
    out[..., 0] = heat
    out[..., 1] = heat * heat
    out[..., 2] = 0.0
    out[~mask, :3] = 0.15
    return out[::-1]
