"""The world's sky as reflections show it: an Environment Texture behind the Background node, read once.

A world whose Background colour is linked to an Environment Texture (an
HDRI, the usual sky of an architectural scene) is reflected as that texture,
through its Mapping node (its rotation turns the sky), times the Background's
strength. Anything else the world shows (a Sky Texture, a gradient, a Mix
of backgrounds) is baked by Cycles (scene/world_bake.py). The image's
pixels are read once per image (a reduced copy for the CPU's rays and the
light the sky gives), not at every update.
"""

import math

import mathutils
import numpy as np

from .. import compat
from ..core import sky as core_sky
from ..render.scene_batches import world_background_node
from . import world_bake

_reduced = {}  # image key -> reduced (h, w, 3) pixels


def _image_key(image):
    return (image.name_full, tuple(image.size), image.filepath_raw, image.source,
            image.packed_file.size if image.packed_file is not None else 0, image.is_dirty)


def _reduced_pixels(image):
    key = _image_key(image)
    pixels = _reduced.get(key)
    if pixels is None:
        width, height = image.size
        channels = image.channels
        if width * height == 0 or channels < 3:
            return None
        flat = np.empty(width * height * channels, dtype=np.float32)
        image.pixels.foreach_get(flat)
        pixels = core_sky.reduced(flat.reshape(height, width, channels))
        _reduced.clear()  # one sky at a time: an HDRI's copy is kept, not every one the user tried
        _reduced[key] = pixels
    return pixels


def _mapping_transform(vector_socket):
    """(4, 4) from a world direction to the texture's vector, or None where the vector is not the direction
    through at most one Mapping node."""
    transform = np.eye(4)
    if not vector_socket.is_linked:
        return transform
    node = vector_socket.links[0].from_node
    if node.type == "TEX_COORD":
        return transform if vector_socket.links[0].from_socket.name == "Generated" else None
    if node.type != "MAPPING" or any(node.inputs[n].is_linked for n in ("Location", "Rotation", "Scale")
                                     if n in node.inputs):
        return None
    if _mapping_transform(node.inputs["Vector"]) is None or not node.inputs["Vector"].is_linked:
        return None  # an unlinked Mapping vector is (0, 0, 0): no direction at all
    rotation = np.array(mathutils.Euler(node.inputs["Rotation"].default_value, "XYZ").to_matrix())
    scale = np.array(node.inputs["Scale"].default_value) if "Scale" in node.inputs else np.ones(3)
    location = np.array(node.inputs["Location"].default_value) if "Location" in node.inputs else np.zeros(3)
    kind = node.vector_type
    if kind in ("POINT", "VECTOR"):
        transform[:3, :3] = rotation @ np.diag(scale)
        transform[:3, 3] = location if kind == "POINT" else 0.0
    elif kind == "TEXTURE":
        if not np.all(scale):
            return None
        inverse = np.diag(1.0 / scale) @ rotation.T
        transform[:3, :3], transform[:3, 3] = inverse, -inverse @ location
    else:  # NORMAL
        if not np.all(scale):
            return None
        transform[:3, :3] = rotation @ np.diag(1.0 / scale)
    return transform


def _shown_node(world):
    """The node the world's output shows, or None where the output is not linked."""
    for node in world.node_tree.nodes:
        if node.type == "OUTPUT_WORLD" and node.inputs["Surface"].is_linked:
            return node.inputs["Surface"].links[0].from_node
    return None


def _environment(background):
    """(core.sky.Sky, "") for a Background showing an equirectangular image through at most one Mapping node
    at a constant strength, or (None, what the world shows, in words) where it must be baked."""
    node = background.inputs["Color"].links[0].from_node
    if node.type != "TEX_ENVIRONMENT" or background.inputs["Strength"].is_linked:
        return None, node.bl_label
    image = node.image
    transform = _mapping_transform(node.inputs["Vector"])
    if image is None or node.projection != "EQUIRECTANGULAR" or transform is None:
        return None, "Environment Texture"
    pixels = _reduced_pixels(image)
    if pixels is None:
        return None, "Environment Texture"
    strength = float(background.inputs["Strength"].default_value)
    if not math.isfinite(strength):
        strength = 0.0
    key = (_image_key(image), transform.tobytes(), strength, node.interpolation)
    return core_sky.Sky(image.name_full, transform, strength, pixels, key), ""


def read_sky(world, frame, wait=True):
    """(core.sky.Sky or None, note): what the world shows reflections, at frame.

    None where it is one colour (world_color's). An HDRI behind the
    Background, through at most one Mapping node, is drawn from its own
    image; anything else the output shows (a Sky Texture, a gradient, a Mix
    Shader, a Light Path trick) is baked (scene/world_bake.py), in the
    background where not wait (world_bake.baked_sky).
    """
    if world is None or not compat.uses_nodes(world):
        return None, ""
    background = world_background_node(world)
    if background is not None and not any(background.inputs[n].is_linked for n in ("Color", "Strength")):
        return None, ""
    if background is not None and background.inputs["Color"].is_linked:
        sky, what = _environment(background)
        if sky is not None:
            return sky, ""
    else:
        shown = _shown_node(world)
        if shown is None:
            return None, ""
        what = shown.bl_label if background is None else "Background strength"
    return world_bake.baked_sky(world, frame, what, wait)


def forget():
    """Drop the reduced copy and the bakes (a new file)."""
    _reduced.clear()
    world_bake.forget()
