"""The frames a batch render's reflections were drawn ahead for: in memory up to a budget, then on disk.

`blender -b -a` leaves no GPU context between frames, so every frame's
reflections are drawn when the render starts and each is written into
Blender when its frame comes (scene/update.py). A frame of 16 panes of
256 px is about 16 MiB: kept in memory alone, a 2 GiB budget held about 160
frames, and the frames after those showed the last reflection drawn. Past
the memory budget each frame's arrays go to a file in a temporary folder
(TMPDIR's: where /tmp is held in memory, set TMPDIR to a folder on disk),
read back when its frame is rendered and removed with the folder when the
render ends (a render that is killed leaves it, named curved_glass_ahead_*). Only where the disk too runs short (less than
DISK_RESERVE would be left) does drawing ahead stop.

Plain Python and numpy: the frames are dataclasses with `pixels` and
`loop_uv` (scene/glass_frame.py's GlassFrame); what they hold besides is
kept in memory as it is.
"""

import dataclasses
import os
import shutil
import tempfile

import numpy as np

MEMORY_BYTES = 2 * 2**30
# Free disk space drawing ahead leaves at the least (the render's own output needs room too).
DISK_RESERVE = 2**30


def frame_bytes(frame):
    """The bytes a frame's arrays take."""
    return frame.pixels.nbytes + sum(uv.nbytes for uv in frame.loop_uv.values())


class FramesAhead:
    """{key: frame} for a render's frames drawn ahead; its arrays past memory_bytes on disk.

    memory_bytes, disk_reserve: the budgets (bytes); folder: the folder the
    temporary folder of frames on disk is made in (None: tempfile's default).
    """

    def __init__(self, memory_bytes=MEMORY_BYTES, disk_reserve=DISK_RESERVE, folder=None):
        self.memory_bytes = memory_bytes
        self.disk_reserve = disk_reserve
        self.folder = folder
        self.in_memory = 0  # bytes of the arrays kept in memory
        self.frames = {}  # key -> frame (its arrays None where spilled)
        self.spilled = {}  # key -> (the file of its arrays, the names of its loop_uv's arrays in it)
        self.spill_folder = None  # made at the first frame spilled
        self.written = 0  # files written into it, for their names

    def __bool__(self):
        return bool(self.frames)

    def __len__(self):
        return len(self.frames)

    def put(self, key, frame):
        """Keep frame under key; returns False, keeping nothing, where neither memory nor disk has room."""
        self.discard(key)
        size = frame_bytes(frame)
        if self.in_memory + size <= self.memory_bytes:
            self.frames[key] = frame
            self.in_memory += size
            return True
        if self.spill_folder is None:
            self.spill_folder = tempfile.mkdtemp(prefix="curved_glass_ahead_", dir=self.folder)
        if shutil.disk_usage(self.spill_folder).free - size < self.disk_reserve:
            return False
        self.written += 1
        path = os.path.join(self.spill_folder, f"{self.written}.npy")
        names = list(frame.loop_uv)
        try:
            with open(path, "wb") as out:  # the pixels, then each member's texture coordinates, in names' order
                for array in [frame.pixels] + [frame.loop_uv[name] for name in names]:
                    np.save(out, array, allow_pickle=False)
        except OSError:  # a quota, or the disk filled by another writer: as no room
            if os.path.exists(path):
                os.remove(path)
            return False
        self.frames[key] = dataclasses.replace(frame, pixels=None, loop_uv=None)
        self.spilled[key] = (path, names)
        return True

    def get(self, key):
        """The frame kept under key, its arrays read back where they were spilled; None if none."""
        frame = self.frames.get(key)
        spilled = self.spilled.get(key)
        if frame is None or spilled is None:
            return frame
        path, names = spilled
        try:
            with open(path, "rb") as source:
                pixels = np.load(source, allow_pickle=False)
                loop_uv = {name: np.load(source, allow_pickle=False) for name in names}
        except (OSError, ValueError) as error:  # removed or cut short under the render: as not drawn ahead
            print(f"curved_glass: the frame kept on disk in {path} could not be read back ({error})")
            return None
        return dataclasses.replace(frame, pixels=pixels, loop_uv=loop_uv)

    def clear(self):
        """Forget every frame, and remove the folder of those on disk."""
        self.frames.clear()
        self.spilled.clear()
        self.in_memory = 0
        if self.spill_folder is not None:
            shutil.rmtree(self.spill_folder, ignore_errors=True)
            self.spill_folder = None

    def discard(self, key):
        """Forget the frame kept under key, if any."""
        frame = self.frames.pop(key, None)
        spilled = self.spilled.pop(key, None)
        if spilled is not None:
            os.remove(spilled[0])
        elif frame is not None:
            self.in_memory -= frame_bytes(frame)
