"""Helpers for tests that run inside Blender (the bpy module)."""

import os
import pathlib
import tempfile

import numpy as np

import bpy


def fresh_file():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def select_only(*objects):
    for obj in bpy.context.view_layer.objects:
        obj.select_set(False)
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0] if objects else None


def image_pixels(image):
    width, height = image.size
    out = np.empty(width * height * 4, dtype=np.float32)
    image.pixels.foreach_get(out)
    return out.reshape(height, width, 4)


def render_linear(scene, samples=16, engine="CYCLES"):
    """Render the scene and return linear RGBA float pixels (H, W, 4)."""
    scene.render.engine = engine
    if engine == "CYCLES":
        scene.cycles.device = "CPU"
        scene.cycles.samples = samples
        scene.cycles.use_denoising = False
        scene.cycles.use_adaptive_sampling = False
        scene.cycles.blur_glossy = 0.0
        scene.cycles.max_bounces = 4
        scene.cycles.seed = 1
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    folder = tempfile.mkdtemp(prefix="cgr-render-")
    path = os.path.join(folder, "frame.exr")
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True, scene=scene.name)
    image = bpy.data.images.load(path)
    try:
        return image_pixels(image).copy()
    finally:
        bpy.data.images.remove(image)
        pathlib.Path(path).unlink(missing_ok=True)


def to_display(linear):
    """Linear to sRGB-encoded values in [0, 1], as a viewer would see them."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def psnr(a, b, mask):
    """PSNR in dB over the masked pixels, on display-encoded RGB."""
    diff = to_display(a[..., :3])[mask] - to_display(b[..., :3])[mask]
    mse = float(np.mean(diff * diff))
    return float("inf") if mse == 0 else 10.0 * np.log10(1.0 / mse)


def emission_material(name, color=(1, 1, 1), strength=1.0):
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    emit = nodes.new("ShaderNodeEmission")
    emit.inputs["Color"].default_value = (*color, 1.0)
    emit.inputs["Strength"].default_value = strength
    mat.node_tree.links.new(emit.outputs[0], out.inputs[0])
    return mat


def mirror_material(name="Perfect Mirror"):
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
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
    """Pixels fully covered by the glass: render it alone in white on black."""
    hidden = [o for o in scene.objects if o is not glass and not o.hide_render]
    saved = [slot.material for slot in glass.material_slots]
    world = scene.world
    try:
        for o in hidden:
            o.hide_render = True
        scene.world = None
        set_materials(glass, emission_material("Mask"))
        mask = render_linear(scene, samples=samples)[..., 0]
    finally:
        for o in hidden:
            o.hide_render = False
        for slot, mat in zip(glass.material_slots, saved):
            slot.material = mat
        scene.world = world
    return erode(mask > 0.999, 2)


def erode(mask, pixels):
    """Drop pixels within `pixels` of the mask's edge, where the pixel filter mixes in neighbours."""
    out = mask.copy()
    for dy in range(-pixels, pixels + 1):
        for dx in range(-pixels, pixels + 1):
            out &= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    return out


def mesh_object(name, positions, faces, collection=None, material=None):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(map(float, p)) for p in positions], [], [tuple(map(int, f)) for f in faces])
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    (collection or bpy.context.scene.collection).objects.link(obj)
    if material is not None:
        mesh.materials.append(material)
    return obj
