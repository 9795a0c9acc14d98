# SPDX-License-Identifier: GPL-3.0-or-later
"""What the real-Blender scripts share: an emissive material, and a step runner for the UI.

Each script runs alone inside Blender (``--python``), so it puts this folder
on ``sys.path`` first.
"""

import json
import subprocess
import traceback

import bpy


def emissive(name, colour):
    """A new material that only emits colour (RGB)."""
    material = bpy.data.materials.new(name)
    material.use_nodes = True
    nodes = material.node_tree.nodes
    nodes.clear()
    emission = nodes.new("ShaderNodeEmission")
    emission.inputs["Color"].default_value = (*colour, 1.0)
    output = nodes.new("ShaderNodeOutputMaterial")
    material.node_tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    return material


def run_steps(steps, results, results_path, png, tick_seconds, first_seconds=1.0):
    """Run steps, one per timer tick, so that the UI runs its event loop in between.

    A step None only waits a tick; a step returning False is not done and runs
    again next tick. The results are written after every step (should Blender
    die in the next), and at the end or after an error the screen is captured
    into png and Blender quits.
    """
    state = {"index": 0}

    def write():
        with open(results_path, "w") as f:
            json.dump(results, f, indent=2, default=str)

    def tick():
        func = steps[state["index"]]
        failed, stay = False, False
        if func is not None:
            try:
                stay = func() is False
                if not stay:
                    results["steps"].append(func.__name__)
                    write()
            except Exception:
                results["errors"].append(f"{func.__name__}: {traceback.format_exc()}")
                failed = True
        if not stay:
            state["index"] += 1
        if failed or state["index"] >= len(steps):
            write()
            subprocess.run(["import", "-window", "root", png], capture_output=True)
            bpy.app.timers.register(lambda: bpy.ops.wm.quit_blender() and None, first_interval=0.2)
            return None
        return tick_seconds

    bpy.app.timers.register(tick, first_interval=first_seconds)
