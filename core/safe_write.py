"""Writing a file so that nobody ever sees half of it: write under a temporary name, then rename."""

import os


def write_then_rename(path, write):
    """Call write(temporary_path), then move the result to path; the temporary file never stays behind.

    The temporary name keeps the extension (writers pick the format by it)
    and starts with a dot, so it is hidden and matches no frame pattern.
    """
    folder, name = os.path.split(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    stem, extension = os.path.splitext(name)
    temporary = os.path.join(folder, f".{stem}.partial{extension}")
    try:
        write(temporary)
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)
    return path
