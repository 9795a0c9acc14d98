"""Cycles render time with the Exact material against the UV material (Flat Panes), by search length.

Usage: [S=64] python tools/exact_render_cost.py (CGR_LINK: a folder with a link named
curved_glass_reflections to this checkout). Convex panel of 128 x 16 smooth columns, 16 facets, 320 x 240,
best of two renders each. Ends with os._exit (bpy 4.2/4.5 hang at exit).
"""
import os, sys, time
sys.path.insert(0, os.environ.get("CGR_LINK", "/tmp/cgr/link"))
import bpy, numpy as np
import curved_glass_reflections as cgr
cgr.register()
from curved_glass_reflections.benchmark import cases, imaging, curvature
from curved_glass_reflections.scene import update as scene_update
from curved_glass_reflections.core import exact
try:
    scene, glass = curvature.build_convex_panel(128, 16, (320, 240))
    cases.facetize(glass, 16, 256)
    S = int(os.environ.get("S", 64))
    def timed():
        best = 1e9
        for _ in range(2):
            _, s = imaging.render_linear(scene, S, seed=7); best = min(best, s)
        return best
    glass.curved_glass.correction = "NONE"; scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
    base = timed(); print("NONE %.2f s" % base, flush=True)
    for lin, sec in ((8, 4), (4, 2), (0, 0)):
        exact.LINEAR_STEPS, exact.SECANT_STEPS = lin, sec
        for g in list(bpy.data.node_groups):
            if g.name.startswith("CGR Exact"): bpy.data.node_groups.remove(g)
        mat = glass.curved_glass.material
        n = mat.node_tree.nodes.get("CGR Exact")
        if n: mat.node_tree.nodes.remove(n)
        glass.curved_glass.correction = "PIXEL"; scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
        t = timed(); print("PIXEL %d/%d %.2f s (%.2fx)" % (lin, sec, t, t / base), flush=True)
except Exception:
    import traceback; traceback.print_exc()
sys.stdout.flush(); os._exit(0)
