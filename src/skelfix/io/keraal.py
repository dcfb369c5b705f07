"""KERAAL text files: Kinect v2 skeletons and Vicon/ART rigid-target recordings.

Both are space-separated floats, one frame per line, no header, no time stamps
(``readme_files_format.txt`` of the KERAAL dataset):

* Kinect: 175 values = 25 joints × ``x y z qx qy qz qw``, Kinect SDK 2.0 JointType order,
  metres → the ``kinect_v2`` skeleton; default rate 30 Hz;
* Vicon: 119 values = 17 ART rigid targets × ``x y z qx qy qz qw`` in millimetres → a generic marker
  skeleton (no hierarchy) of the 17 target names; default rate 60 Hz (about twice the Kinect's
  frame count for the same trial; the dataset does not state it).

The rate is the ``fps`` option; the default is recorded as ``meta['fps_assumed']``. A Motion holds
positions only: read the quaternions (xyzw in the file) with :func:`read_keraal_orientations`.
A joint at exactly (0, 0, 0) reads as NaN.
There is no tracking state, so ``confidence`` is None.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .._errors import FileFormatError, ParameterError
from ..motion import Motion
from ..skeleton import Skeleton
from ..skeletons import get as get_skeleton
from . import FormatSpec, register
from ._common import (
    base_meta,
    block_lines,
    check_finite_or_nan,
    check_plausible,
    parse_floats,
    parse_table,
    read_bytes,
    read_lines,
    text_blocks,
)

__all__ = ["read_keraal", "read_keraal_orientations", "VICON_TARGETS"]

VICON_TARGETS = (
    "RightForearm", "LeftForearm", "RightArm", "LeftArm", "Chest", "RightThigh", "LeftThigh",
    "RightShoulder", "LeftShoulder", "RightHand", "LeftHand", "RightFoot", "LeftFoot", "Hips",
    "Head", "RightTibia", "LeftTibia",
)  # fmt: skip

_LAYOUTS = {175: "kinect", 119: "vicon"}


def _sniff(head: bytes) -> bool:
    first = head.split(b"\n", 1)[0].split()
    if len(first) not in _LAYOUTS:
        return False
    try:
        [float(x) for x in first]
    except ValueError:
        return False
    return True


def _table_blocks(p: Path, raw: bytes) -> tuple[NDArray[np.float64], str, list[int]] | None:
    """The fast path of :func:`_table` a block of lines at a time (no text, no list of every line):
    the same table and line numbers, or None (then :func:`_table` reads the lines and names the
    problem)."""
    cuts = text_blocks(raw)
    if cuts is None:
        return None
    table: NDArray[np.float64] | None = None
    line_no: list[int] = []
    rows = base = n0 = 0
    for cut in cuts:
        lines = block_lines(raw, cut)
        if lines is None:
            return None
        nums = [i for i in range(len(lines)) if lines[i].strip()]
        if nums:
            if table is None:
                n0 = len(lines[nums[0]].split())
                if n0 not in _LAYOUTS:
                    return None
                table = np.empty((raw.count(b"\n") + 1, n0))
            part = parse_table([lines[i] for i in nums], n0, None, size=len(raw))
            if part is None:
                return None
            table[rows:rows + len(part)] = part
            rows += len(part)
            line_no.extend(base + i + 1 for i in nums)
        base += len(lines)
    if table is None:
        return None
    out = table[:rows]
    check_finite_or_nan(p, out, line_no)
    return out, _LAYOUTS[n0], line_no


def _table(p: Path) -> tuple[NDArray[np.float64], str, list[int]]:
    raw = read_bytes(p)
    fast_blocks = _table_blocks(p, raw)
    if fast_blocks is not None:
        return fast_blocks
    lines = read_lines(p, what="a KERAAL text file", raw=raw)
    del raw
    nums = [i for i in range(len(lines)) if lines[i].strip()]
    if nums:
        n0 = len(lines[nums[0]].split())
        fast = parse_table([lines[i] for i in nums], n0, None) if n0 in _LAYOUTS else None
        if fast is not None:
            line_no = [i + 1 for i in nums]
            check_finite_or_nan(p, fast, line_no)
            return fast, _LAYOUTS[n0], line_no
    rows, line_no = [], []
    ncol = None
    for i, line in enumerate(lines, start=1):
        cells = line.split()
        if not cells:
            continue
        if ncol is None:
            if len(cells) not in _LAYOUTS:
                raise FileFormatError(p, f"{len(cells)} values per line; KERAAL Kinect files have 175 "
                                      "(25 x 7) and Vicon files 119 (17 x 7)", where=f"line {i}",
                                      fix="this is not a KERAAL file; check the file or pass format=...")
            ncol = len(cells)
        if len(cells) != ncol:
            cut = " (the file looks truncated)" if i == len(lines) else ""
            raise FileFormatError(p, f"{len(cells)} values where line 1 has {ncol}{cut}", where=f"line {i}",
                                  fix="the file is damaged or cut short; re-export it or delete the line")
        rows.append(parse_floats(p, cells, line=i))
        line_no.append(i)
    if ncol is None:
        raise FileFormatError(p, "the file is empty", fix="check that the export finished")
    data = np.vstack(rows)
    check_finite_or_nan(p, data, line_no)
    return data, _LAYOUTS[ncol], line_no


def read_keraal(path: str | Path, /, *, fps: float | None = None) -> Motion:
    """Read a KERAAL Kinect (25 joints, m) or Vicon (17 targets, mm) text file.

    Parameters
    ----------
    path
        The file; never modified.
    fps
        Frame rate; default 30 Hz (Kinect) or 60 Hz (Vicon), recorded as ``meta['fps_assumed']``.
    """
    if fps is not None and not (isinstance(fps, int | float) and fps > 0):
        raise ParameterError(f"The 'fps' parameter of read must be a float > 0. Got {fps!r} instead.")
    p = Path(path)
    data, kind, line_no = _table(p)
    n = len(data)
    j = data.reshape(n, -1, 7)
    if kind == "kinect":
        pos, sk, units, device, rate = j[..., :3].copy(), get_skeleton("kinect_v2"), "m", "kinect_v2", 30.0
    else:
        pos = j[..., :3] / 1000.0
        sk = Skeleton.generic("keraal_vicon", VICON_TARGETS)
        units, device, rate = "mm", "vicon_art", 60.0
    pos[(j[..., :3] == 0).all(axis=-1)] = np.nan
    check_plausible(p, pos, line_no, joints=sk.joints)
    assumed = fps is None
    rate = float(fps) if fps is not None else rate
    meta = base_meta(p, format="keraal", device=device, units=units, fps=rate, fps_assumed=assumed)
    return Motion(positions=pos, time=np.arange(n) / rate, skeleton=sk, meta=meta)


def read_keraal_orientations(path: str | Path, /) -> NDArray[np.float64]:
    """The per-joint quaternions of a KERAAL file as ``(n_frames, n_joints, 4)`` **wxyz**.

    All-zero quaternions (joints without orientation, e.g. Kinect leaf joints) are returned as NaN.
    """
    p = Path(path)
    data, _, _ = _table(p)
    q = data.reshape(len(data), -1, 7)[..., 3:]
    wxyz = np.concatenate([q[..., 3:4], q[..., :3]], axis=-1)
    wxyz[(wxyz == 0).all(axis=-1)] = np.nan
    return wxyz


register(FormatSpec(
    name="keraal",
    suffixes=(".txt", ".txt.gz"),
    description="KERAAL Kinect v2 (25 x x y z qx qy qz qw, m) or Vicon ART (17 targets, mm) text",
    reader=read_keraal,
    sniff=_sniff,
))
