"""Issue 12: a C3D take of more than 65 535 frames keeps every frame.

The header's frame range and the int16 POINT:FRAMES stop at 65 535. skelfix writes the frame count
of a longer take the way the C3D standard says (c3d.org, "the C3D frame count"): header range
1..65535, TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD as two unsigned 16-bit words (lsb, msb) and
POINT:LONG_FRAMES as a float; its reader takes the count from those parameters, or from the data
section when a file from another writer says 65 535 and holds more whole frames. Two joints keep
these tests fast.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix import Motion
from skelfix.io.c3d import _layout, read_c3d_builtin

pytestmark = pytest.mark.c3d


def _take(n: int, t0: float = 0.0, rate: float = 100.0) -> Motion:
    sk = skelfix.Skeleton.generic("two", ["a", "b"], [-1, 0])
    i = np.arange(n)
    pos = np.empty((n, 2, 3))
    pos[:, 0] = np.stack([np.sin(i / 500.0), 0.9 + 0.001 * (i % 7), np.cos(i / 300.0)], axis=1)
    pos[:, 1] = pos[:, 0] + [0.0, 0.3, 0.0]
    pos[:, 1, 0] += i / n                          # every frame differs: a lost or shifted frame shows
    pos[10:20, 1] = np.nan                         # a gap before the 16-bit limit...
    pos[n - 40:n - 3, 0] = np.nan                  # ...and one past it, near the end
    return Motion(positions=pos, time=t0 + i / rate, skeleton=sk)


def _params(path: Path) -> dict:
    return _layout(path, path.read_bytes())["params"].values


def test_70000_frames_round_trip(tmp_path):
    m = _take(70_000)
    p = tmp_path / "long.c3d"
    skelfix.write(m, p)
    back = skelfix.read(p)
    assert back.n_frames == 70_000
    np.testing.assert_array_equal(np.isnan(back.positions), np.isnan(m.positions))
    np.testing.assert_allclose(back.positions, m.positions, atol=1e-4, equal_nan=True)  # float32 mm
    np.testing.assert_allclose(back.time, m.time, rtol=0, atol=1e-9)
    # the built-in reader reads every frame too
    xyz, res, _, _, _ = read_c3d_builtin(p)
    assert xyz.shape == (70_000, 2, 3)
    assert res[69_990, 0] < 0 and res[69_999, 0] >= 0    # the gap past 65 535 is where it was


def test_long_take_fields_follow_the_standard(tmp_path):
    m = _take(70_000)
    p = tmp_path / "long.c3d"
    skelfix.write(m, p)
    raw = p.read_bytes()
    assert struct.unpack("<HH", raw[6:10]) == (1, 65_535)            # header range 1..65535
    prm = _params(p)
    assert prm[("TRIAL", "ACTUAL_START_FIELD")].tolist() == [1, 0]
    end = prm[("TRIAL", "ACTUAL_END_FIELD")].astype(np.int64) & 0xFFFF
    assert int(end[0]) + (int(end[1]) << 16) == 70_000
    assert prm[("POINT", "LONG_FRAMES")].tolist() == [70_000.0]
    assert int(prm[("POINT", "FRAMES")][0]) & 0xFFFF == 65_535
    # ezc3d writing every frame itself (block=None) makes the same bytes
    skelfix.write(m, tmp_path / "ez.c3d", block=None)
    assert (tmp_path / "ez.c3d").read_bytes() == raw


def test_start_time_past_the_header_range_keeps_frames_and_time(tmp_path):
    """Fewer than 65 535 frames, but a start time that pushes the last frame past 16 bits."""
    m = _take(65_000, t0=100.0, rate=30.0)         # frames 3001..68000
    p = tmp_path / "late.c3d"
    skelfix.write(m, p)
    prm = _params(p)
    start = prm[("TRIAL", "ACTUAL_START_FIELD")].astype(np.int64) & 0xFFFF
    assert int(start[0]) + (int(start[1]) << 16) == 3001
    back = skelfix.read(p)
    assert back.n_frames == 65_000
    np.testing.assert_allclose(back.time, m.time, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.positions, m.positions, atol=1e-4, equal_nan=True)


def test_exactly_65535_frames_is_the_ezc3d_file(tmp_path):
    m = _take(65_535)
    skelfix.write(m, tmp_path / "ez.c3d", block=None)
    skelfix.write(m, tmp_path / "ours.c3d")
    ours = (tmp_path / "ours.c3d").read_bytes()
    assert ours == (tmp_path / "ez.c3d").read_bytes()
    prm = _params(tmp_path / "ours.c3d")
    assert not any(g == "TRIAL" or k == "LONG_FRAMES" for g, k in prm)   # nothing new in such a file
    assert struct.unpack("<HH", ours[6:10]) == (1, 65_535)
    assert skelfix.read(tmp_path / "ours.c3d").n_frames == 65_535


@pytest.mark.parametrize("n", [70_000, 70_001])   # padded with 512 (a whole block) and 480 zero bytes
def test_other_writers_65535_with_more_frames_in_the_data(tmp_path, n):
    """A file as ezc3d writes it alone (no TRIAL, no LONG_FRAMES; header and POINT:FRAMES at 65535):
    the whole frames of the data section are read, and the block padding is not taken for frames."""
    ezc3d = pytest.importorskip("ezc3d")
    i = np.arange(n, dtype=float)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ["a", "b"]
    pts = np.ones((4, 2, n))
    pts[0] = i + 1.0
    pts[1] = 2.0
    pts[2] = -i
    c["data"]["points"] = pts
    p = tmp_path / "foreign.c3d"
    c.write(str(p))
    assert p.stat().st_size - 3 * 512 > n * 32
    assert not any(g == "TRIAL" or k == "LONG_FRAMES" for g, k in _params(p))
    xyz, _, _, _, _ = read_c3d_builtin(p)
    assert xyz.shape[0] == n
    back = skelfix.read(p)
    assert back.n_frames == n
    np.testing.assert_allclose(back.positions[:, 0, 0], (i + 1.0) / 1000.0, rtol=1e-6)
    # ezc3d stops at 65 535 frames here: the built-in reader's points are used, and that is said
    assert back.meta["c3d_reader"] == "skelfix"
    assert "65535" in back.meta["c3d_note"] and str(n) in back.meta["c3d_note"]


def test_a_count_past_the_end_of_the_file_is_a_one_line_error(tmp_path):
    m = _take(70_000)
    p = tmp_path / "long.c3d"
    skelfix.write(m, p)
    raw = bytearray(p.read_bytes())
    short = tmp_path / "short.c3d"
    short.write_bytes(bytes(raw[:len(raw) - 512 * 100]))          # 1600 frames cut off
    with pytest.raises(skelfix.FileFormatError, match="truncated") as e:
        skelfix.read(short)
    assert "\n" not in str(e.value) and "70000" in str(e.value)


def test_trial_words_combined_with_65535_are_read_when_the_file_says_so(tmp_path):
    """A writer that combined the TRIAL words as lsb + 65535 * msb (the standard's text has that
    slip): the 65536 reading runs past the file, the 65535 one fits the data section exactly."""
    from skelfix.io.c3d import _value_offsets

    m = _take(70_000)
    p = tmp_path / "long.c3d"
    skelfix.write(m, p)
    raw = bytearray(p.read_bytes())
    at = _value_offsets(bytes(raw[:3 * 512]))[("TRIAL", "ACTUAL_END_FIELD")]
    assert struct.unpack("<HH", raw[at:at + 4]) == (70_000 - 65_536, 1)
    raw[at:at + 2] = struct.pack("<H", 70_000 - 65_535)             # 4465 + 65535 * 1
    q = tmp_path / "slip.c3d"
    q.write_bytes(bytes(raw))
    back = skelfix.read(q)
    assert back.n_frames == 70_000
    np.testing.assert_allclose(back.positions, m.positions, atol=1e-4, equal_nan=True)


def test_frame_count_sources():
    """The count the reader takes, on parameter sets written by hand (no file needed)."""
    from skelfix.io.c3d import _frame_count

    class P:
        def __init__(self, **v):
            self.values = {tuple(k.split("__")): np.asarray(x) for k, x in v.items()}

        def get(self, g, k, default=None):
            return self.values.get((g, k), default)

    per, off = 32, 1024
    raw = bytes(off) + b"\x01" * (per * 80_000)
    full = {"first": 1, "last": 65_535}
    i16 = np.array([-1], dtype=np.int64)              # int16 0xFFFF, as read
    # a floating POINT:FRAMES counts on its own
    assert _frame_count({**full, "params": P(POINT__FRAMES=np.array([75_000.0]))}, raw, off, per) == \
        (75_000, "POINT:FRAMES")
    # a float POINT:FRAMES that is not a number is no count (the header's is used)
    assert _frame_count({"first": 1, "last": 500, "params": P(POINT__FRAMES=np.array([np.nan]))}, raw, off, per) \
        == (500, "header")
    # LONG_FRAMES before the data section; a count past the file is kept (the caller says truncated)
    assert _frame_count({**full, "params": P(POINT__FRAMES=i16, POINT__LONG_FRAMES=np.array([70_000.0]))},
                        raw, off, per) == (70_000, "POINT:LONG_FRAMES")
    assert _frame_count({**full, "params": P(POINT__FRAMES=i16, POINT__LONG_FRAMES=np.array([90_000.0]))},
                        raw, off, per)[0] == 90_000
    # without those, the data section; with a header below 65535, the header alone
    assert _frame_count({**full, "params": P(POINT__FRAMES=i16)}, raw, off, per) == (80_000, "data section")
    padded = bytes(off) + b"\x01" * (per * 70_001) + bytes(480)   # zeros to the block end: not frames
    assert _frame_count({**full, "params": P(POINT__FRAMES=i16)}, padded, off, per) == (70_001, "data section")
    assert _frame_count({"first": 1, "last": 500, "params": P(POINT__FRAMES=np.array([500]))}, raw, off, per) \
        == (500, "header")
