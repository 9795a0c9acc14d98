# SPDX-License-Identifier: GPL-3.0-or-later
"""The Open Job Description bundle run with the real Blender binary.

`blender -b --command curved_glass farm openjd` writes the bundle; `openjd run`
runs it with BlenderCommand set to a small wrapper that starts this Blender
(under Xvfb, since the bake draws on the GPU: see test_batch.py) with the
session's isolated user configuration, where the extension is installed.
Every frame must equal the same frame rendered in one `curved_glass render`
process: bit for bit, or at least 50 dB PSNR where Cycles is not
deterministic. openjd comes from tools/setup_openjd.sh (or CGR_OPENJD).
"""

from __future__ import annotations

import os
import shlex
import shutil
import stat
import subprocess
import time
from pathlib import Path

import pytest

from process_report import report

np = pytest.importorskip("numpy")

REPO = Path(__file__).resolve().parents[2]
SCRIPTS = Path(__file__).resolve().parent / "scripts"
FRAMES = (1, 3)
MIN_PSNR_DB = 50.0
GPU = {"xvfb": True}


def _openjd() -> str:
    for candidate in (os.environ.get("CGR_OPENJD"), REPO / ".venv" / "openjd" / "bin" / "openjd",
                      shutil.which("openjd")):
        if candidate and os.access(candidate, os.X_OK):
            return str(candidate)
    message = "openjd not found: run tools/setup_openjd.sh or set CGR_OPENJD"
    if os.environ.get("CGR_REQUIRE_OPENJD") == "1" or os.environ.get("CGR_REQUIRE_REAL_BLENDER") == "1":
        pytest.fail(message, pytrace=False)
    pytest.skip(message)


def _blender_wrapper(session, folder: Path) -> Path:
    """An executable that is `blender` for the job: Xvfb, then this Blender."""
    assert session.xvfb_run, "xvfb-run is needed for the bake's GPU drawing"
    wrapper = folder / "blender-for-openjd"
    wrapper.write_text("#!/bin/sh\n"
                       f"exec {shlex.quote(session.xvfb_run)} -a -s '-screen 0 1280x800x24' "
                       f"{shlex.quote(str(session.blender))} \"$@\"\n")
    wrapper.chmod(wrapper.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return wrapper


def _pixels(session, path):
    width, height, channels, rows = session.decode_png(path)
    return np.frombuffer(b"".join(rows), np.uint8).reshape(height, width, channels).astype(np.float64) / 255.0


def test_openjd_bundle_runs_with_the_real_blender(installed_addon, tmp_path):
    session = installed_addon
    assert session.install.returncode == 0, "the extension did not install:\n" + report(session.install)
    openjd = _openjd()
    scene = tmp_path / "room.blend"
    proc = session.run(["-b", "--command", "curved_glass", "sample", "paper_room", "--out", scene,
                        "--facetize", "--facets", 4, "--resolution", 32], timeout=240, **GPU)
    assert proc.returncode == 0 and scene.is_file(), report(proc)
    proc = session.run(["-b", scene, "--python-exit-code", "1", "--python", SCRIPTS / "prepare_farm_scene.py"],
                       timeout=240, **GPU)
    assert proc.returncode == 0, report(proc)

    first, last = FRAMES
    bundle = tmp_path / "bundle"
    proc = session.run(["-b", "--command", "curved_glass", "farm", "openjd", scene, "--frames", f"{first}-{last}",
                        "--chunk", 2, "--out", bundle], timeout=240, **GPU)
    assert proc.returncode == 0, report(proc)
    assert (bundle / "template.json").is_file() and (bundle / "scene" / "room.blend").is_file()

    wrapper = _blender_wrapper(session, tmp_path)
    start = time.perf_counter()
    job = subprocess.run([openjd, "run", str(bundle / "template.json"), "-p", f"BlenderCommand={wrapper}"],
                         capture_output=True, text=True, timeout=900, env=session.env, cwd=tmp_path)
    elapsed = time.perf_counter() - start
    print(f"\nopenjd run with the real Blender (bake + 2 render chunks, 3 frames): {elapsed:.1f} s")
    assert job.returncode == 0, report(job)
    frames = bundle / "render"
    assert sorted(os.listdir(frames)) == [f"frame_{f:04d}.png" for f in range(first, last + 1)]

    reference = tmp_path / "one_process"
    proc = session.run(["-b", "--command", "curved_glass", "render", scene, "--frames", f"{first}-{last}",
                        "--out", reference], timeout=240, **GPU)
    assert proc.returncode == 0, report(proc)
    for frame in range(first, last + 1):
        name = f"frame_{frame:04d}.png"
        farm, one = _pixels(session, frames / name), _pixels(session, reference / name)
        assert farm.shape == one.shape
        print(f"frame {frame}: {'bit-identical' if np.array_equal(farm, one) else 'differs'} to one process")
        if not np.array_equal(farm, one):
            mse = float(np.mean((farm - one) ** 2))
            value = 10 * np.log10(1.0 / mse)
            assert value >= MIN_PSNR_DB, f"frame {frame}: the farm's render is {value:.1f} dB from one process's"
