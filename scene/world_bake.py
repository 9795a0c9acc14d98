"""A world the panes cannot draw node by node, baked by Cycles into an equirectangular sky, once per change.

An architect's exterior is mostly lit by a Sky Texture, and glass reflects
it. Its models (Nishita, Hosek-Wilkie, Blender 5's scattering models)
differ per Blender version, and users mix skies, gradients and Light Path
tricks freely, so the world is not rebuilt here: the same Blender renders
it (scene/world_bake_worker.py, in a process of its own, so that a render
in progress or the user's scene is never touched), and the result is drawn
as an HDRI is (core.sky.Sky). A bake is kept per state of the world's
nodes: a still sky is baked once; an animated one at each frame it changes.
"""

import os
import subprocess
import sys
import tempfile
import time
from collections import OrderedDict

import bpy
import numpy as np

from ..core import sky as core_sky

WORKER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "world_bake_worker.py")
BAKE_WIDTH = 1024  # 0.35 degrees a texel: finer than a pane texel sees the sky at 256 texels a pane
BAKE_SAMPLES = 4  # a sky is smooth: the samples only anti-alias the sun's disc
TIMEOUT_S = 120.0
KEEP = 4  # bakes kept: a sky flipped between a few states (undo, a keyed change) is not baked again

_bakes = OrderedDict()  # world key -> (Sky or None, note)
_NODE_BASE = None


def _node_base():
    global _NODE_BASE
    if _NODE_BASE is None:
        _NODE_BASE = {p.identifier for p in bpy.types.Node.bl_rna.properties}
    return _NODE_BASE


def _value(value):
    """A hashable stand-in for an RNA value: numbers and strings as they are, arrays as tuples, IDs by state."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, bpy.types.Image):
        return ("image", value.name_full, value.filepath_raw, tuple(value.size), value.is_dirty, value.source)
    if isinstance(value, bpy.types.ID):
        return ("id", value.name_full)
    try:
        return tuple(_value(v) for v in value)
    except TypeError:
        return type(value).__name__  # a struct (a node's texture mapping): its identity does not matter


def _tree_key(tree, seen):
    """The state of a node tree and the groups it uses: every node's settings, inputs and links."""
    if tree is None or tree.name_full in seen:
        return None
    seen.add(tree.name_full)
    base = _node_base()
    nodes = []
    for node in tree.nodes:
        settings = tuple((p.identifier, _value(getattr(node, p.identifier, None)))
                         for p in node.bl_rna.properties if p.identifier not in base and p.type != "COLLECTION")
        inputs = tuple((s.identifier, s.is_linked, _value(getattr(s, "default_value", None))) for s in node.inputs)
        group = _tree_key(node.node_tree, seen) if node.type == "GROUP" else None
        nodes.append((node.name, node.bl_idname, node.mute, settings, inputs, group))
    links = tuple((link.from_node.name, link.from_socket.identifier, link.to_node.name, link.to_socket.identifier,
                   link.is_muted) for link in tree.links)
    return tuple(nodes), links


def _animated(world):
    holders = [world, world.node_tree]
    return any(h is not None and h.animation_data is not None
               and (h.animation_data.action is not None or len(h.animation_data.drivers)) for h in holders)


def world_key(world, frame):
    """What the bake of world depends on (frame only where the world or its nodes are animated)."""
    return (world.name_full, bpy.app.version, _tree_key(world.node_tree, set()),
            float(frame) if _animated(world) else None)


def _command(arguments):
    """The bake's command line: this Blender's binary, or under the bpy module (no binary) its Python."""
    if bpy.app.binary_path:
        return [bpy.app.binary_path, "-b", "--factory-startup", "--python-exit-code", "1", "--python", WORKER,
                "--", *arguments]
    return [sys.executable, WORKER, "--", *arguments]


def _last_line(text):
    lines = [line for line in text.splitlines() if line.strip()]
    tagged = [line.split("CGR_BAKE_ERROR:", 1)[1].strip() for line in lines if "CGR_BAKE_ERROR:" in line]
    return (tagged or lines or ["no output"])[-1][:200]


def bake(world, frame, width=BAKE_WIDTH, samples=BAKE_SAMPLES):
    """(height, width, 4) float32 pixels of world as a mirror's rays see it, bottom row first.

    Raises RuntimeError with the worker's last line when the bake fails.
    """
    height = width // 2
    with tempfile.TemporaryDirectory(prefix="cgr_world_") as folder:
        source = os.path.join(folder, "world.blend")
        target = os.path.join(folder, "world.npy")
        bpy.data.libraries.write(source, {world}, path_remap="ABSOLUTE", compress=False)
        try:
            done = subprocess.run(_command([source, world.name, repr(float(frame)), target, str(width),
                                            str(height), str(samples)]),
                                  capture_output=True, text=True, timeout=TIMEOUT_S, stdin=subprocess.DEVNULL)
        except (OSError, subprocess.TimeoutExpired) as error:
            raise RuntimeError(str(error).splitlines()[0][:200]) from error
        if done.returncode != 0 or not os.path.exists(target):
            raise RuntimeError(_last_line(done.stderr + "\n" + done.stdout))
        pixels = np.load(target)
    if pixels.shape != (height, width, 4):
        raise RuntimeError(f"the bake wrote {pixels.shape}, not ({height}, {width}, 4)")
    return np.nan_to_num(pixels, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)


def baked_sky(world, frame, what):
    """(core.sky.Sky or None, note): world baked (what: the node the world shows, in words), or why not."""
    key = world_key(world, frame)
    if key in _bakes:
        _bakes.move_to_end(key)
        return _bakes[key]
    started = time.perf_counter()
    try:
        texels = bake(world, frame)
    except RuntimeError as error:
        result = (None, f"The world's {what} could not be baked for reflections ({error}): reflected as the "
                        f"Background's own colour")
    else:
        seconds = time.perf_counter() - started
        transform = np.eye(4)
        sky = core_sky.Sky(None, transform, 1.0, core_sky.reduced(texels), ("baked",) + key, texels)
        result = (sky, f"The world's {what} is reflected from a {texels.shape[1]} x {texels.shape[0]} bake by "
                       f"Cycles, made again when the world changes ({seconds:.1f} s)")
    _bakes[key] = result
    while len(_bakes) > KEEP:
        _bakes.popitem(last=False)
    return result


def forget():
    """Drop the bakes (a new file)."""
    _bakes.clear()
