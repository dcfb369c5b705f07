"""Kinect v1 CSV of the PRECOG dataset: 20 joints, no time stamps.

Layout::

    HipCenter; Spine; ShoulderCenter; Head; ...; FootRight
    0.1756747 -0.01422022 2.907105;0.1819479 0.04701282 2.967159;...;0

Line 1 holds the joint names separated by ``;`` (Kinect v1 NUI order); each following line is 20
``x y z`` fields (metres, camera space) separated by ``;``, then the integer action label. There are
no time stamps: time is ``arange(n) / fps`` with ``fps`` = 30 by default (the Kinect v1 rate,
``meta['fps_assumed']``). The action labels are kept as ``meta['labels']``. A joint at exactly
(0, 0, 0) has no position (the SDK writes zeros when it lost the body) and reads as NaN.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._errors import FileFormatError, ParameterError
from ..atomic import atomic_write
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

__all__ = ["read_kinect_v1_csv", "write_kinect_v1_csv"]


def _sniff(head: bytes) -> bool:
    cells = [c.strip() for c in head.split(b"\n", 1)[0].split(b";") if c.strip()]
    return len(cells) >= 2 and all(c.replace(b"_", b"").isalnum() and c[:1].isalpha() for c in cells)


def _fast(lines: Sequence[str], nj: int, *, first: int = 1, with_label: bool | None = None,
          size: int | None = None) -> tuple[np.ndarray, list[int], list[int], bool] | None:
    """The frames of ``lines[first:]`` parsed in one go when every line is regular (else None: the
    line-by-line path), their labels, line numbers (1-based in ``lines``) and whether a label ends
    each line (from the first frame unless given: the blocks after the first)."""
    nums = [i for i in range(first, len(lines)) if lines[i].strip()]
    if not nums or nj < 1:
        return None
    body = [lines[i].strip() for i in nums]
    if with_label is None:
        with_label = body[0].count(";") == nj
    triple = r"\s*[^\s;]+\s+[^\s;]+\s+[^\s;]+\s*"
    pat = re.compile(";".join([triple] * nj) + (r";\s*[-+]?\d{1,9}\s*" if with_label else ""))
    if not all(pat.fullmatch(ln) for ln in body):
        return None
    table = parse_table([ln.replace(";", " ") for ln in body], 3 * nj + int(with_label), None, size=size)
    if table is None:
        return None
    labels = table[:, -1].astype(np.int64).tolist() if with_label else [-1] * len(body)
    return table[:, :3 * nj].reshape(len(body), nj, 3).copy(), labels, [i + 1 for i in nums], with_label


def _fast_blocks(raw: bytes, cuts: list[tuple[int, int]], head: list[str],
                 nj: int) -> tuple[np.ndarray, list[int], list[int]] | None:
    """:func:`_fast` a block of lines at a time (``head``: the lines of the first block, header
    first): the same frames, labels and line numbers without the text or a list of every line."""
    pos = np.empty((raw.count(b"\n") + 1, nj, 3))
    labels: list[int] = []
    line_no: list[int] = []
    rows = base = 0
    with_label: bool | None = None
    for k, cut in enumerate(cuts):
        lines = head if k == 0 else block_lines(raw, cut)
        if lines is None:
            return None
        if any(ln.strip() for ln in lines[int(k == 0):]):
            got = _fast(lines, nj, first=int(k == 0), with_label=with_label, size=len(raw))
            if got is None:
                return None
            part, lab, num, with_label = got
            pos[rows:rows + len(part)] = part
            rows += len(part)
            labels.extend(lab)
            line_no.extend(base + i for i in num)
        base += len(lines)
    if not rows:
        return None
    return pos[:rows], labels, line_no


def read_kinect_v1_csv(path: str | Path, /, *, fps: float = 30.0) -> Motion:
    """Read a PRECOG Kinect v1 CSV.

    Parameters
    ----------
    path
        The file; never modified.
    fps
        The frame rate (the file has no time stamps); default 30 Hz.
    """
    if not (isinstance(fps, int | float) and fps > 0):
        raise ParameterError(f"The 'fps' parameter of read must be a float > 0. Got {fps!r} instead.")
    p = Path(path)
    data = read_bytes(p)
    # the frames a block of lines at a time when the file is plain ASCII text (no text of the whole
    # file, no list of all its lines); otherwise, or when a block is irregular, the lines
    cuts = text_blocks(data)
    head = block_lines(data, cuts[0]) if cuts else None
    raw: bytes | None = data
    del data
    lines: list[str] = head if head is not None and cuts is not None else []
    if head is None:
        lines, raw = read_lines(p, what="a Kinect v1 CSV", raw=raw), None
    names = [s.strip() for s in lines[0].split(";") if s.strip()]
    if len(names) <= 1 and "," in lines[0]:
        kg = lines[0].lstrip("\ufeff").lower().startswith("timestamp,hipcenterx")
        raise FileFormatError(
            p, "line 1 is a comma-separated header, not joint names separated by ';'", where="line 1",
            fix="this is not a PRECOG Kinect v1 CSV; "
                + ("its header is the Kinder-Gator Kinect v1 layout: pass format='kindergator_csv'"
                   if kg else "check the file or pass format=..."))
    ref = get_skeleton("kinect_v1")
    try:
        idx = [ref.index(n) for n in names]
    except Exception:  # noqa: BLE001
        idx = []
    if idx == list(range(ref.n_joints)):
        sk = ref
    else:
        if not names or any(" " in n for n in names):
            raise FileFormatError(p, "line 1 is not a list of joint names separated by ';'", where="line 1",
                                  fix="this is not a PRECOG Kinect v1 CSV; check the file or pass format=...")
        sk = Skeleton.generic("markers", names)
    nj = len(names)
    fast: tuple[np.ndarray, list[int], list[int]] | None = None
    if raw is not None and cuts is not None:
        fast = _fast_blocks(raw, cuts, lines, nj)
        if fast is None:
            lines = read_lines(p, what="a Kinect v1 CSV", raw=raw)
        raw = None
    else:
        one = _fast(lines, nj)
        fast = None if one is None else one[:3]
    rows: list[np.ndarray] = []
    labels: list[int] = []
    line_no: list[int] = []
    for i, line in enumerate(lines[1:] if fast is None else (), start=2):
        s = line.strip()
        if not s:
            continue
        cells = s.split(";")
        if not rows and (len(cells) not in (nj, nj + 1)
                         or any(len(c.split()) != 3 for c in cells[:nj])):
            # the first frame already does not fit: the layout is wrong, the file is not damaged
            raise FileFormatError(
                p, f"the first frame is not {nj} ';'-separated 'x y z' fields and a label "
                   f"(it has {len(cells)} ';'-fields)", where=f"line {i}",
                fix="this is not a PRECOG Kinect v1 CSV; check the file or pass format=...")
        if len(cells) not in (nj, nj + 1):
            cut = " (the file looks truncated)" if i == len(lines) else ""
            raise FileFormatError(p, f"{len(cells)} ';'-fields where the header names {nj} joints "
                                  f"(+ label){cut}", where=f"line {i}",
                                  fix="the file is damaged or cut short; re-export it or delete the line")
        vals = []
        for k, c in enumerate(cells[:nj]):
            xyz = c.split()
            if len(xyz) != 3:
                raise FileFormatError(p, f"joint {names[k]} has {len(xyz)} numbers, not 'x y z'",
                                      where=f"line {i}, field {k + 1}", fix="the file is damaged; re-export it")
            vals.append(parse_floats(p, xyz, line=i, first_col=3 * k + 1))
        rows.append(np.stack(vals))
        lab = cells[nj].strip() if len(cells) > nj else ""
        try:
            labels.append(int(lab) if lab else -1)
        except ValueError:
            raise FileFormatError(p, f"action label {lab[:20]!r} is not an integer", where=f"line {i}",
                                  fix="the file is damaged; re-export it") from None
        line_no.append(i)
    if fast is not None:
        pos, labels, line_no = fast
    elif not rows:
        raise FileFormatError(p, "the header is there but no frames follow", where="line 2",
                              fix="check that the recording finished")
    else:
        pos = np.stack(rows)
    check_finite_or_nan(p, pos.reshape(len(pos), -1), line_no)
    check_plausible(p, pos, line_no, joints=sk.joints)
    pos[(pos == 0).all(axis=-1)] = np.nan
    meta = base_meta(p, format="kinect_v1_csv", device="kinect_v1", units="m", fps=float(fps),
                     fps_assumed=True, labels=labels)
    return Motion(positions=pos, time=np.arange(len(pos)) / float(fps), skeleton=sk, meta=meta)


def write_kinect_v1_csv(motion: Motion | Sequence[Motion], path: str | Path, /) -> None:
    """Write the PRECOG layout (names line, ``x y z`` fields, label; missing joints as 0 0 0)."""
    p = Path(path)
    if not isinstance(motion, Motion):
        raise FileFormatError(p, "the Kinect v1 CSV holds one body", fix="write one Motion per file")
    labels = list(motion.meta.get("labels", ()))
    if len(labels) != motion.n_frames:
        labels = [0] * motion.n_frames
    pos = np.where(np.isnan(motion.positions), 0.0, motion.positions)
    out = ["; ".join(motion.joints) + "\n"]
    for f in range(motion.n_frames):
        fields = [" ".join(repr(float(v)) for v in pos[f, j]) for j in range(motion.n_joints)]
        out.append(";".join([*fields, str(int(labels[f]))]) + "\n")
    with atomic_write(p, "w", encoding="ascii", newline="") as fh:
        fh.writelines(out)


register(FormatSpec(
    name="kinect_v1_csv",
    suffixes=(".csv", ".csv.gz"),
    description="Kinect v1 PRECOG CSV (joint-name header, 'x y z' fields, action label; no time)",
    reader=read_kinect_v1_csv,
    writer=write_kinect_v1_csv,
    sniff=_sniff,
    priority=4,
))
