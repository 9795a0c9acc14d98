"""The benchmark: its smoke mode end to end, its checks, metrics, cube-map lookup and plotter."""

import copy
import json
import math
import os
import time

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")


@pytest.fixture(scope="module")
def smoke(addon, tmp_path_factory):
    from curved_glass_reflections.bench_runner import run_bench
    from curved_glass_reflections.render.gpu_context import gpu_available

    if not gpu_available():
        pytest.skip("the benchmark draws with the gpu module")
    out = tmp_path_factory.mktemp("bench-smoke")
    start = time.perf_counter()
    code = run_bench(quick=True, smoke=True, out=str(out))
    seconds = time.perf_counter() - start
    with open(out / "results.json", encoding="utf-8") as handle:
        results = json.load(handle)
    return code, results, out, seconds


def test_smoke_runs_every_section_quickly(smoke):
    code, results, _out, seconds = smoke
    assert results["errors"] == [], results["errors"]
    assert results["validation_problems"] == []
    assert code == 0
    assert results["mode"] == "smoke"
    assert seconds < 60, f"the smoke benchmark took {seconds:.0f} s"
    assert set(results["section_seconds"]) >= {"table2", "table3", "accuracy", "scaling_facets",
                                               "scaling_polygons", "scaling_resolution", "outputs"}


def test_smoke_results_are_sane(smoke):
    from curved_glass_reflections.benchmark import validation

    _code, results, _out, _s = smoke
    assert validation.validate(results) == []
    header = results["header"]
    assert header["gpu"]["renderer"] and header["cpu_cores"] >= 1 and header["blender_version"]
    rows = results["table2"]
    assert [r["params"]["facets_requested"] for r in rows] == [1, 8, 0]
    for row in rows:
        t = row["timings"]
        assert 0 < t["update_ms"]["min"] <= t["update_ms"]["median"] <= t["update_ms"]["max"] < 60_000
        parts = sum(t[k]["median"] for k in ("draw_ms", "readback_ms", "upload_ms"))
        assert parts <= t["update_ms"]["max"] * 1.01
        assert t["facets_rendered_per_frame"] == t["groups"], "a full update redraws every camera"
        assert t["texture_bytes"] == t["atlas_px"][0] * t["atlas_px"][1] * 16
        for kind in ("faceted", "smooth"):
            assert 10.0 < row["accuracy"][kind]["psnr_db"] < 80.0
            assert 0.0 < row["accuracy"][kind]["ssim"] <= 1.0
    flat = rows[0]
    assert flat["paper"]["ms_per_frame"] == 134.0
    assert flat["ratio_paper_over_ours"] == pytest.approx(134.0 / flat["timings"]["update_ms"]["median"], rel=0.02)
    # Automatic mode chose a count of its own.
    assert rows[2]["params"]["facets"] >= 2
    # More facets follow the curved glass better.
    curve = results["scaling"]["facets"]
    assert curve[-1]["accuracy"]["smooth"]["psnr_db"] > curve[0]["accuracy"]["smooth"]["psnr_db"]
    t3 = results["table3"]
    assert t3["ours"]["generation_ms"]["median"] > 0 and t3["cubemap"]["generation_ms"]["median"] > 0
    sweep = results["accuracy"]["cycles_sweep"]["smooth"]
    assert [r["samples"] for r in sweep["rows"]] == [1, 4]
    # More samples converge on the reference.
    assert sweep["rows"][1]["psnr_db"] > sweep["rows"][0]["psnr_db"]
    # Exact on the same smooth glass, against the same Cycles renders: closer to the mirror than the flat panes.
    exact = results["accuracy"]["cycles_sweep"]["smooth_exact"]
    assert exact["rows"] == sweep["rows"] and exact["ours_update_ms"] > 0
    assert exact["ours_psnr_db"] > sweep["ours_psnr_db"]
    # Exact's own points join the Pareto front, and the cube-map comparison weighs them.
    points = [m for m in results["accuracy"]["methods"] if m["method"] == "ours_exact"]
    assert [(p["facets"], p["texture_px"]) for p in points] == [(2, 32), (1, 16)]
    assert all(p["time_ms"] > p["update_ms"] > 0 for p in points)
    flat_one = next(m for m in results["accuracy"]["methods"] if m["method"] == "ours_scaling" and m["facets"] == 1)
    assert points[0]["psnr_db"] > flat_one["psnr_db"]
    # So do Follow Curve's: a curvature setting the add-on offers at its own cost.
    follow = [m for m in results["accuracy"]["methods"] if m["method"] == "ours_follow"]
    assert [p["facets"] for p in follow] == [2] and all(p["time_ms"] > p["update_ms"] > 0 for p in follow)
    assert points[0]["psnr_db"] > follow[0]["psnr_db"]
    assert results["targets"] and all(t["met"] in (True, False, None) for t in results["targets"])
    # Every curvature scene also as one row of quads: the same surface, so Exact scores as it does with many rows.
    for case in results["curvature"]["cases"]:
        one_row, rows_entry = case["one_row"], case["facets"][0]
        assert one_row["rows"] == 1 and one_row["facets"] == rows_entry["facets"]
        assert 10.0 < one_row["corrected"]["accuracy"]["psnr_db"] < 80.0
        assert abs(one_row["exact"]["accuracy"]["psnr_db"] - rows_entry["exact"]["accuracy"]["psnr_db"]) < 1.5
        # The render's own noise: Cycles' mirror at ours' samples against the reference.
        assert 10.0 < case["noise_floor_db"] < 100.0
        # What Exact's material costs a render: interleaved renders of each, timed.
        cost = case["render_cost"]
        assert len(cost["flat_seconds"]) == len(cost["exact_seconds"]) >= 3
        assert cost["ratio"] == pytest.approx(np.median(cost["exact_seconds"]) / np.median(cost["flat_seconds"]),
                                              rel=0.01)
        # Where each update goes: Exact's search under Exact alone, and objects drawn into the panes under both.
        for entry in (e for e in case["facets"] if "exact" in e):
            exact_parts, flat_parts = entry["exact"]["update_parts"], entry["flat"]["update_parts"]
            assert exact_parts["search_ms"] > 0 and flat_parts["search_ms"] == 0
            assert exact_parts["draw_calls"] >= 1 and flat_parts["draw_calls"] >= 1
            assert 0 < exact_parts["panes_ms"] < entry["exact"]["update_ms_median"] * 1.5
            # Timed in two rounds, the second in the other order: each mode keeps its lower median.
            for mode in (entry["exact"], entry["flat"]):
                for name, rounds in (("update_ms_median", "update_ms_rounds"),
                                     ("update_ms_defaults", "update_ms_defaults_rounds")):
                    assert len(mode[rounds]) == 2 and all(v > 0 for v in mode[rounds])
                    assert mode[name] == min(mode[rounds])
            assert entry["exact_update_ratio"] == pytest.approx(
                entry["exact"]["update_ms_median"] / entry["flat"]["update_ms_median"], abs=2e-3)
    update_target = next(t for t in results["targets"] if t["name"].startswith("Exact update <= 1.3x Flat Panes ("))
    assert "objects drawn" in update_target["note"] and "the search" in update_target["note"]
    render_target = next(t for t in results["targets"] if t["name"].startswith("Cycles render with Exact"))
    assert render_target["value"] == max(c["render_cost"]["ratio"] for c in results["curvature"]["cases"])


def test_smoke_writes_its_files(smoke):
    _code, results, out, _s = smoke
    for name in ("results.json", "results.md", "time_vs_facets.png", "psnr_vs_facets.png", "pareto.png",
                 "scaling_polygons.png", "scaling_resolution.png", "strip.png"):
        path = out / name
        assert path.is_file() and path.stat().st_size > 100, name
        assert name in results["files"]
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (out / "results.md").read_text(encoding="utf-8")
    assert "## Table 2" in text and "## Table 3" in text and "## Targets" in text
    assert "2,287" not in text  # the smoke cases are not the paper's 20-facet one
    assert "### One row of quads" in text


def test_smoke_measures_the_scaling_features(smoke):
    """Issue 6's figures: coplanar wall, street culling, bake sizes, dirty tracking; the same shape in every mode."""
    _code, results, out, _s = smoke
    assert {f"features_{name}" for name in ("coplanar_wall", "street_culling", "bake", "dirty_tracking")} <= set(
        results["section_seconds"])
    f = results["features"]
    wall = f["coplanar_wall"]
    for layout in ("objects", "one_object"):
        rows = wall[layout]
        assert [r["panels"] for r in rows] == [1, 10]
        assert rows[0]["ratio_to_one_panel"] == 1.0 and rows[0]["ratio_of_minimums"] == 1.0
        for r in rows:
            t = r["timings"]
            assert t["groups"] == 1 and t["facets_rendered_per_frame"] == 1, "one camera for the whole wall"
            assert r["objects"] == (1 if layout == "one_object" else r["panels"])
            assert t["facets"] == (1 if layout == "one_object" else r["panels"])
            assert r["ratio_to_one_panel"] == pytest.approx(t["update_ms"]["median"]
                                                            / rows[0]["timings"]["update_ms"]["median"], rel=0.01)
            assert 0 < r["planning_ms"] < t["update_ms"]["max"]
    views = {v["viewpoint"]: v for v in f["street_culling"]["viewpoints"]}
    assert set(views) == {"far pavement", "along the street"}
    for v in views.values():
        assert v["facets"] == 16 and 1 <= v["groups"] <= 16
        assert set(v["culled_facets_by_reason"]) <= {"back-facing", "off-screen", "sub-pixel", "degenerate"}
        assert v["culled_facets"] == sum(v["culled_facets_by_reason"].values())
        assert v["timings_culling_off"]["facets_rendered_per_frame"] == v["groups"]
        assert v["timings_culling_on"]["facets_rendered_per_frame"] == v["visible_groups"]
    # Glass is two-sided: the far side of the convex wall, facing away, still reflects (seen through it).
    assert all(v["culled_facets_by_reason"].get("back-facing", 0) == 0 for v in views.values())
    baked = f["bake"]
    for key in ("png", "exr"):
        assert baked[key]["files"] == 2 and baked[key]["bytes_per_frame"] > 0 and baked[key]["seconds_per_frame"] > 0
    assert baked["exr"]["bytes_per_frame"] > baked["png"]["bytes_per_frame"], "float EXR against 8-bit PNG"
    dirty = f["dirty_tracking"]
    groups = dirty["timings_full"]["groups"]
    assert dirty["rendered_per_frame_full"] == [groups] * len(dirty["rendered_per_frame_full"])
    assert all(n < groups for n in dirty["rendered_per_frame_dirty"]), "only the apple's cameras are redrawn"
    assert dirty["max_atlas_difference"] == 0.0
    names = [t["name"] for t in results["targets"]]
    assert any("curtain wall of 10 panels (separate objects)" in n for n in names)
    assert any("redrawing only changes" in n for n in names)
    wall_target = next(t for t in results["targets"] if "separate objects" in t["name"])
    assert wall_target["met"] is None, "the smoke wall has 10 panels: the 1,000-panel target is not decided"
    text = (out / "results.md").read_text(encoding="utf-8")
    for heading in ("### Coplanar sharing", "### Culling", "### Bake", "### Dirty tracking", "### Viewer's orbit"):
        assert heading in text
    orbit = results["orbit"]
    assert orbit["positions"] == 6 and 0 < orbit["settled_ms"]["min"] <= orbit["settled_ms"]["median"]
    assert orbit["settled_ms"]["median"] <= orbit["settled_ms"]["max"] and orbit["updates_per_second_moving"] > 0
    assert any(t["name"].startswith("viewer's eye") for t in results["targets"])


def test_validation_can_fail(smoke):
    from curved_glass_reflections.benchmark import validation

    _code, results, _out, _s = smoke
    bad = copy.deepcopy(results)
    bad["table2"][0]["timings"]["update_ms"]["median"] = -1.0
    assert any("update_ms.median" in p for p in validation.validate(bad))
    bad = copy.deepcopy(results)
    bad["table2"][1]["accuracy"]["faceted"]["psnr_db"] = 300.0
    assert any("psnr_db" in p for p in validation.validate(bad))
    bad = copy.deepcopy(results)
    bad["table2"][1]["timings"]["facets_rendered_per_frame"] = 0
    assert any("re-rendered" in p for p in validation.validate(bad))
    bad = copy.deepcopy(results)
    bad["table2"] = []
    assert "table2 is empty" in validation.validate(bad)
    bad = copy.deepcopy(results)
    bad["header"]["gpu"]["renderer"] = ""
    assert validation.validate(bad)
    bad = copy.deepcopy(results)
    bad["features"]["coplanar_wall"]["objects"][1]["timings"]["groups"] = 2
    assert any("coplanar wall used 2 cameras" in p for p in validation.validate(bad))
    bad = copy.deepcopy(results)
    bad["features"]["bake"]["exr"]["bytes_per_frame"] = 0
    assert any("features.bake.exr.bytes_per_frame" in p for p in validation.validate(bad))


def test_json_has_no_nan_or_numpy(smoke):
    from curved_glass_reflections.benchmark import validation

    _code, results, out, _s = smoke
    json.loads((out / "results.json").read_text(encoding="utf-8"), parse_constant=lambda c: pytest.fail(c))
    clean = validation.sanitise({"a": np.float32(1.5), "b": float("inf"), "c": (np.int64(3),), "d": np.bool_(True)})
    assert clean == {"a": 1.5, "b": None, "c": [3], "d": True}
    assert json.dumps(clean, allow_nan=False)


def test_psnr_and_ssim(addon):
    from curved_glass_reflections.benchmark import imaging

    h, w = 40, 50
    mask = np.ones((h, w), dtype=bool)
    a = np.zeros((h, w, 4), dtype=np.float32)
    # Linear value whose sRGB encoding is 0.1: a display error of 0.1 is 20 dB.
    b = np.full((h, w, 4), ((0.1 + 0.055) / 1.055) ** 2.4, dtype=np.float32)
    assert imaging.psnr(a, b, mask) == pytest.approx(20.0, abs=0.01)
    assert math.isinf(imaging.psnr(b, b, mask))
    rng = np.random.default_rng(3)
    image = rng.random((h, w, 4)).astype(np.float32)
    assert imaging.ssim(image, image, mask) == pytest.approx(1.0)
    shifted = np.roll(image, 3, axis=1)
    assert imaging.ssim(shifted, image, mask) < 0.5
    blurred = (image + np.roll(image, 1, axis=0) + np.roll(image, 1, axis=1)) / 3
    assert imaging.ssim(shifted, image, mask) < imaging.ssim(blurred, image, mask) < 1.0
    with pytest.raises(ValueError):
        imaging.psnr(a, b, np.zeros((h, w), dtype=bool))


def test_cubemap_lookup_picks_the_face_and_texel(addon):
    from curved_glass_reflections.benchmark import cubemap

    face = 8
    grid = cubemap.layout(face)
    pixels = np.zeros((grid.height, grid.width, 4), dtype=np.float32)
    for k, tile in enumerate(grid.tiles):
        pixels[tile.y:tile.y + face, tile.x:tile.x + face, 0] = k
        # Green rises across each face to the right, blue upwards.
        pixels[tile.y:tile.y + face, tile.x:tile.x + face, 1] = np.arange(face)[None, :]
        pixels[tile.y:tile.y + face, tile.x:tile.x + face, 2] = np.arange(face)[:, None]
    frames = cubemap.face_frames()
    axes = np.array(((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)), dtype=float)
    got = cubemap.lookup(pixels, face, axes)
    assert got[:, 0] == pytest.approx(np.arange(6))
    assert got[:, 1] == pytest.approx((face - 1) / 2) and got[:, 2] == pytest.approx((face - 1) / 2)
    # Towards a face's right and top edges: the last texel column and row.
    edge = frames[:, 2] + 0.999 * frames[:, 0] + 0.999 * frames[:, 1]
    got = cubemap.lookup(pixels, face, edge)
    assert got[:, 0] == pytest.approx(np.arange(6))
    assert got[:, 1] == pytest.approx(face - 1, abs=0.01) and got[:, 2] == pytest.approx(face - 1, abs=0.01)
    # The cameras look down each face's forward axis.
    for cam, (right, up, forward) in zip(cubemap.cube_cameras(np.zeros(3)), frames):
        assert cam.project(forward[None, :] * 2.0)[0] == pytest.approx((0.5, 0.5))
        assert cam.project((forward + 0.5 * right)[None, :])[0] == pytest.approx((0.75, 0.5))
        assert cam.project((forward + 0.5 * up)[None, :])[0] == pytest.approx((0.5, 0.75))


def test_plotter_draws_on_log_axes(addon, tmp_path):
    from curved_glass_reflections.benchmark import imaging, plots

    cv = plots.Canvas(300, 200, x_log=True, y_log=True)
    cv.set_ranges([1, 128], [5, 15000])
    a, b = cv.to_px(1, 10), cv.to_px(100, 1000)
    assert b[0] > a[0] and b[1] < a[1]
    assert cv.to_px(10, 100)[0] == pytest.approx((a[0] + b[0]) / 2)
    before = (cv.pixels[..., :3] < 0.99).sum()
    cv.axes("FACETS", "MS")
    cv.function(lambda x: 113 * x, plots.COLORS["paper"], dash=6)
    cv.markers([1, 4, 16], [3, 12, 50], plots.COLORS["ours"])
    assert (cv.pixels[..., :3] < 0.99).sum() > before + 500
    path = imaging.save_png(cv.rgba(), os.path.join(str(tmp_path), "plot.png"))
    assert open(path, "rb").read(4) == b"\x89PNG"


def test_cubemap_from_the_eye_reproduces_the_direct_view(addon):
    """Faces, orientation and lookup together: a cube map taken at the camera, looked up
    along the camera's own rays, is the picture the camera sees."""
    from curved_glass_reflections.benchmark import cases, cubemap, imaging
    from curved_glass_reflections.render.gpu_context import gpu_available

    if not gpu_available():
        pytest.skip("needs the gpu module")
    width, height = 80, 60
    scene, built = cases.build_room(None, emission_only=True, segments=1, size=(width, height))
    glass = built["glass"]
    glass.hide_render = True
    direct, _seconds = imaging.render_linear(scene, samples=16)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    eye = np.array(scene.camera.matrix_world.translation)
    pixels, _timings, _centre = cubemap.render_cubemap(scene, depsgraph, glass, 128, centre=eye)
    _origin, rays = cubemap.camera_rays(scene, scene.camera, width, height, 2)
    looked_up = cubemap.lookup(pixels, 128, rays.reshape(-1, 3)).reshape(height, width, 4, 3).mean(axis=2)
    image = direct.copy()
    image[..., :3] = looked_up
    mask = np.ones((height, width), dtype=bool)
    assert imaging.psnr(image, direct, mask) > 24.0
    # Looked up the opposite way, the cube shows the back of the room: a different picture.
    behind = cubemap.lookup(pixels, 128, -rays.reshape(-1, 3)).reshape(height, width, 4, 3).mean(axis=2)
    image[..., :3] = behind
    assert imaging.psnr(image, direct, mask) < 20.0
