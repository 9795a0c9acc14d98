"""The viewer's eye: a scripted orbit of the paper room, timed through the add-on's own view timer.

A person orbiting the 3D Viewport changes its view many times a second; the
viewport's draw handler records each view (scene/viewer.py observe) and the
view timer updates the glass at a steady rate, one update at a time, until
the view stops. Here the recorded views are given directly (the bpy module
has no viewport) and the timer is run as Blender's event loop runs it: each
call when the delay it returned has passed.

- settled: for each of `positions` views around the glass, the time from
  the view change to its atlas (the timer's first delay plus the update).
- moving: a continuous orbit, the view changing every 1/60 s for
  `orbit_seconds`: how many updates a second the glass gets.
Paper room, R = 80 cm, 40 facets, culling and level of detail on.
"""

import math
import time

import bpy
import mathutils
import numpy as np

from ..core.eye import ViewState
from ..scene import viewer
from ..scene.eye import set_viewer
from ..scene.runtime import RUNTIME
from . import cases

FACETS = 40
MOVE_INTERVAL = 1.0 / 60.0


def _view_state(scene, angle, height=1.3, distance=3.0, label="3D Viewport 1"):
    """A viewport looking at the glass from `angle` around it, with the scene camera's lens."""
    target = mathutils.Vector((0.0, 1.6, 1.2))
    eye = target + mathutils.Vector((math.sin(angle) * distance, -math.cos(angle) * distance, height - 1.2))
    rotation = (target - eye).to_track_quat("-Z", "Y")
    matrix = mathutils.Matrix.Translation(eye) @ rotation.to_matrix().to_4x4()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    r = scene.render
    window = np.array(scene.camera.evaluated_get(depsgraph).calc_matrix_camera(
        depsgraph, x=r.resolution_x, y=r.resolution_y))
    view = np.linalg.inv(np.array(matrix))
    return ViewState(tuple(map(tuple, view)), tuple(map(tuple, window)), r.resolution_x, r.resolution_y, True,
                     False, label)


def _run_timer_until(stop):
    """Call the view timer as Blender does (after each returned delay) until stop() or it stops itself."""
    delay = viewer.MIN_GAP_SECONDS  # start_watching's first interval
    while delay is not None and not stop():
        time.sleep(delay)
        delay = viewer._tick()
    return delay


def measure_orbit(mode):
    scene, built = cases.build_room(80.0, emission_only=False, segments=96, size=mode.size, full=False)
    facets = cases.facetize(built["glass"], FACETS, mode.texture, bare=False)
    scene.curved_glass.live = True
    positions = 36 if mode.name != "smoke" else 6
    orbit_seconds = 2.0 if mode.name != "smoke" else 0.3
    settled = []
    try:
        set_viewer(scene, _view_state(scene, math.radians(-70)))  # a first view, untimed: shaders, caches
        _run_timer_until(lambda: False)
        for index in range(positions):
            angle = math.radians(-60 + 120 * index / max(positions - 1, 1))
            changed = time.perf_counter()
            set_viewer(scene, _view_state(scene, angle))
            viewer._moved_at = changed
            _run_timer_until(lambda: False)
            settled.append((viewer.update_timings()[-1][2] - changed) * 1000.0)
        start = time.perf_counter()
        before = len(viewer.update_timings())

        def move_and_check():
            now = time.perf_counter() - start
            set_viewer(scene, _view_state(scene, math.radians(-60 + 60 * now)))  # 60 degrees a second
            viewer._moved_at = time.perf_counter()
            return now >= orbit_seconds

        viewer.start_watching()
        _run_timer_until(move_and_check)
        updates = len(viewer.update_timings()) - before
        moving = updates / (time.perf_counter() - start)
    finally:
        RUNTIME.viewers.clear()
        scene.curved_glass.live = False
    settled_ms = np.array(settled)
    return {"facets": facets, "positions": positions, "settled_ms": {
        "median": round(float(np.median(settled_ms)), 2), "max": round(float(settled_ms.max()), 2),
        "min": round(float(settled_ms.min()), 2)},
        "orbit_seconds": orbit_seconds, "updates_per_second_moving": round(moving, 2),
        "timer_period_ms": viewer.PERIOD_SECONDS * 1000.0,
        "targets": {"settled_ms_max": 150.0, "updates_per_second_min": 10.0}}


def summary_line(result):
    s = result["settled_ms"]
    return (f"{result['positions']} views, settled median {s['median']:.1f} ms, worst {s['max']:.1f} ms; "
            f"{result['updates_per_second_moving']:.1f} updates/s while orbiting")


def targets(result):
    """The issue's figures: settled within 150 ms of the last view change, >= 10 updates/s while orbiting."""
    if not result:
        return []
    limits = result["targets"]
    settled, moving = result["settled_ms"]["max"], result["updates_per_second_moving"]
    where = f"paper room R = 80 cm, {result['facets']} facets, {result['positions']} views"
    return [
        {"name": "viewer's eye: the glass settles <= 150 ms after the last view change (worst view)",
         "target": "<= 150 ms", "value": settled, "unit": "ms", "met": settled <= limits["settled_ms_max"],
         "note": f"{where}; median {result['settled_ms']['median']} ms"},
        {"name": "viewer's eye: >= 10 updates a second while orbiting", "target": ">= 10 /s", "value": moving,
         "unit": "/s", "met": moving >= limits["updates_per_second_min"],
         "note": f"{where}; the view changing every 1/60 s for {result['orbit_seconds']} s"},
    ]


def markdown(result):
    if not result:
        return []
    s = result["settled_ms"]
    return ["", "### Viewer's orbit", "",
            f"Paper room R = 80 cm, {result['facets']} facets, culling and level of detail on; the view timer's "
            f"period {result['timer_period_ms']:.0f} ms.", "",
            "| views | settled median (ms) | settled worst (ms) | updates/s while orbiting |",
            "|---|---|---|---|",
            f"| {result['positions']} | {s['median']} | {s['max']} | {result['updates_per_second_moving']} |"]
