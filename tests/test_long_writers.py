"""Issue 12, the hour in every output format: the BVH writer solves and writes its joint rotations a
block of frames at a time and the C3D writer writes its point records itself after ezc3d wrote the
header and parameters; both files must be byte for byte the one-shot ones (one block of every frame,
ezc3d writing every frame) for takes longer than a block, with joints that appear late, gaps that
cross block edges and a joint that is never seen.

Memory is measured by ``benchmarks/long_take.py`` (docs/benchmarks.md), not asserted here.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

import skelfix
from conftest import shared
from skelfix import Motion, joint_rotations
from skelfix.io.bvh_writer import write_bvh

SQUAT = ("azure_kinect", "sevivi", "squatting.csv.gz")


def _tiled(n: int, *, holes: bool) -> Motion:
    m = skelfix.read(shared(*SQUAT))
    reps = -(-n // m.n_frames)
    pos = np.concatenate([m.positions] * reps)[:n]
    if holes:
        pos[:700, 7] = np.nan          # first seen after the first blocks
        pos[:250, 0] = np.nan          # the root too
        pos[300:420, 3] = np.nan       # a gap across block edges
        pos[:, 30] = np.nan            # never seen
        pos[n - 5:, 12] = np.nan       # lost at the end
    conf = np.concatenate([m.confidence] * reps)[:n]
    return Motion(positions=pos, time=1.5 + np.arange(n) / 30.0, skeleton=m.skeleton, confidence=conf)


@pytest.fixture(scope="module")
def takes() -> dict[str, Motion]:
    return {"plain": _tiled(1500, holes=False), "holes": _tiled(1500, holes=True)}


@pytest.mark.parametrize("kw", [{}, {"lengths": "exact"}, {"rest": "first", "rotation_order": "XYZ", "units": "cm"},
                                {"twist_share": 0.0}])
@pytest.mark.parametrize("which", ["plain", "holes"])
def test_bvh_in_blocks_is_the_one_shot_file(tmp_path, takes, which, kw):
    m = takes[which]
    write_bvh(m, tmp_path / "one.bvh", block=m.n_frames, **kw)
    write_bvh(m, tmp_path / "blocks.bvh", block=97, **kw)
    one = (tmp_path / "one.bvh").read_bytes()
    assert (tmp_path / "blocks.bvh").read_bytes() == one
    assert one.count(b"\n") > m.n_frames


def test_solve_blocks_are_the_frames_of_solve(takes):
    m = takes["holes"]
    whole = joint_rotations.solve(m, lengths="exact")
    parts = list(joint_rotations.solve_blocks(m, block=128, lengths="exact"))
    # joint 7 is first usable at frame 700 (its hold starts there): the first block reaches past it
    assert len(parts[0].time) == 768 and all(len(p.time) == 128 for p in parts[1:-1])
    for name in ("local", "root_position", "translations", "time"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in parts]), getattr(whole, name))
    for p in parts:
        np.testing.assert_array_equal(p.offsets, whole.offsets)
    with pytest.raises(skelfix.ParameterError, match="block"):
        joint_rotations.solve_blocks(m, block=0)


def test_unwrap_in_blocks_is_numpy_unwrap():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(scale=120.0, size=(1000, 4)), axis=0) % 360.0 - 180.0
    x[500] = x[499] + 180.0                                   # the boundary case numpy resolves by sign
    want = np.unwrap(x, period=360.0, axis=0)
    u = joint_rotations.Unwrap(360.0)
    got = np.concatenate([u(x[a:a + 77]) for a in range(0, len(x), 77)])
    np.testing.assert_array_equal(got, want)
    assert np.abs(np.diff(got, axis=0)).max() <= 180.0


@pytest.mark.parametrize("which", ["plain", "holes"])
@pytest.mark.parametrize("axes", ["y-up", "tracker"])
def test_c3d_streamed_is_the_ezc3d_file(tmp_path, takes, which, axes):
    pytest.importorskip("ezc3d")
    m = takes[which]
    skelfix.write(m, tmp_path / "ez.c3d", axes=axes, block=None)      # ezc3d writes every frame
    skelfix.write(m, tmp_path / "ours.c3d", axes=axes, block=100)     # 15 blocks
    ez = (tmp_path / "ez.c3d").read_bytes()
    assert (tmp_path / "ours.c3d").read_bytes() == ez
    back = skelfix.read(tmp_path / "ours.c3d")
    assert back.meta["c3d_reader"] == "ezc3d" and back.n_frames == m.n_frames
    np.testing.assert_array_equal(np.isnan(back.positions), np.isnan(m.positions))
    np.testing.assert_allclose(back.positions, m.positions, atol=1e-4, equal_nan=True)


def test_c3d_frame_counts_past_16_bits(tmp_path):
    """The fields that count frames saturate (and ROTATION:DATA_START wraps) as ezc3d writes them."""
    pytest.importorskip("ezc3d")
    sk = skelfix.Skeleton.generic("two", ["a", "b"], [-1, 0])
    n = 70_000
    pos = np.zeros((n, 2, 3))
    pos[:, 1, 0] = np.arange(n) / n
    pos[10:20, 1] = np.nan
    m = Motion(positions=pos, time=np.arange(n) / 100.0, skeleton=sk)
    skelfix.write(m, tmp_path / "ez.c3d", block=None)
    skelfix.write(m, tmp_path / "ours.c3d", block=4096)
    ours = (tmp_path / "ours.c3d").read_bytes()
    assert ours == (tmp_path / "ez.c3d").read_bytes()
    assert struct.unpack("<H", ours[8:10])[0] == 0xFFFF


def test_bad_block_is_refused(tmp_path, takes):
    m = takes["plain"]
    with pytest.raises(skelfix.ParameterError, match="block"):
        write_bvh(m, tmp_path / "a.bvh", block=0)
    pytest.importorskip("ezc3d")
    with pytest.raises(skelfix.ParameterError, match="block"):
        skelfix.write(m, tmp_path / "a.c3d", block=-1)
