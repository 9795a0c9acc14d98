"""Writing a file so that nobody ever sees half of it: write under a temporary name, then rename."""

import os


def with_suffix(path, suffix):
    """path with suffix before its extension, as Blender names each view's file of a multiview render."""
    stem, extension = os.path.splitext(path)
    return f"{stem}{suffix}{extension}"


def write_then_rename(path, write, suffixes=("",)):
    """Call write(temporary_path), then move the result to path; the temporary files never stay behind.

    The temporary name keeps the extension (writers pick the format by it)
    and starts with a dot, so it is hidden and matches no frame pattern.
    suffixes: the files write may make, by what they add to its path (a
    multiview render's views: "", "_L", "_R"); each one made is moved to
    path with it, and FileNotFoundError says where write made none.
    """
    folder, name = os.path.split(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    stem, extension = os.path.splitext(name)
    temporary = os.path.join(folder, f".{stem}.partial{extension}")
    candidates = [(with_suffix(temporary, suffix), with_suffix(path, suffix)) for suffix in suffixes]
    try:
        write(temporary)
        made = [(part, final) for part, final in candidates if os.path.exists(part)]
        if not made:
            raise FileNotFoundError(f"nothing was written to {path}")
        for part, final in made:
            os.replace(part, final)
    finally:
        for part in {temporary, *(part for part, _final in candidates)}:
            if os.path.exists(part):
                os.remove(part)
    return path
