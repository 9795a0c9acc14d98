"""Which Blender saved a .blend, read from its header: the command line names it when this Blender is older."""

import pytest

from curved_glass_reflections.core import blend_header


def test_both_header_layouts_give_the_saving_version():
    assert blend_header.header_version(b"BLENDER-v402REND") == (4, 2)
    assert blend_header.header_version(b"BLENDER_V279") == (2, 79)  # 32-bit pointers, big-endian
    assert blend_header.header_version(b"BLENDER17-01v0503REND") == (5, 3)
    assert blend_header.header_version(b"BLENDER17-01v1012") == (10, 12)


@pytest.mark.parametrize("header", [b"", b"BLENDER", b"BLENDER-v40", b"blender-v402", b"PK\x03\x04zipfile",
                                    b"BLENDER17-01v05", b"\x89PNG\r\n\x1a\n"])
def test_what_is_no_blend_header_gives_none(header):
    assert blend_header.header_version(header) is None


def test_files_plain_compressed_missing_and_foreign(tmp_path):
    plain = tmp_path / "plain.blend"
    plain.write_bytes(b"BLENDER-v405RENDH" + bytes(200))
    assert blend_header.saved_version(plain) == (4, 5)
    other = tmp_path / "notes.txt"
    other.write_text("not a blend file at all")
    assert blend_header.saved_version(other) is None
    assert blend_header.saved_version(tmp_path / "missing.blend") is None
    assert blend_header.saved_version(tmp_path) is None  # a folder
    broken = tmp_path / "broken.blend"
    broken.write_bytes(blend_header.ZSTD_MAGIC + b"\x00\x01garbage")
    assert blend_header.saved_version(broken) is None


def test_a_compressed_file_is_read_through_zstandard(tmp_path):
    zstandard = pytest.importorskip("zstandard")
    packed = tmp_path / "packed.blend"
    packed.write_bytes(zstandard.ZstdCompressor().compress(b"BLENDER17-01v0503REND" + bytes(4096)))
    assert blend_header.saved_version(packed) == (5, 3)
