"""Writing under a temporary name and renaming (plain Python): whole files or none, and each view's file of a
multiview render, whichever of them Blender writes."""

import os

import pytest

from curved_glass_reflections.core.safe_write import with_suffix, write_then_rename


def writer(*suffixes):
    def write(temporary):
        for suffix in suffixes:
            with open(with_suffix(temporary, suffix), "w") as stream:
                stream.write(suffix or "mono")
    return write


@pytest.mark.parametrize("written,expected", [
    (("",), ["f0001.png"]),
    (("_L", "_R"), ["f0001_L.png", "f0001_R.png"]),  # a file per view
    (("_L",), ["f0001_L.png"]),  # one view on (a tester's run: a traceback, as _R was looked for)
    (("",), ["f0001.png"]),  # one stereo file (Blender 4.3 wrote the views apart and failed, 4.5 writes one)
])
def test_the_files_a_multiview_save_makes_are_each_renamed(tmp_path, written, expected):
    path = tmp_path / "f0001.png"
    assert write_then_rename(str(path), writer(*written), ("", "_L", "_R")) == str(path)
    assert sorted(os.listdir(tmp_path)) == expected
    for name in expected:
        assert (tmp_path / name).read_text() == (name[5:7] if "_" in name else "mono")


def test_a_writer_that_writes_nothing_or_fails_leaves_nothing(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing was written"):
        write_then_rename(str(tmp_path / "f0001.png"), writer(), ("", "_L", "_R"))

    def failing(temporary):
        writer("_L")(temporary)
        raise RuntimeError("could not be saved")

    with pytest.raises(RuntimeError):
        write_then_rename(str(tmp_path / "f0002.png"), failing, ("", "_L", "_R"))
    assert os.listdir(tmp_path) == []
