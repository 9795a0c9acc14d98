# SPDX-License-Identifier: GPL-3.0-or-later
"""Install the built extension into a real Blender and check it is enabled;
prove the Xvfb screenshot mechanism used by the UI tests."""

from __future__ import annotations

import json
import textwrap
import zipfile
from pathlib import Path

from process_report import report

ADDON_ID = "curved_glass_reflections"
ADDON_MODULE = f"bl_ext.user_default.{ADDON_ID}"

MARKER = "CGR_REAL_BLENDER_ENABLED_OK"


def test_blender_runs(blender_session):
    proc = blender_session.run(["-b", "--factory-startup", "--version"], timeout=120)
    assert proc.returncode == 0, report(proc, tail=None)
    assert "Blender " in proc.stdout, report(proc, tail=None)


def test_zip_contents(installed_addon):
    with zipfile.ZipFile(installed_addon.zip_path) as zf:
        names = set(zf.namelist())
    assert "blender_manifest.toml" in names
    assert "__init__.py" in names
    leaked = sorted(n for n in names if n.startswith(("tests/", "tools/", ".venv/", ".cache/", ".git/", ".pytest_cache/")))
    assert not leaked, f"development files in the package: {leaked}"


def test_extension_installs_and_enables(installed_addon):
    install = installed_addon.install
    assert install.returncode == 0, "extension install-file failed:\n" + report(install, tail=None)
    assert f'Installed "{ADDON_ID}"' in install.stdout + install.stderr, report(install, tail=None)

    ext_dir = installed_addon.user_resources / "extensions" / "user_default" / ADDON_ID
    code = textwrap.dedent(f"""
        import addon_utils, bpy, importlib, os
        name = {ADDON_MODULE!r}
        enabled = list(bpy.context.preferences.addons.keys())
        assert name in enabled, "not enabled; enabled add-ons: %r" % enabled
        default, loaded = addon_utils.check(name)
        assert loaded, "enabled in preferences but not loaded (register() failed?)"
        mod = importlib.import_module(name)
        path = os.path.realpath(mod.__file__)
        assert path.startswith(os.path.realpath({str(ext_dir)!r})), path
        print({MARKER!r}, path)
    """)
    proc = installed_addon.run(["-b", "--python-exit-code", "1", "--python-expr", code], timeout=180)
    assert proc.returncode == 0, report(proc, tail=None)
    assert MARKER in proc.stdout, report(proc, tail=None)


DEMO_SCRIPT = r'''
import json, os, subprocess, sys
import bpy

png = os.environ["CGR_SCREENSHOT_PNG"]
assert sys.argv[sys.argv.index("--") + 1] == png

def finish():
    try:
        import gpu
        info = {"background": bpy.app.background,
                "gpu_renderer": gpu.platform.renderer_get(),
                "windows": len(bpy.context.window_manager.windows)}
        shot = subprocess.run(["import", "-window", "root", png],
                              capture_output=True, text=True)
        info["import_rc"] = shot.returncode
        info["import_stderr"] = shot.stderr
        with open(png + ".json", "w") as f:
            json.dump(info, f)
    finally:
        bpy.ops.wm.quit_blender()
    return None

# Let the UI draw a few frames first.
bpy.app.timers.register(finish, first_interval=3.0)
'''


def test_ui_screenshot_mechanism(blender_session, tmp_path):
    script = tmp_path / "demo_screenshot.py"
    script.write_text(DEMO_SCRIPT)
    png = Path(blender_session.workdir) / "ui_demo" / "screen.png"
    proc = blender_session.screenshot_under_xvfb(script, png, timeout=180, extra_args=["--factory-startup"])
    assert proc.returncode == 0, report(proc, tail=None)

    results = png.with_name(png.name + ".json")
    assert results.is_file(), "script did not write its results:\n" + report(proc, tail=None)
    info = json.loads(results.read_text())
    assert info["background"] is False, info
    assert info["windows"] >= 1, info
    assert info["import_rc"] == 0, info

    assert png.is_file() and png.stat().st_size > 0, report(proc, tail=None)
    stats = blender_session.png_stats(png)
    assert (stats.width, stats.height) == (1280, 800), stats
    assert not stats.blank, f"screenshot is a single colour: {stats}"
    assert stats.distinct_colours >= 32 and stats.dominant_fraction < 0.95, stats
