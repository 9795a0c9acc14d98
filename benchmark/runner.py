"""The order in which the benchmark runs, and what each section records.

Sections run one after the other in one process; a section that fails is
recorded under "errors" and the others still run. All medians and ratios
come from this one run.
"""

import datetime
import json
import math
import os
import platform
import time
import traceback

import bpy
import numpy as np

from ..render import gpu_context, shaders
from ..scene.runtime import RUNTIME
from . import (accuracy_methods, cases, config, curvature, curvature_report, features, features_report, imaging, orbit,
               report, results_markdown, table3, validation, viewdraw)
from .summaries import radius_json, radius_key

SCHEMA = "cgr-bench/1"


def _cpu_model():
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _usable_cores():
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count()


class Bench:
    def __init__(self, mode, out):
        self.mode = mode
        self.out = out
        self.started = time.perf_counter()
        self.results = {
            "schema": SCHEMA,
            "mode": mode.name,
            "header": {},
            "settings": {},
            "setup": {},
            "table2": [],
            "table3": {},
            "accuracy": {},
            "scaling": {"facets": [], "polygons": [], "resolution": []},
            "features": {},
            "targets": [],
            "files": [],
            "errors": [],
        }
        self._smooth_refs = {}
        self._faceted_refs = {}
        self._faceted_acc = {}
        self._smooth_acc = {}
        self.images = {}

    # Helpers ---------------------------------------------------------------

    def log(self, message):
        print(f"bench: [{time.perf_counter() - self.started:7.1f} s] {message}", flush=True)

    def section(self, name, function):
        start = time.perf_counter()
        self.log(f"{name} ...")
        try:
            function()
        except Exception as error:  # keep the other sections
            self.results["errors"].append({"section": name, "error": f"{type(error).__name__}: {error}",
                                           "traceback": traceback.format_exc()})
            self.log(f"{name} FAILED: {type(error).__name__}: {error}")
        self.results.setdefault("section_seconds", {})[name] = round(time.perf_counter() - start, 2)

    # Header and setup ------------------------------------------------------

    def header(self):
        start = time.perf_counter()
        was_ready = gpu_context._ready
        gpu_context.ensure_gpu()
        gpu_init_ms = (time.perf_counter() - start) * 1000.0
        import gpu

        backend = gpu.platform.backend_type_get() if hasattr(gpu.platform, "backend_type_get") else None
        self.results["header"] = {
            "gpu": {"renderer": gpu.platform.renderer_get(), "vendor": gpu.platform.vendor_get(),
                    "version": gpu.platform.version_get(), "backend": backend},
            "cpu_model": _cpu_model(),
            "cpu_cores": os.cpu_count(),
            "cpu_cores_usable": _usable_cores(),
            "blender_version": bpy.app.version_string,
            "bpy_module": bool(getattr(bpy.app, "background", True)),
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "os": platform.platform(),
        }
        compiled_here = not shaders.surface_shader_built()
        start = time.perf_counter()
        for cycles_filtering in (False, True):  # the viewport's and a Cycles render's
            shaders.surface_shader(cycles_filtering)
        surface_ms = (time.perf_counter() - start) * 1000.0
        _shader, glass_ms = viewdraw.glass_shader()
        self.results["setup"] = {
            "gpu_init_ms": round(gpu_init_ms, 3) if not was_ready else None,
            "surface_shader_compile_ms": round(surface_ms, 3) if compiled_here else None,
            "bench_glass_shader_compile_ms": round(glass_ms, 3) if glass_ms else None,
            "note": "Shader compilation and GPU start are measured once here and never enter a timed "
                    "update; null means it had already happened in this process.",
        }
        m = self.mode
        self.results["settings"] = {
            "render_px": list(m.size), "hd_px": list(m.hd_size), "texture_resolution": m.texture,
            "timed_frames": m.frames, "warmup_frames": m.warmup, "projection": "WINDOW",
            "aa_samples": m.aa_samples, "reference_samples": m.reference_samples,
            "sweep_samples": list(m.sweep), "smooth_glass_segments": m.smooth_segments,
            "timing_glass_segments": 96, "cube_subsamples": m.cube_subsamples,
            "eevee": m.eevee,
        }

    # References ------------------------------------------------------------

    def smooth_reference(self, radius):
        """Cycles' perfect mirror on the smooth curved glass: (image, mask, info), cached."""
        key = radius_key(radius)
        if key not in self._smooth_refs:
            m = self.mode
            scene, built = cases.build_room(radius, emission_only=True, segments=m.smooth_segments,
                                            size=m.size, smooth=True)
            glass = built["glass"]
            mirror = imaging.mirror_material()
            image, seconds = cases.with_material(
                glass, mirror, lambda: imaging.render_linear(scene, m.reference_samples, seed=7))
            mask = imaging.glass_mask(scene, glass)
            info = {"engine": "CYCLES", "samples": m.reference_samples, "seed": 7, "seconds": round(seconds, 3),
                    "glass_segments": m.smooth_segments, "shading": "smooth", "px": list(m.size)}
            self._smooth_refs[key] = (image, mask, info)
        return self._smooth_refs[key]

    def faceted_reference(self, radius, segments, samples=None, seed=1):
        """Cycles' perfect mirror on glass of `segments` planar columns: (image, mask, info), cached."""
        m = self.mode
        samples = samples or m.aa_samples
        key = (radius_key(radius), segments, samples, seed)
        if key not in self._faceted_refs:
            scene, built = cases.build_room(radius, emission_only=True, segments=segments, size=m.size)
            glass = built["glass"]
            mirror = imaging.mirror_material()
            image, seconds = cases.with_material(glass, mirror,
                                                 lambda: imaging.render_linear(scene, samples, seed=seed))
            mask = imaging.glass_mask(scene, glass)
            info = {"engine": "CYCLES", "samples": samples, "seed": seed, "seconds": round(seconds, 3),
                    "glass_segments": segments, "shading": "flat", "px": list(m.size)}
            self._faceted_refs[key] = (image, mask, info)
        return self._faceted_refs[key]

    def faceted_accuracy(self, radius, facets, resolution=None):
        """Ours on glass of exactly `facets` planar columns against the mirror on the same glass.

        Both renders use seed 1, so they share their pixel-filter samples and the
        difference is the method's alone.
        """
        m = self.mode
        resolution = resolution or m.texture
        key = (radius_key(radius), facets) + ((resolution,) if resolution != m.texture else ())
        if key not in self._faceted_acc:
            ref, mask, info = self.faceted_reference(radius, facets)
            scene, built = cases.build_room(radius, emission_only=True, segments=facets, size=m.size)
            count = cases.facetize(built["glass"], facets, resolution)
            ours, seconds = imaging.render_linear(scene, m.aa_samples, seed=1)
            result = imaging.compare(ours, ref, mask)
            result.update({"facets": count, "texture_resolution": resolution, "ours_samples": m.aa_samples,
                           "reference": info})
            self._faceted_acc[key] = result
        return self._faceted_acc[key]

    def smooth_accuracy(self, radius, facets):
        """Ours on the smooth curved glass (facetized into `facets`, 0 automatic) against its mirror."""
        key = (radius_key(radius), facets)
        if key not in self._smooth_acc:
            m = self.mode
            ref, mask, info = self.smooth_reference(radius)
            scene, built = cases.build_room(radius, emission_only=True, segments=m.smooth_segments,
                                            size=m.size, smooth=True)
            count = cases.facetize(built["glass"], facets, m.texture)
            ours, seconds = imaging.render_linear(scene, m.aa_samples, seed=1)
            result = imaging.compare(ours, ref, mask)
            result.update({"facets": count, "ours_samples": m.aa_samples, "reference": info})
            self._smooth_acc[key] = result
            self.images[("smooth", key)] = ours
        return self._smooth_acc[key]

    # Table 2 ---------------------------------------------------------------

    def table2(self):
        m = self.mode
        paper = {(radius_key(r), f): (ms, fps) for r, f, ms, fps in config.PAPER_TABLE2}
        for radius, facets in m.table2:
            scene, built = cases.build_room(radius, emission_only=False, segments=96, size=m.size)
            glass = built["glass"]
            polygons = cases.scene_polygons(scene)
            count = cases.facetize(glass, facets, m.texture, bare=False)
            timing = cases.time_updates(scene, glass, m.frames, m.warmup)
            # The same frames with the add-on's defaults: only changed, visible panes are redrawn.
            cases.set_update_options(scene, full=False)
            RUNTIME.previous.clear()
            timing_default = cases.time_updates(scene, glass, m.frames, m.warmup)
            figure = paper.get((radius_key(radius), facets))
            entry = {
                "id": f"R{radius_key(radius)}_F{facets or 'auto'}",
                "params": {"radius_cm": radius_json(radius), "facets_requested": facets, "facets": count,
                           "glass_segments": 96, "texture_resolution": m.texture, "projection": "WINDOW",
                           "scene_polygons": polygons, "lit": True},
                "timings": timing,
                "timings_default": timing_default,
                "paper": ({"facets": facets, "ms_per_frame": figure[0], "fps": figure[1]} if figure else None),
                "ratio_paper_over_ours": (round(figure[0] / timing["update_ms"]["median"], 2) if figure else None),
            }
            self.log(f"  R={radius_key(radius)} facets={count}: {timing['update_ms']['median']:.1f} ms/update")
            accuracy_facets = count if facets == 0 else facets
            faceted = dict(self.faceted_accuracy(radius, accuracy_facets))
            if facets == 0:
                faceted["note"] = (f"glass of {accuracy_facets} planar columns, the count automatic mode chose "
                                   "for the timed glass")
            if radius is None or math.isinf(radius):
                smooth = dict(faceted)
                smooth["note"] = "flat glass: the smooth and the faceted glass are the same plane"
            else:
                smooth = self.smooth_accuracy(radius, facets)
            entry["accuracy"] = {"faceted": faceted, "smooth": smooth}
            self.log(f"    PSNR faceted {faceted['psnr_db']:.2f} dB, smooth {smooth['psnr_db']:.2f} dB")
            self.results["table2"].append(entry)

    # Table 3 ---------------------------------------------------------------

    # Accuracy: cube maps, Cycles, EEVEE --------------------------------------

    def table2_entry(self, radius, facets):
        for entry in self.results["table2"]:
            p = entry["params"]
            if radius_key(radius) == radius_key(p["radius_cm"]) and p["facets_requested"] == facets:
                return entry
        return None

    def paper_case(self):
        """(radius, facets) of the case the accuracy section studies: R = 80 cm at the paper's 40 facets."""
        cases_ = [c for c in self.mode.table2 if c[1]]
        fixed = [c for c in cases_ if c[0] == 80.0]
        return fixed[-1] if fixed else cases_[-1]

    # Scaling -----------------------------------------------------------------

    def scaling_facets(self):
        m = self.mode
        for facets in m.scaling_facets:
            scene, built = cases.build_room(80.0, emission_only=False, segments=m.smooth_segments, size=m.size)
            count = cases.facetize(built["glass"], facets, m.texture, bare=False)
            timing = cases.time_updates(scene, built["glass"], m.frames, m.warmup)
            polygons = cases.scene_polygons(scene)
            entry = {"params": {"radius_cm": 80.0, "facets": count, "glass_segments": m.smooth_segments,
                                "texture_resolution": m.texture, "scene_polygons": polygons},
                     "timings": timing,
                     "paper_ms": round(config.PAPER_FIT["ours_ms_per_facet_frame"] * count, 1),
                     "accuracy": {"faceted": self.faceted_accuracy(80.0, facets),
                                  "smooth": self.smooth_accuracy(80.0, facets)}}
            self.results["scaling"]["facets"].append(entry)
            self.log(f"  {count} facets: {timing['update_ms']['median']:.1f} ms, "
                     f"{entry['accuracy']['faceted']['psnr_db']:.1f} / {entry['accuracy']['smooth']['psnr_db']:.1f} dB")

    def _paper_facets(self):
        return self.paper_case()[1]

    def scaling_polygons(self):
        m = self.mode
        facets = self._paper_facets()
        for target in m.scaling_polygons:
            scene, built = cases.build_room(80.0, emission_only=False, segments=96, size=m.size)
            polygons = cases.add_clutter(scene, target)
            count = cases.facetize(built["glass"], facets, m.texture, bare=False)
            timing = cases.time_updates(scene, built["glass"], m.frames, m.warmup)
            self.results["scaling"]["polygons"].append(
                {"params": {"radius_cm": 80.0, "facets": count, "target_polygons": target,
                            "scene_polygons": polygons, "texture_resolution": m.texture},
                 "timings": timing})
            self.log(f"  {polygons} polygons: {timing['update_ms']['median']:.1f} ms")

    def scaling_resolution(self):
        m = self.mode
        facets = self._paper_facets()
        for resolution in m.scaling_resolution:
            scene, built = cases.build_room(80.0, emission_only=False, segments=96, size=m.size)
            count = cases.facetize(built["glass"], facets, resolution, bare=False)
            timing = cases.time_updates(scene, built["glass"], m.frames, m.warmup)
            polygons = cases.scene_polygons(scene)
            accuracy = self.faceted_accuracy(80.0, facets, resolution)  # in a fresh file of its own
            self.results["scaling"]["resolution"].append(
                {"params": {"radius_cm": 80.0, "facets": count, "texture_resolution": resolution,
                            "scene_polygons": polygons},
                 "timings": timing, "accuracy": {"faceted": accuracy}})
            self.log(f"  texture {resolution}: {timing['update_ms']['median']:.1f} ms, {accuracy['psnr_db']:.2f} dB")

    # Scaling features (issue 6) ---------------------------------------------

    FEATURES = ("coplanar_wall", "street_culling", "bake", "dirty_tracking")

    def feature(self, name):
        """One of benchmark/features.py's measurements, into results["features"][name]."""
        result = getattr(features, f"measure_{name}")(self.mode)
        self.results["features"][name] = result
        self.log(f"  {name}: {features_report.summary_line(name, result)}")

    def orbit(self):
        """The viewer's eye (issue 14): settled and moving update rates over a scripted orbit."""
        result = orbit.measure_orbit(self.mode)
        self.results["orbit"] = result
        self.log(f"  orbit: {orbit.summary_line(result)}")

    def pareto(self):
        """Ours at every facet count of the facet scaling, added to the accuracy methods."""
        methods = self.results["accuracy"].get("methods")
        if methods is None:
            return
        draw = next((x["drawing_ms"]["median"] for x in methods if x["method"] == "ours"), 0.0)
        for entry in self.results["scaling"]["facets"]:
            methods.append({"method": "ours_scaling", "facets": entry["params"]["facets"],
                            "time_ms": round(entry["timings"]["update_ms"]["median"] + draw, 3),
                            "psnr_db": entry["accuracy"]["smooth"]["psnr_db"],
                            "ssim": entry["accuracy"]["smooth"]["ssim"],
                            "time_note": "median update (glass of 256 columns, lit) + GPU drawing"})

    # Outputs -----------------------------------------------------------------

    def outputs(self):
        files = []
        files += report.write_plots(self.results, self.out)
        files += curvature_report.write_plot(self.results, self.out)
        strip = report.write_strip(self, self.out)
        if strip:
            files.append(strip)
        self.results["files"] = [os.path.basename(f) for f in files] + ["results.json", "results.md"]

    def run(self):
        self.section("header", self.header)
        self.section("table2", self.table2)
        self.section("table3", lambda: table3.run_section(self))
        self.section("scaling_facets", self.scaling_facets)
        self.section("accuracy", lambda: accuracy_methods.run_section(self))
        self.section("pareto", self.pareto)
        self.section("scaling_polygons", self.scaling_polygons)
        self.section("scaling_resolution", self.scaling_resolution)
        for name in self.FEATURES:
            self.section(f"features_{name}", lambda name=name: self.feature(name))
        self.section("curvature", lambda: curvature.run_section(self))
        self.section("orbit", self.orbit)
        self.section("targets", lambda: self.results.__setitem__("targets", report.targets(self.results)))
        self.section("outputs", self.outputs)
        self.results["wall_seconds"] = round(time.perf_counter() - self.started, 2)
        self.results["peak_rss_bytes"] = cases.peak_rss_bytes()
        clean = validation.sanitise(self.results)
        problems = validation.validate(clean)
        clean["validation_problems"] = problems
        with open(os.path.join(self.out, "results.json"), "w", encoding="utf-8") as handle:
            json.dump(clean, handle, indent=1, allow_nan=False)
        markdown = results_markdown.markdown(clean)
        with open(os.path.join(self.out, "results.md"), "w", encoding="utf-8") as handle:
            handle.write(markdown)
        print(markdown, flush=True)
        self.log(f"wrote {self.out}/results.json and results.md in {clean['wall_seconds']:.1f} s")
        return 0 if not clean["errors"] and not problems else 1


def run(quick=False, out="bench", smoke=False):
    mode = config.mode_for(quick, smoke)
    os.makedirs(out, exist_ok=True)
    return Bench(mode, out).run()
