"""Helpers for tests that run inside Blender (the bpy module)."""



import bpy


def fresh_file():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def select_only(*objects):
    for obj in bpy.context.view_layer.objects:
        obj.select_set(False)
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0] if objects else None


# The renders, materials, mask and metric are the benchmark's own, so the tests
# and the bench measure accuracy the same way.
from curved_glass_reflections.benchmark.imaging import (  # noqa: E402,F401
    emission_material,
    erode,
    glass_mask,
    image_pixels,
    mirror_material,
    psnr,
    set_materials,
    to_display,
)
from curved_glass_reflections.benchmark import imaging as _imaging  # noqa: E402


def render_linear(scene, samples=16, engine="CYCLES"):
    """Render the scene and return linear RGBA float pixels (H, W, 4)."""
    return _imaging.render_linear(scene, samples, engine)[0]


def mesh_object(name, positions, faces, collection=None, material=None):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(map(float, p)) for p in positions], [], [tuple(map(int, f)) for f in faces])
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    (collection or bpy.context.scene.collection).objects.link(obj)
    if material is not None:
        mesh.materials.append(material)
    return obj
