"""Helpers for tests that run inside Blender (the bpy module)."""



import bpy
import numpy as np


def fresh_file():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def scene_with_camera(location=(0.0, -3.0, 1.0)):
    """A new file whose camera stands at location (by default 3 m before the plane y = 0), looking along +y."""
    import math

    fresh_file()
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = location, (math.radians(90), 0.0, 0.0)
    scene.camera = cam
    return scene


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


def facetized_room(name="Glass", facets=8, resolution=32):
    """A new file with the emission-only paper room (R = 80 cm, 24 columns), its glass facetized; (scene, glass)."""
    from curved_glass_reflections import sample_scenes

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=80.0, emission_only=True, glass_segments=24)
    built["glass"].name = name
    select_only(built["glass"])
    assert bpy.ops.curved_glass.facetize(facets=facets, resolution=resolution) == {"FINISHED"}
    return bpy.context.scene, built["glass"]


def mirror_comparison(scene, glass, facets, resolution=512, correction=None, samples=16, **facetize_options):
    """Facetize glass (Fresnel off, no tint: the bare reflection) and render it against Cycles' perfect mirror
    on the same faces (samples: Cycles' samples for both); returns (PSNR over the glass, ours, reference, mask)."""
    select_only(glass)
    settings = glass.curved_glass
    settings.use_fresnel = False
    settings.tint = (0.0, 0.0, 0.0)
    if correction is not None:
        settings.correction = correction
    assert bpy.ops.curved_glass.facetize(facets=facets, resolution=resolution, **facetize_options) == {"FINISHED"}
    ours = render_linear(scene, samples)
    material = glass.material_slots[0].material
    set_materials(glass, mirror_material())
    reference = render_linear(scene, samples)
    set_materials(glass, material)
    mask = glass_mask(scene, glass)
    assert mask.sum() > 2000, "the glass must cover a good part of the view"
    return psnr(ours, reference, mask), ours, reference, mask


def gradient_sky_image(name="Test Sky", width=256, height=128):
    """A smooth, packed equirectangular sky no two directions of which share a colour."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    uu, vv = np.meshgrid(u, v)
    pixels = np.stack([0.2 + 0.6 * (0.5 + 0.5 * np.sin(2 * np.pi * uu)), 0.1 + 0.8 * vv,
                       0.3 + 0.5 * (0.5 + 0.5 * np.cos(2 * np.pi * uu)), np.ones_like(uu)], axis=-1)
    image = bpy.data.images.new(name, width, height, float_buffer=True)
    image.pixels.foreach_set(pixels.astype(np.float32).ravel())
    image.pack()
    return image
