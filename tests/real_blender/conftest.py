# SPDX-License-Identifier: GPL-3.0-or-later
"""Real Blender binary test tier.

Runs the add-on inside an actual ``blender`` executable (not the bpy module):
the package is built with Blender's extension tool, installed into an
isolated user configuration and enabled there.

The executable comes from ``tools/provision_blender.sh`` ($BLENDER, or a
Debian chroot with the distribution's Blender provisioned under ``.cache``).
When that fails the whole tier is skipped, unless CGR_REQUIRE_REAL_BLENDER=1,
in which case it fails. The session's isolated user config lives in a
/tmp/cgr-real-blender-* folder, removed at exit unless
CGR_KEEP_REAL_BLENDER_TMP=1.

Helpers for other tests in this directory:

* ``run_blender(args, timeout, xvfb=False)`` -> ``subprocess.CompletedProcess``
  (text, stdout and stderr captured) running the real Blender with the
  session's isolated user configuration.
* ``screenshot_under_xvfb(script_path, png_path)`` starts the Blender UI under
  Xvfb and runs ``script_path`` with ``--python``.  The script finds the PNG
  path in ``$CGR_SCREENSHOT_PNG`` (and after ``--`` in ``sys.argv``); it is
  expected to drive itself with ``bpy.app.timers``, write its results, run
  ``import -window root $CGR_SCREENSHOT_PNG`` (ImageMagick; DISPLAY is set)
  and quit Blender.
* ``png_stats(path)`` decodes a PNG (8-bit, non-interlaced) with zlib and
  returns size / colour statistics, for "is this screenshot blank" checks;
  ``decode_png(path)`` returns the decoded ``(width, height, channels, rows)``
  for pixel comparisons.

Fixtures: ``blender_bin`` (path), ``blender_session`` (the state behind the
helpers, with ``.run``, ``.screenshot_under_xvfb``, ``.png_stats`` and
``.decode_png`` methods, so tests need not import conftest), ``installed_addon`` (the same
session after build + install + enable; the install result is in
``.install``).
"""

from __future__ import annotations

import atexit
import dataclasses
import os
import shutil
import signal
import struct
import subprocess
import tempfile
import zlib
from collections import Counter
from pathlib import Path
from typing import Mapping, Sequence

import pytest

REPO = Path(__file__).resolve().parents[2]
PROVISION = REPO / "tools" / "provision_blender.sh"
BLENDER_EXT = REPO / "tools" / "blender_ext.sh"
ADDON_ID = "curved_glass_reflections"
ADDON_MODULE = f"bl_ext.user_default.{ADDON_ID}"
XVFB_SERVER_ARGS = "-screen 0 1280x800x24"

PROVISION_TIMEOUT = 1800
INSTALL_TIMEOUT = 300
DEFAULT_TIMEOUT = 300


def require_real_blender() -> bool:
    return os.environ.get("CGR_REQUIRE_REAL_BLENDER") == "1"


class BlenderUnavailable(RuntimeError):
    """The real Blender binary could not be provisioned."""


@dataclasses.dataclass
class BlenderSession:
    blender: Path
    xvfb_run: str | None
    workdir: Path
    env: dict[str, str]
    zip_path: Path | None = None
    install: subprocess.CompletedProcess | None = None

    @property
    def user_resources(self) -> Path:
        return Path(self.env["BLENDER_USER_RESOURCES"])

    # Same as the module-level helpers; handy from tests, which should not
    # need to import conftest.
    def run(self, *args, **kwargs) -> subprocess.CompletedProcess:
        return run_blender(*args, **kwargs)

    def screenshot_under_xvfb(self, *args, **kwargs) -> subprocess.CompletedProcess:
        return screenshot_under_xvfb(*args, **kwargs)

    png_stats = staticmethod(lambda path: png_stats(path))
    decode_png = staticmethod(lambda path: decode_png(path))


_SESSION: BlenderSession | None = None
_SESSION_ERROR: str | None = None


def _tmp_base() -> Path:
    """A temp dir that the chroot wrapper can see (it binds /tmp and the repo)."""
    base = Path(tempfile.gettempdir()).resolve()
    if base == Path("/tmp") or Path("/tmp") in base.parents or REPO in base.parents:
        return base
    return Path("/tmp")


def _provision() -> Path:
    if not PROVISION.exists():
        raise BlenderUnavailable(f"{PROVISION} is missing")
    try:
        proc = subprocess.run(
            ["bash", str(PROVISION)], capture_output=True, text=True,
            timeout=PROVISION_TIMEOUT,
        )
    except subprocess.TimeoutExpired:
        raise BlenderUnavailable(f"{PROVISION} timed out after {PROVISION_TIMEOUT} s")
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        msg = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise BlenderUnavailable(f"tools/provision_blender.sh failed (rc={proc.returncode}): {msg}")
    path = Path(lines[-1])
    if not os.access(path, os.X_OK):
        raise BlenderUnavailable(f"tools/provision_blender.sh printed {path}, which is not executable")
    return path


def _find_xvfb_run(blender: Path) -> str | None:
    sibling = blender.parent / "xvfb-run"
    if sibling.is_file() and os.access(sibling, os.X_OK):
        return str(sibling)
    return shutil.which("xvfb-run")


def _isolated_env(root: Path) -> dict[str, str]:
    env = dict(os.environ)
    res = root / "user"
    for sub in ("config", "scripts", "extensions"):
        (res / sub).mkdir(parents=True, exist_ok=True)
    (root / "tmp").mkdir(parents=True, exist_ok=True)
    env.update(
        BLENDER_USER_RESOURCES=str(res),
        BLENDER_USER_CONFIG=str(res / "config"),
        BLENDER_USER_SCRIPTS=str(res / "scripts"),
        BLENDER_USER_EXTENSIONS=str(res / "extensions"),
        TMPDIR=str(root / "tmp"),  # Blender's temp dir (quit.blend, renders)
        LIBGL_ALWAYS_SOFTWARE="1",
        PYTHONDONTWRITEBYTECODE="1",
    )
    # Never let a host Python setup leak into Blender's interpreter.
    for var in ("PYTHONHOME", "PYTHONPATH", "PYTHONSTARTUP", "VIRTUAL_ENV"):
        env.pop(var, None)
    return env


def get_session() -> BlenderSession:
    """Provision Blender and an isolated user config once per process."""
    global _SESSION, _SESSION_ERROR
    if _SESSION is not None:
        return _SESSION
    if _SESSION_ERROR is not None:
        raise BlenderUnavailable(_SESSION_ERROR)
    try:
        blender = _provision()
    except BlenderUnavailable as exc:
        _SESSION_ERROR = str(exc)
        raise
    workdir = Path(tempfile.mkdtemp(prefix="cgr-real-blender-", dir=_tmp_base()))
    if os.environ.get("CGR_KEEP_REAL_BLENDER_TMP") != "1":
        atexit.register(shutil.rmtree, workdir, ignore_errors=True)
    _SESSION = BlenderSession(
        blender=blender, xvfb_run=_find_xvfb_run(blender),
        workdir=workdir, env=_isolated_env(workdir),
    )
    return _SESSION


def _run(cmd: Sequence[str], timeout: float, env: Mapping[str, str] | None,
         cwd: str | os.PathLike | None = None) -> subprocess.CompletedProcess:
    """subprocess.run that kills the whole process group on timeout
    (xvfb-run leaves Xvfb and Blender behind otherwise)."""
    proc = subprocess.Popen(
        list(cmd), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(env) if env is not None else None, cwd=cwd, start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        out, err = proc.communicate()
        raise subprocess.TimeoutExpired(proc.args, timeout, output=out, stderr=err)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def run_blender(args: Sequence[str], timeout: float = DEFAULT_TIMEOUT, xvfb: bool = False,
                env: Mapping[str, str] | None = None,
                cwd: str | os.PathLike | None = None) -> subprocess.CompletedProcess:
    """Run the real Blender with ``args`` (e.g. ``["-b", "--python-expr", ...]``).

    Uses the session's isolated user config (extra ``env`` entries are added
    on top).  With ``xvfb=True`` it runs under ``xvfb-run -a`` with a
    1280x800x24 screen so the UI can start.  Returns a CompletedProcess with
    text stdout/stderr; raises subprocess.TimeoutExpired after killing the
    process group.
    """
    session = get_session()
    full_env = dict(session.env)
    if env:
        full_env.update(env)
    cmd = [str(session.blender), *map(str, args)]
    if xvfb:
        if not session.xvfb_run:
            raise BlenderUnavailable("xvfb-run not found (neither next to blender nor on PATH)")
        cmd = [session.xvfb_run, "-a", "-s", XVFB_SERVER_ARGS, *cmd]
    return _run(cmd, timeout, full_env, cwd=cwd if cwd is not None else session.workdir)


def screenshot_under_xvfb(script_path: str | os.PathLike, png_path: str | os.PathLike,
                          timeout: float = DEFAULT_TIMEOUT,
                          extra_args: Sequence[str] = (),
                          env: Mapping[str, str] | None = None) -> subprocess.CompletedProcess:
    """Start the Blender UI under Xvfb and run ``script_path`` in it.

    The script gets the PNG path in ``$CGR_SCREENSHOT_PNG`` and as the
    argument after ``--``; it must take the screenshot itself
    (``import -window root PNG``) and quit Blender.  A Python error in the
    script makes Blender exit non-zero (``--python-exit-code 1``).
    ``extra_args`` go before ``--python`` (e.g. a .blend file to open).
    """
    png_path = Path(png_path).resolve()
    png_path.parent.mkdir(parents=True, exist_ok=True)
    extra_env = {"CGR_SCREENSHOT_PNG": str(png_path)}
    if env:
        extra_env.update(env)
    args = [*extra_args, "--python-exit-code", "1",
            "--python", str(Path(script_path).resolve()), "--", str(png_path)]
    return run_blender(args, timeout=timeout, xvfb=True, env=extra_env)


# --------------------------------------------------------------------------
# PNG decoding (stdlib only)
# --------------------------------------------------------------------------

@dataclasses.dataclass
class PngStats:
    width: int
    height: int
    channels: int
    distinct_colours: int
    dominant_fraction: float  # share of pixels having the most common colour

    @property
    def blank(self) -> bool:
        return self.distinct_colours <= 1


def _paeth(a: int, b: int, c: int) -> int:
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def decode_png(path: str | os.PathLike) -> tuple[int, int, int, list[bytes]]:
    """Decode an 8-bit, non-interlaced PNG; returns (w, h, channels, rows)."""
    data = Path(path).read_bytes()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG")
    pos, idat, ihdr = 8, [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        ctype = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if ctype == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif ctype == b"IDAT":
            idat.append(body)
        elif ctype == b"IEND":
            break
    if ihdr is None:
        raise ValueError(f"{path}: no IHDR")
    width, height, depth, colour_type, _, _, interlace = ihdr
    channels = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}[colour_type]
    if depth != 8 or interlace:
        raise ValueError(f"{path}: only 8-bit non-interlaced PNGs supported "
                         f"(depth={depth}, interlace={interlace})")
    raw = zlib.decompress(b"".join(idat))
    stride = width * channels
    bpp = channels
    rows: list[bytes] = []
    prev = bytearray(stride)
    for y in range(height):
        off = y * (stride + 1)
        ftype = raw[off]
        line = bytearray(raw[off + 1:off + 1 + stride])
        if ftype == 1:  # Sub
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 0xFF
        elif ftype == 2:  # Up
            line = bytearray((a + b) & 0xFF for a, b in zip(line, prev))
        elif ftype == 3:  # Average
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 0xFF
        elif ftype == 4:  # Paeth
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                upleft = prev[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + _paeth(left, prev[i], upleft)) & 0xFF
        elif ftype != 0:
            raise ValueError(f"{path}: bad filter type {ftype} in row {y}")
        rows.append(bytes(line))
        prev = line
    return width, height, channels, rows


def png_stats(path: str | os.PathLike) -> PngStats:
    width, height, channels, rows = decode_png(path)
    counts: Counter[bytes] = Counter()
    for row in rows:
        counts.update(row[i:i + channels] for i in range(0, len(row), channels))
    total = width * height
    dominant = counts.most_common(1)[0][1] if counts else 0
    return PngStats(width, height, channels, len(counts), dominant / total if total else 1.0)


# --------------------------------------------------------------------------
# fixtures
# --------------------------------------------------------------------------

@pytest.fixture(scope="session")
def blender_session() -> BlenderSession:
    try:
        return get_session()
    except BlenderUnavailable as exc:
        msg = f"real Blender unavailable: {exc}"
        if require_real_blender():
            pytest.fail(msg + " (CGR_REQUIRE_REAL_BLENDER=1)", pytrace=False)
        pytest.skip(msg + " (set CGR_REQUIRE_REAL_BLENDER=1 to make this an error)")


@pytest.fixture(scope="session")
def blender_bin(blender_session: BlenderSession) -> Path:
    return blender_session.blender


@pytest.fixture(scope="session")
def installed_addon(blender_session: BlenderSession) -> BlenderSession:
    """Build the zip with Blender's extension tool and install + enable it in
    the isolated user config. The install result is in ``.install`` (the
    test asserts on it, so a broken add-on fails a test instead of erroring
    every fixture user)."""
    if blender_session.install is not None:
        return blender_session
    outdir = blender_session.workdir / "dist"
    build = _run(["bash", str(BLENDER_EXT), "validate", str(outdir)], 300, None)
    if build.returncode != 0:
        pytest.fail(f"tools/blender_ext.sh validate failed (rc={build.returncode}):\n"
                    f"{build.stdout}\n{build.stderr}", pytrace=False)
    zip_path = Path(build.stdout.strip().splitlines()[-1])
    assert zip_path.is_file(), f"blender_ext.sh printed {zip_path}, which does not exist"
    blender_session.zip_path = zip_path
    blender_session.install = run_blender(
        ["-b", "--factory-startup", "--command", "extension", "install-file",
         "-r", "user_default", "-e", str(zip_path)],
        timeout=INSTALL_TIMEOUT,
    )
    return blender_session
