"""Makes the repository importable as the package `curved_glass_reflections`.

The repository root is the add-on package; its directory name is whatever the
clone is called, so a link with the add-on's id is made in a temporary folder.
"""

import hashlib
import os
import pathlib
import shutil
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = "curved_glass_reflections"

_digest = hashlib.sha1(str(ROOT).encode()).hexdigest()[:12]
_link_dir = pathlib.Path(tempfile.gettempdir()) / f"cgr-import-{os.getuid()}-{_digest}"
_link_dir.mkdir(exist_ok=True)
_link = _link_dir / PACKAGE
if not _link.exists():
    try:
        _link.symlink_to(ROOT, target_is_directory=True)
    except FileExistsError:
        pass
if str(_link_dir) not in sys.path:
    sys.path.insert(0, str(_link_dir))

# What the run's processes put in the temporary folder goes in one of its own, removed when the run
# passes: processes that end with os._exit skip their clean-up (Blender's blender_* session folders,
# the real tier's atexit removal), and 642 such folders had piled up. Kept, and named, when it fails.
RUN_TMP = tempfile.mkdtemp(prefix="cgr-tests-")
for _name in ("TMPDIR", "TEMP", "TMP"):
    os.environ[_name] = RUN_TMP
tempfile.tempdir = RUN_TMP


def have_bpy():
    try:
        import bpy  # noqa: F401
    except ImportError:
        return False
    return True


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def addon():
    """The add-on registered once for the whole run (bpy module only)."""
    if not have_bpy():
        pytest.skip("needs the bpy module")
    import curved_glass_reflections

    curved_glass_reflections.register()
    yield curved_glass_reflections
    curved_glass_reflections.unregister()


# The bpy module can deadlock in its static destructors at process exit
# (bpy 4.5: a file-closing thread waits on a condition being destroyed).
# Once pytest has reported, leave without running them.
_exit_status = {"code": 0}


def pytest_sessionfinish(session, exitstatus):
    _exit_status["code"] = int(exitstatus)


def pytest_unconfigure(config):
    if _exit_status["code"] == 0 and os.environ.get("CGR_KEEP_REAL_BLENDER_TMP") != "1":
        shutil.rmtree(RUN_TMP, ignore_errors=True)
    else:
        print(f"\nthe run's temporary files are in {RUN_TMP}", file=sys.stderr)
    if have_bpy() and "bpy" in sys.modules:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status["code"])
