"""Which Blender saved a .blend file, read from its header (no Blender needed).

A file saved by a newer Blender than the one opening it fails with Blender's
own "not a blend file" (5.0 changed the header) or a warning: naming the
version that saved it says what is wrong, on a render farm's older Blender
above all.
"""

import re

try:
    import zstandard  # the bpy module's own dependency; a distribution's Blender may lack it
except ImportError:
    zstandard = None
UNREADABLE = (OSError, ValueError) + ((zstandard.ZstdError,) if zstandard is not None else ())

ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
# "BLENDER-v402" (pointer size, endianness, version) up to 4.x; "BLENDER17-01v0503" (header size, format,
# endianness, version) from 5.0.
_HEADERS = (re.compile(rb"BLENDER[-_][vV](\d{3})"), re.compile(rb"BLENDER\d\d-\d\d[vV](\d{4})"))
HEADER_BYTES = 17


def header_version(header):
    """(major, minor) of the Blender that wrote the header bytes (uncompressed), or None if they are no
    .blend header."""
    for pattern in _HEADERS:
        found = pattern.match(header)
        if found:
            number = int(found.group(1))
            return number // 100, number % 100
    return None


def saved_version(path):
    """(major, minor) of the Blender that saved the file at path, or None where it cannot be read
    (no such file, not a .blend, or compressed while zstandard is missing)."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(ZSTD_MAGIC))
            if head != ZSTD_MAGIC:
                return header_version(head + handle.read(HEADER_BYTES - len(head)))
            if zstandard is None:
                return None
            handle.seek(0)
            with zstandard.ZstdDecompressor().stream_reader(handle) as reader:
                return header_version(reader.read(HEADER_BYTES))
    except UNREADABLE:
        return None
