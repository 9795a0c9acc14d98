"""Renders a world as a mirror reflects it, into an equirectangular image: run in a Blender process of its own.

scene/world_bake.py starts this file, never imports it: with the Blender
binary (``blender -b --factory-startup --python world_bake_worker.py -- ARGS``)
or, under the bpy module, with its Python (``python world_bake_worker.py -- ARGS``).
ARGS: the .blend holding the world, the world's name, the frame (a float),
the .npy to write, the width, the height and the samples.

The world is loaded into an empty scene and rendered by Cycles with an
equirectangular panoramic camera, turned so that each pixel's direction is
the one Blender's Environment Texture maps to it. Camera rays see the world
as camera rays do; a reflection is a glossy ray, so every Light Path node's
outputs are replaced by what a mirror's ray reads (a world that shows the
camera a backdrop and reflections an HDRI, a common trick, is baked as
reflections see it). The image is written as float32 (height, width, 4),
bottom row first, linear as Cycles renders it.
"""

import math
import os
import sys
import tempfile

import bpy
import numpy as np

# What a perfect mirror's ray reads at a Light Path node: a glossy, singular reflection, one bounce deep.
MIRROR_RAY = {
    "Is Camera Ray": 0.0, "Is Shadow Ray": 0.0, "Is Diffuse Ray": 0.0, "Is Glossy Ray": 1.0,
    "Is Singular Ray": 1.0, "Is Reflection Ray": 1.0, "Is Transmission Ray": 0.0, "Is Volume Scatter Ray": 0.0,
    "Ray Length": 1.0e10, "Ray Depth": 1.0, "Diffuse Depth": 0.0, "Glossy Depth": 1.0,
    "Transparent Depth": 0.0, "Transmission Depth": 0.0,
}

# A sun (as core.sky.split_sun finds one): the brightest texel, this many times the sky's median; its
# texels within SUN_BORDER are rendered again at SUN_SAMPLES.
SUN_CONTRAST = 50.0
SUN_BORDER = 8
SUN_SAMPLES = 64

# The camera's turn that makes the panorama's pixel (u, v) the Environment Texture's (u, v) for its direction.
PANORAMA_ROTATION = (math.pi / 2.0, 0.0, -math.pi / 2.0)


def as_mirror_ray(tree, done):
    """Replace each Light Path node's used outputs in tree (and the groups it uses) by MIRROR_RAY's values."""
    if tree is None or tree.name_full in done:
        return
    done.add(tree.name_full)
    for node in list(tree.nodes):
        if node.type == "GROUP":
            as_mirror_ray(node.node_tree, done)
        if node.type != "LIGHT_PATH":
            continue
        for output in node.outputs:
            if not output.is_linked:
                continue
            value = tree.nodes.new("ShaderNodeValue")
            value.outputs[0].default_value = MIRROR_RAY.get(output.name, 0.0)
            # A muted link reads as no link at all, as Cycles reads it: left as it is.
            for to_socket in [link.to_socket for link in output.links if not link.is_muted]:
                tree.links.new(value.outputs[0], to_socket)  # replaces the input's link


def set_up(scene, world, frame, width, height, samples):
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj)
    scene.world = world
    whole = math.floor(frame)
    scene.frame_set(int(whole), subframe=frame - whole)
    render = scene.render
    render.engine = "CYCLES"
    render.resolution_x, render.resolution_y, render.resolution_percentage = width, height, 100
    render.use_border = False
    render.film_transparent = False
    cycles = scene.cycles
    cycles.device = "CPU"
    cycles.samples = samples
    cycles.use_adaptive_sampling = False
    cycles.use_denoising = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    settings = render.image_settings
    settings.file_format = "OPEN_EXR"
    settings.color_depth = "32"
    camera = bpy.data.cameras.new("Panorama")
    camera.type = "PANO"
    camera.panorama_type = "EQUIRECTANGULAR"
    obj = bpy.data.objects.new("Panorama", camera)
    obj.rotation_euler = PANORAMA_ROTATION
    scene.collection.objects.link(obj)
    scene.camera = obj


def rendered(scene, path):
    """Render scene to the EXR at path; its pixels (height, width, 4), bottom row first."""
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(path)
    width, height = image.size
    pixels = np.empty(width * height * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    return pixels.reshape(height, width, 4)


def sharpened_sun(scene, pixels, folder):
    """pixels with the sun's few texels rendered again at SUN_SAMPLES, where the sky has a sun.

    A sky model's sun covers a few texels: the bake's samples land on it a dozen times, and its light came
    out a third short at 4 samples (within 1 % from 16 on). The rest of the sky is smooth.
    """
    luminance = pixels[..., :3] @ np.array((0.2126, 0.7152, 0.0722), dtype=np.float32)
    y, x = np.unravel_index(int(np.argmax(luminance)), luminance.shape)
    if not luminance[y, x] > SUN_CONTRAST * max(float(np.median(luminance)), 1e-6):
        return pixels
    height, width = luminance.shape
    render = scene.render
    x0, x1 = max(x - SUN_BORDER, 0), min(x + SUN_BORDER + 1, width)
    y0, y1 = max(y - SUN_BORDER, 0), min(y + SUN_BORDER + 1, height)
    render.use_border, render.use_crop_to_border = True, False
    render.border_min_x, render.border_max_x = x0 / width, x1 / width
    render.border_min_y, render.border_max_y = y0 / height, y1 / height
    scene.cycles.samples = SUN_SAMPLES
    sun = rendered(scene, os.path.join(folder, "sun.exr"))
    # Inside the border's whole texels only: Cycles rounds its edges to texels.
    pixels[y0 + 1:y1 - 1, x0 + 1:x1 - 1] = sun[y0 + 1:y1 - 1, x0 + 1:x1 - 1]
    return pixels


def main(argv):
    source, name, frame, target, width, height, samples = argv
    width, height, samples = int(width), int(height), int(samples)
    with bpy.data.libraries.load(source, link=False) as (_source, loaded):
        loaded.worlds = [name]
    world = loaded.worlds[0]
    if world is None:
        raise SystemExit(f"no world '{name}' in {source}")
    world.use_fake_user = True
    as_mirror_ray(world.node_tree, set())
    scene = bpy.context.scene
    set_up(scene, world, float(frame), width, height, samples)
    folder = os.path.dirname(target) or tempfile.gettempdir()
    pixels = sharpened_sun(scene, rendered(scene, os.path.join(folder, "world.exr")), folder)
    np.save(target, pixels)


if __name__ == "__main__":
    code = 0
    try:
        main(sys.argv[sys.argv.index("--") + 1:])
    except BaseException as error:  # one line for the caller's note
        print(f"CGR_BAKE_ERROR: {error}", file=sys.stderr)
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # bpy 4.2 and 4.5 can hang at interpreter exit
