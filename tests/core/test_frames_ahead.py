"""core.frames_ahead: a render's frames drawn ahead, in memory up to a budget and on disk past it."""

import os
from dataclasses import dataclass

import numpy as np

from curved_glass_reflections.core.frames_ahead import FramesAhead, frame_bytes


@dataclass
class Frame:
    pixels: np.ndarray
    loop_uv: dict
    label: str = ""


def _frame(seed):
    rng = np.random.default_rng(seed)
    return Frame(rng.random((32, 48, 4), dtype=np.float32),
                 {"Glass": rng.random((20, 2), dtype=np.float32), "Glass.001": rng.random((6, 2), dtype=np.float32)},
                 f"frame {seed}")


def _same(a, b):
    assert a.label == b.label
    assert np.array_equal(a.pixels, b.pixels)
    assert a.loop_uv.keys() == b.loop_uv.keys()
    for name in a.loop_uv:
        assert np.array_equal(a.loop_uv[name], b.loop_uv[name])


def test_frames_past_the_memory_budget_go_to_disk_and_come_back_the_same(tmp_path):
    frames = [_frame(seed) for seed in range(6)]
    ahead = FramesAhead(memory_bytes=2 * frame_bytes(frames[0]), disk_reserve=0, folder=str(tmp_path))
    for frame_number, frame in enumerate(frames, start=1):
        assert ahead.put(("Atlas", frame_number), frame)
    assert len(ahead) == 6 and len(ahead.spilled) == 4
    assert ahead.in_memory == 2 * frame_bytes(frames[0])
    files = sorted(os.listdir(ahead.spill_folder))
    assert len(files) == 4
    # What stays in memory of a spilled frame holds no arrays.
    assert all(ahead.frames[key].pixels is None for key in ahead.spilled)
    for frame_number, frame in enumerate(frames, start=1):
        _same(ahead.get(("Atlas", frame_number)), frame)
    assert ahead.get(("Atlas", 7)) is None
    folder = ahead.spill_folder
    ahead.clear()
    assert not ahead and not os.path.exists(folder) and ahead.in_memory == 0


def test_a_frame_put_again_replaces_the_one_before(tmp_path):
    first, second = _frame(1), _frame(2)
    ahead = FramesAhead(memory_bytes=0, disk_reserve=0, folder=str(tmp_path))
    assert ahead.put("k", first) and ahead.put("k", second)
    _same(ahead.get("k"), second)
    assert len(os.listdir(ahead.spill_folder)) == 1
    ahead.discard("k")
    assert ahead.get("k") is None and not os.listdir(ahead.spill_folder)
    kept = FramesAhead(memory_bytes=10 * frame_bytes(first))
    kept.put("k", first)
    kept.put("k", second)
    assert kept.in_memory == frame_bytes(second) and kept.spill_folder is None


def test_with_no_room_on_disk_nothing_is_kept(tmp_path):
    ahead = FramesAhead(memory_bytes=0, disk_reserve=2**62, folder=str(tmp_path))
    assert not ahead.put("k", _frame(3))
    assert ahead.get("k") is None and not ahead and not os.listdir(ahead.spill_folder)
    ahead.clear()
    assert not os.listdir(tmp_path)


def test_a_frame_that_cannot_be_read_back_counts_as_not_drawn_ahead(tmp_path, capsys):
    ahead = FramesAhead(memory_bytes=0, disk_reserve=0, folder=str(tmp_path))
    assert ahead.put("k", _frame(4))
    path, _names = ahead.spilled["k"]
    with open(path, "r+b") as spilled:
        spilled.truncate(100)  # cut short under the render
    assert ahead.get("k") is None
    assert "could not be read back" in capsys.readouterr().out
    ahead.clear()
