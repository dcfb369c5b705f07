"""Issue 12, the one-hour take: the lean paths (in-place constraint, the fill set aside during the
expected-error pass, block-wise Azure CSV reading, streamed CSV writers) give the same bytes as the
plain ones, and never touch the caller's input.

Memory itself is measured by ``benchmarks/long_take.py`` (figures in docs/benchmarks.md, "Long
takes"), not asserted here; ``test_repair_memory_in_proportion`` (slow) has a generous bound that
fails when a take-sized copy comes back.

Run ``python tests/test_long_take.py`` to print the digests of ``test_outputs_unchanged_on_a_real_take``
after a deliberate change of the repair's results.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import skelfix
from conftest import shared
from skelfix import Motion, detect
from skelfix.calibrate import median_bone_lengths
from skelfix.constrain import bone_lengths, length_stats, unfilled_lengths
from skelfix.filling import fill, get_method
from skelfix.io import _common as io_common
from skelfix.io import azure_csv
from skelfix.motion import observed_mask, take_frames
from skelfix.pipeline import expected_errors, repair

SQUAT = ("azure_kinect", "sevivi", "squatting.csv.gz")

#: sha256 (first 16 hex digits) of the default ``skelfix repair`` of the squat take, made with the
#: code before the issue-12 memory work (main at 46292af, issue 10's kept samples constrained and
#: its expected error included) and unchanged by it (the same digests from the merged code);
#: regenerated for issue 10's chain solve of the constraint (branch chain), which changes the
#: constrained values on purpose, and again for its edge fade and smoothing in time (branch
#: constrain); the report's again for issue 10's expected error (branch err-honest: the shorter
#: pseudo-gaps, the noise floors); the JSON digests round floats to 1e-9 (``_norm``: the last bits
#: differ between CPUs)
DIGESTS = {"r.json": "8f36388e9deccf52", "r.csv": "083a7fa4fd134b51", "r.bvh": "1debdb5744dc722e",
           "rep.json": "6997d271950790fd"}


def _norm(obj: object) -> object:
    """A report or skelfix JSON without what depends on the machine or the hour (paths, times).

    Floats are rounded to 1e-9 (a nanometre of position, the precision of the CSV output): the JSON
    holds every float's shortest repr, and numpy's vectorised maths (exp, log, power, reductions)
    differs in the last bits between CPUs, which changed the digest from one machine to another.
    """
    if isinstance(obj, float):
        return round(obj, 9)
    if isinstance(obj, dict):
        return {k: _norm(v) for k, v in obj.items()
                if k not in ("at", "source", "input", "output", "skelfix_version", "source_original")}
    if isinstance(obj, list):
        return [_norm(v) for v in obj]
    return obj


def _digest(path: Path) -> str:
    data = (json.dumps(_norm(json.loads(path.read_text())), sort_keys=True).encode()
            if path.suffix == ".json" else path.read_bytes())
    return hashlib.sha256(data).hexdigest()[:16]


def _outputs(src: Path, out: Path) -> dict[str, str]:
    got = {}
    for name in ("r.json", "r.csv", "r.bvh"):
        rep = out / "rep.json"
        subprocess.run([sys.executable, "-m", "skelfix", "repair", str(src), "-o", str(out / name),
                        "--report", str(rep), "--quiet"], check=True)
        got[name] = _digest(out / name)
        got["rep.json"] = _digest(rep)
    return got


def test_outputs_unchanged_on_a_real_take(tmp_path):
    got = _outputs(shared(*SQUAT), tmp_path)
    assert got == DIGESTS, ("the default repair's output changed; if that is deliberate, print the "
                            "new digests with `python tests/test_long_take.py`")


def _masked_fill(m: Motion) -> tuple[Motion, Motion]:
    flags = detect.find_problems(m, reasons=["missing", "low_confidence"])
    masked = detect.mask(m, flags, reasons=["missing", "low_confidence"])
    return masked, fill(masked, method="dsra", max_gap_s=1.0)


def test_in_place_constraint_and_lengths_match_the_copying_ones():
    m = skelfix.read(shared(*SQUAT))
    masked, filled = _masked_fill(m)
    assert filled.filled.any()
    # the lengths without a copy of the positions = the old formula on a NaN'd copy (long and short)
    for mm in (filled, take_frames(filled, slice(0, 400))):
        pos = np.array(mm.positions, copy=True)
        pos[~observed_mask(mm) | np.asarray(mm.filled)] = np.nan
        np.testing.assert_array_equal(unfilled_lengths(mm), median_bone_lengths(pos, mm.skeleton.parents))
    lengths = unfilled_lengths(filled)
    before = np.array(filled.positions, copy=True)
    copied = bone_lengths(filled, lengths=lengths)
    np.testing.assert_array_equal(filled.positions, before)        # the default copies
    mine = filled.replace(positions=np.array(filled.positions, copy=True))
    theirs = mine.positions
    inplace = bone_lengths(mine, lengths=lengths, in_place=True)
    assert inplace.positions is theirs                               # no second array
    np.testing.assert_array_equal(inplace.positions, copied.positions)
    assert inplace.history[-1]["params"]["n_moved"] == copied.history[-1]["params"]["n_moved"] > 0
    moved = ((copied.positions != before) & ~(np.isnan(copied.positions) & np.isnan(before))).any(axis=2)
    assert copied.history[-1]["params"]["n_moved"] == int(moved.sum())
    # a view is not written into: it falls back to a copy
    view = Motion(positions=before[:], time=filled.time, skeleton=filled.skeleton,
                  confidence=filled.confidence, filled=filled.filled)
    np.testing.assert_array_equal(bone_lengths(view, lengths=lengths, in_place=True).positions,
                                  copied.positions)


def test_expected_errors_with_source_are_the_same_and_consume_only_the_masked_copy():
    m = skelfix.read(shared(*SQUAT))
    masked, filled = _masked_fill(m)
    wrote = np.isnan(masked.positions[..., 0]) & ~np.isnan(filled.positions[..., 0])
    fm = get_method("dsra")
    lengths = unfilled_lengths(filled)
    stats = length_stats(filled.positions, wrote, filled.skeleton, lengths, filled.time)
    given: list[bool] = []   # per pseudo-gap fill: was the method handed masked's own array?

    class Spy:
        def fill_array(self, pos, *a, **k):
            given.append(np.shares_memory(pos, masked.positions))
            return fm.fill_array(pos, *a, **k)

    plain = expected_errors(masked, wrote, fm, lengths=lengths, stats=stats)
    assert plain == expected_errors(masked, wrote, Spy(), lengths=lengths, stats=stats)
    keep = np.array(masked.positions, copy=True)
    # a copy without source, one call per ring of pseudo-gaps (one ring by default)
    assert plain and given == [False]
    m_in = np.array(m.positions, copy=True)
    lean = expected_errors(masked, wrote, Spy(), lengths=lengths, stats=stats, source=m)
    assert lean == plain
    assert given == [False, True]                                      # masked's array was the scratch
    np.testing.assert_array_equal(m.positions, m_in)                  # the source is never written
    np.testing.assert_array_equal(masked.positions, keep)             # and masked is put back
    assert not masked.positions.flags.writeable


def test_span_speeds_at_the_needed_frames_equal_the_whole_take_steps():
    from skelfix.expected_error import _Spans

    m = skelfix.read(shared(*SQUAT))
    masked, _ = _masked_fill(m)
    views = _Spans(masked.positions, masked.time, masked.skeleton.parents)
    rng = np.random.default_rng(0)
    n = masked.n_frames
    a = rng.integers(0, n, 400)
    b = np.minimum(a + rng.integers(1, 40, 400), n)
    a[:3], b[:3] = (0, 1, n - 5), (3, n, n)                          # the take's edges
    joint = rng.integers(0, masked.n_joints, 400)
    # the old formula: every frame step of the take, then looked up
    step = np.linalg.norm(np.diff(masked.positions, axis=0), axis=2) / np.diff(masked.time)[:, None]
    got = []
    for i0 in (a - 2, b):
        ok = (i0 >= 0) & (i0 + 1 < n)
        got.append(np.where(ok, step[np.clip(i0, 0, n - 2), joint], np.nan))
    both = np.stack(got)
    fin = np.isfinite(both)
    with np.errstate(invalid="ignore", divide="ignore"):
        want = np.where(fin.any(axis=0), np.where(fin, both, 0.0).sum(axis=0) / fin.sum(axis=0), np.nan)
    have = views.speeds(joint, a, b)
    assert np.isnan(have).any() and np.isfinite(have).sum() > 300
    np.testing.assert_array_equal(have, want)


def test_fill_with_source_is_the_same_and_never_writes_the_source():
    m = skelfix.read(shared(*SQUAT))
    masked, filled = _masked_fill(m)
    m_in = np.array(m.positions, copy=True)
    flags = detect.find_problems(m, reasons=["missing", "low_confidence"])
    again = detect.mask(m, flags, reasons=["missing", "low_confidence"])
    lean = fill(again, method="dsra", max_gap_s=1.0, source=m)
    np.testing.assert_array_equal(lean.positions, filled.positions)
    np.testing.assert_array_equal(lean.filled, filled.filled)
    np.testing.assert_array_equal(m.positions, m_in)
    # the source itself is never the scratch array
    same = fill(masked, method="linear", source=masked)
    np.testing.assert_array_equal(same.positions, fill(masked, method="linear").positions)


@pytest.mark.parametrize("reasons", [None, "all", ()])
def test_repair_leaves_its_input_alone(reasons):
    m = skelfix.read(shared(*SQUAT))
    pos, conf = np.array(m.positions, copy=True), np.array(m.confidence, copy=True)
    out, rep = repair(m, reasons=reasons)
    np.testing.assert_array_equal(m.positions, pos)
    np.testing.assert_array_equal(m.confidence, conf)
    assert not np.shares_memory(out.positions, m.positions) or rep.totals["masked"] == 0


def test_azure_blocks_read_like_the_line_by_line_path(monkeypatch):
    monkeypatch.setattr(io_common, "_CSV_BLOCK", 50_000)      # many blocks
    src = shared(*SQUAT)
    fast = skelfix.read(src)
    monkeypatch.setattr(azure_csv, "_fast_arrays", lambda *a, **k: None)
    slow = skelfix.read(src)
    for a, b in ((fast.positions, slow.positions), (fast.confidence, slow.confidence),
                 (fast.time, slow.time)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("bad, message", [("inf", "an infinite value"),
                                          ("7", "confidence level 7 is not 0, 1, 2 or 3")])
def test_azure_blocks_name_the_bad_line(tmp_path, monkeypatch, bad, message):
    monkeypatch.setattr(io_common, "PANDAS_MIN_BYTES", 0)     # the fast path on a small file
    monkeypatch.setattr(io_common, "_CSV_BLOCK", 4096)
    lines = gzip.decompress(shared(*SQUAT).read_bytes()).decode().splitlines()[:60]
    cells = lines[40].split(";")
    cells[2 if bad == "7" else 3] = bad                         # PELVIS (c) or (x) of line 41
    lines[40] = ";".join(cells)
    p = tmp_path / "bad.csv"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(skelfix.FileFormatError, match=r"line 41") as e:
        skelfix.read(p)
    assert message in str(e.value)


def test_streamed_azure_csv_is_the_one_shot_text(tmp_path):
    r, _ = repair(skelfix.read(shared(*SQUAT)))
    w = skelfix.read(shared("azure_kinect", "sevivi", "walking.csv.gz"))
    azure_csv.write_azure_csv(r, tmp_path / "a.csv")
    azure_csv.write_azure_csv(r, tmp_path / "a.csv.gz")
    text = (tmp_path / "a.csv").read_bytes()
    assert (tmp_path / "a.csv.gz").read_bytes() == gzip.compress(text, mtime=0)
    head, *rows = text.decode().splitlines()
    assert len(rows) == r.n_frames and rows[0].split(";")[:2] == [str(int(round(r.time[0] * 1e6))), "1"]
    # two bodies: interleaved by time stamp, then body; each reads back as written
    w2 = w.replace(meta={**dict(w.meta), "body_id": 7})
    azure_csv.write_azure_csv([w2, r], tmp_path / "ab.csv")
    rows = (tmp_path / "ab.csv").read_text().splitlines()[1:]
    keys = [(int(x.split(";")[0]), x.split(";")[1] != "7") for x in rows]
    assert keys == sorted(keys) and len(rows) == r.n_frames + w.n_frames
    back = {b.meta["body_id"]: b for b in skelfix.read(tmp_path / "ab.csv")}
    np.testing.assert_allclose(back[7].positions, w.positions, atol=1e-9)


@pytest.mark.slow
def test_repair_memory_in_proportion():
    """The traced peak of a 10-minute repair above its input (dsra, with the expected-error pass):
    66 MB, 5.0x the 13 MB positions array on the memory branch, 53.5 MB (4.06x) after its merge with
    the measured-once length statistics (9b52cd9); 104 MB (7.9x) before the memory work. Bound 4x + 40 MB (93 MB): one
    take-sized copy coming back (masked, filled and constrained held together) exceeds it."""
    m = skelfix.read(shared(*SQUAT))
    n = 18000
    reps = -(-n // m.n_frames)
    big = Motion(positions=np.concatenate([m.positions] * reps)[:n], time=np.arange(n) / 30.0,
                 skeleton=m.skeleton, confidence=np.concatenate([m.confidence] * reps)[:n])
    size = big.positions.nbytes
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        out, _ = repair(big)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    print(f"repair of {n} frames: traced peak {peak / 2**20:.1f} MB above the input, "
          f"{peak / size:.2f}x the positions array ({size / 2**20:.1f} MB)")
    assert out.filled.any()
    assert peak < 4 * size + (40 << 20)


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        print(_outputs(shared(*SQUAT), Path(d)))
