"""Azure Kinect semicolon CSV (the HPI / PyMoCapViewer / sevivi exporter), plain or ``.csv.gz``.

Layout (one line per frame and body)::

    timestamp;body_idx;PELVIS (c);PELVIS (x);PELVIS (y);PELVIS (z);SPINE_NAVEL (c);...
    333500;1;2;44.451725;85.544258;2215.282715;2;...

* ``timestamp`` in microseconds (device time stamp), ``body_idx`` the tracked body id;
* per joint ``(c)`` confidence level 0 NONE, 1 LOW, 2 MEDIUM (3 HIGH is accepted), then
  ``(x)``, ``(y)``, ``(z)`` in millimetres, depth-camera frame (x right, y down, z forward).

Reading gives one :class:`~skelfix.Motion` per body id (a list when there are several), in metres,
with confidence 0 / 0.5 / 1.0 (/1.0). Joint names are matched to the 32-joint
``azure_kinect`` skeleton (the older ``SPINE_NAVAL`` spelling is accepted); a file with other
joint names reads onto a generic skeleton of those names.

The same module reads two sibling layouts of the PyMoCapViewer example data:

* ``*_orientations.csv``: ``(w) (x) (y) (z)`` quaternions per joint; :func:`read` refuses it (it
  holds no positions), :func:`read_orientations` returns the quaternions;
* a marker CSV with only ``NAME (x);NAME (y);NAME (z)`` columns and no time column (the Vicon
  export ``vicon.csv``): read as a marker set with no hierarchy; the rate is the ``fps`` option
  (default 100 Hz, the PyMoCapViewer convention, recorded as ``meta['fps_assumed']``).

Time stamps: exact duplicates (a frame written twice: the same time stamp and the same values) are
dropped and their line numbers kept in ``meta['duplicate_lines_dropped']`` (the command line says so
on stderr); two *different* rows of one body with the same time stamp are an error naming both
lines, and a time stamp that goes backwards is an error naming the line.
Dropped sensor frames keep their real time stamps: no frames are invented.
"""

from __future__ import annotations

import re
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._errors import FileFormatError, ParameterError
from ..atomic import atomic_write
from ..motion import Motion
from ..skeleton import Skeleton
from ..skeletons import get as get_skeleton
from . import FormatSpec, register
from ._common import (
    MAX_LINE_CHARS,
    base_meta,
    check_finite_or_nan,
    check_plausible,
    clean_time,
    looks_binary,
    parse_csv_bytes,
    parse_floats,
    parse_table,
    read_bytes,
    read_lines,
)

__all__ = ["read_azure_csv", "write_azure_csv", "read_orientations"]

_COL = re.compile(r"^\s*(.+?)\s*\(([a-z])\)\s*$")
_CONF_LEVELS = np.array([0.0, 0.5, 1.0, 1.0])


def _sniff(head: bytes) -> bool:
    first = head.split(b"\n", 1)[0]
    return first.count(b";") >= 3 and (b" (c)" in first or b"(x);" in first or b" (w)" in first)


def _header(path: Path, line: str) -> tuple[list[str], list[tuple[str, str]], int, int]:
    """Split the header into joint columns: returns (names, [(joint, comp)], t_col, body_col)."""
    cells = line.rstrip(";").split(";")
    t_col = body_col = -1
    cols: list[tuple[str, str]] = []
    for k, c in enumerate(cells):
        s = c.strip()
        if s.lower() == "timestamp":
            t_col = k
            cols.append(("", "t"))
            continue
        if s.lower() in ("body_idx", "body_id"):
            body_col = k
            cols.append(("", "b"))
            continue
        m = _COL.match(s)
        if not m:
            raise FileFormatError(
                path, f"header cell {s[:40]!r} is not 'JOINT (c|x|y|z)'", where=f"line 1, column {k + 1}",
                fix="this is not an Azure Kinect semicolon CSV; check the file or pass format=...",
            )
        cols.append((m.group(1), m.group(2)))
    return cells, cols, t_col, body_col


def _joint_layout(path: Path, cols: Sequence[tuple[str, str]], comps: str) -> tuple[list[str], dict[str, list[int]]]:
    """Joint names in file order and, per component letter, the column of each joint."""
    joints: list[str] = []
    where: dict[str, dict[str, int]] = {}
    for k, (j, c) in enumerate(cols):
        if c in "tb":
            continue
        if j not in where:
            joints.append(j)
            where[j] = {}
        if c in where[j]:
            raise FileFormatError(path, f"column {j} ({c}) appears twice", where=f"line 1, column {k + 1}",
                                  fix="remove the duplicate column")
        where[j][c] = k
    out: dict[str, list[int]] = {}
    for c in comps:
        lst = []
        for j in joints:
            if c not in where[j]:
                raise FileFormatError(path, f"joint {j} has no ({c}) column", where="line 1",
                                      fix=f"every joint needs {', '.join('(' + x + ')' for x in comps)} columns")
            lst.append(where[j][c])
        out[c] = lst
    return joints, out


def _skeleton_for(joints: Sequence[str]) -> tuple[Skeleton, list[int]]:
    """The azure skeleton when the names are its 32 joints, else a generic marker skeleton.

    Returns the skeleton and, per skeleton joint, the file joint index.
    """
    sk = get_skeleton("azure_kinect")
    try:
        idx = [sk.index(j) for j in joints]
    except Exception:  # noqa: BLE001 - not all names are azure joints
        idx = []
    if len(idx) == sk.n_joints and sorted(idx) == list(range(sk.n_joints)):
        order = [0] * sk.n_joints
        for file_j, skel_j in enumerate(idx):
            order[skel_j] = file_j
        return sk, order
    return Skeleton.generic("markers", list(joints)), list(range(len(joints)))


def _fast_header(raw: bytes) -> tuple[str, int] | None:
    """The header line and where the body starts, or None (then the file is read line by line)."""
    if looks_binary(raw[:65536]):
        return None
    nl = raw.find(b"\n")
    if nl < 0 or nl > MAX_LINE_CHARS:
        return None
    try:
        return raw[:nl].decode("utf-8-sig").rstrip("\r"), nl + 1
    except UnicodeDecodeError:
        return None


def _fast_arrays(path: Path, raw: bytes, start: int, ncols: int, file_cols: dict[str, list[int]],
                 keep: list[int], has_conf: bool, joints: Sequence[str],
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64]] | None:
    """Positions (m), confidence and the ``keep`` columns (time, body) parsed straight from the bytes,
    a block of lines at a time into the arrays themselves (no table of the whole file), or None
    (the caller reads line by line and names the bad line)."""
    n_lines = raw.count(b"\n", start) + (0 if raw.endswith(b"\n") else 1)
    nj = len(file_cols["x"])
    pos = np.empty((n_lines, nj, 3))
    conf = np.empty((n_lines, nj)) if has_conf else None
    kept = np.empty((n_lines, len(keep)))
    first_inf: list[int] = []
    first_bad: list[tuple[int, int, float]] = []

    def sink(r: int, block: NDArray[np.float64]) -> None:
        k = len(block)
        if not first_inf and np.isinf(block).any():
            first_inf.append(r + int(np.argwhere(np.isinf(block))[0][0]))
        for d, c in enumerate("xyz"):
            pos[r:r + k, :, d] = block[:, file_cols[c]]
        pos[r:r + k] /= 1000.0
        if conf is not None:
            lv = block[:, file_cols["c"]]
            ok = np.isin(lv, (0, 1, 2, 3))
            if not ok.all():
                if not first_bad:
                    f, j = np.argwhere(~ok)[0]
                    first_bad.append((r + int(f), int(j), float(lv[f, j])))
                lv = np.where(ok, lv, 0)
            conf[r:r + k] = _CONF_LEVELS[lv.astype(np.intp)]
        kept[r:r + k] = block[:, keep]

    if parse_csv_bytes(raw, ncols, ";", start=start, sink=sink) is None:
        return None
    if first_inf:
        raise FileFormatError(path, "an infinite value", where=f"line {first_inf[0] + 2}",
                              fix="the export is damaged; re-export it")
    check_plausible(path, pos, range(2, n_lines + 2), joints=joints)
    if first_bad:
        f, _j, v = first_bad[0]
        raise FileFormatError(
            path, f"confidence level {v:g} is not 0, 1, 2 or 3", where=f"line {f + 2}",
            fix="Azure Kinect confidence is 0 NONE, 1 LOW, 2 MEDIUM, 3 HIGH",
        )
    return pos, conf, kept


def _table(path: Path, lines: list[str], ncols: int) -> tuple[NDArray[np.float64], list[int]]:
    nums = [i for i in range(1, len(lines)) if lines[i].strip()]
    fast = parse_table([lines[i] for i in nums], ncols, ";")
    if fast is not None:
        line_no = [i + 1 for i in nums]
        check_finite_or_nan(path, fast, line_no)
        return fast, line_no
    rows: list[NDArray[np.float64]] = []
    line_no = []
    for i, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(";")
        if len(cells) == ncols + 1 and not cells[-1].strip():
            cells = cells[:-1]
        if len(cells) != ncols:
            cut = " (the file looks truncated)" if i == len(lines) else ""
            raise FileFormatError(
                path, f"{len(cells)} fields where the header has {ncols}{cut}", where=f"line {i}",
                fix="the file is damaged or cut short; re-export it or delete the incomplete line",
            )
        rows.append(parse_floats(path, cells, line=i))
        line_no.append(i)
    if not rows:
        raise FileFormatError(path, "the header is there but no frames follow", where="line 2",
                              fix="check that the recording finished")
    data = np.vstack(rows)
    check_finite_or_nan(path, data, line_no)
    return data, line_no


def _conf_from_levels(path: Path, c: NDArray[np.float64], line_no: Sequence[int]) -> NDArray[np.float64]:
    ok = np.isin(c, (0, 1, 2, 3))
    if not ok.all():
        r, j = np.argwhere(~ok)[0]
        raise FileFormatError(
            path, f"confidence level {c[r, j]:g} is not 0, 1, 2 or 3", where=f"line {line_no[r]}",
            fix="Azure Kinect confidence is 0 NONE, 1 LOW, 2 MEDIUM, 3 HIGH",
        )
    return _CONF_LEVELS[c.astype(np.intp)]


def read_azure_csv(path: str | Path, /, *, fps: float | None = None) -> Motion | list[Motion]:
    """Read an Azure Kinect semicolon CSV (``.csv`` or ``.csv.gz``).

    Parameters
    ----------
    path
        The file; never modified.
    fps
        Only for a marker CSV without time column (default 100 Hz); ignored otherwise.

    Returns
    -------
    Motion or list of Motion
        One per body id, ordered by id.

    Raises
    ------
    FileFormatError
        Bad header, wrong field count, non-numeric cell, time going backwards, or an
        orientations file (use :func:`read_orientations`).
    """
    p = Path(path)
    raw = read_bytes(p)
    head = _fast_header(raw)
    lines = None
    if head is None:
        lines = read_lines(p, what="an Azure Kinect CSV", raw=raw)
        header = lines[0]
    else:
        header = head[0]
    cells, cols, t_col, body_col = _header(p, header)
    comps = {c for _, c in cols}
    if "w" in comps:
        raise FileFormatError(
            p, "this is an Azure Kinect orientations file (quaternion columns), not positions",
            where="line 1",
            fix="read the sibling *_positions.csv; skelfix.io.azure_csv.read_orientations reads this one",
        )
    if {"x", "y"} <= comps and "z" not in comps:
        raise FileFormatError(
            p, "this is an Azure Kinect 2-D joint file (positions_2d: x, y pixel coordinates of each joint "
               "in the camera image, no depth), not 3-D positions", where="line 1",
            fix="skelfix repairs 3-D joint positions: read the sibling *_positions.csv (mm, camera space)",
        )
    has_conf = "c" in comps
    joints, colmap = _joint_layout(p, cols, "cxyz" if has_conf else "xyz")
    sk, order = _skeleton_for(joints)
    file_cols = {c: [colmap[c][k] for k in order] for c in colmap}
    keep_cols = [t_col] + ([body_col] if body_col >= 0 else []) if t_col >= 0 else []
    got = None
    if head is not None:
        got = _fast_arrays(p, raw, head[1], len(cells), file_cols, keep_cols, has_conf, sk.joints)
        if got is None:
            lines = read_lines(p, what="an Azure Kinect CSV", raw=raw)
    del raw
    if got is not None:
        pos, conf, data = got
        line_no: Any = range(2, len(pos) + 2)
        if t_col >= 0:
            t_col, body_col = 0, (1 if body_col >= 0 else -1)
    else:
        assert lines is not None
        data, line_no = _table(p, lines, len(cells))
        del lines
        pos = np.empty((len(data), len(order), 3))
        for k, c in enumerate("xyz"):
            pos[..., k] = data[:, file_cols[c]]
        pos /= 1000.0
        check_plausible(p, pos, line_no, joints=sk.joints)
        conf = _conf_from_levels(p, data[:, file_cols["c"]], line_no) if has_conf else None
        if t_col >= 0:
            data = data[:, keep_cols].copy()  # free the rest
            t_col, body_col = 0, (1 if body_col >= 0 else -1)
    device = "azure_kinect" if sk.name == "azure_kinect" else None
    fmt = "azure_csv"
    if t_col < 0:
        if fps is None:
            fps = 100.0
        if not fps > 0:
            raise ParameterError(f"The 'fps' parameter of read must be a float > 0. Got {fps!r} instead.")
        time = np.arange(len(data)) / float(fps)
        meta = base_meta(p, format=fmt, device=device, body_id=None, units="mm", fps=float(fps),
                         fps_assumed=True)
        return Motion(positions=pos, time=time, skeleton=sk, confidence=conf, meta=meta)
    bodies = data[:, body_col] if body_col >= 0 else np.zeros(len(data))
    motions = []
    for b in np.unique(bodies):
        sel = np.flatnonzero(bodies == b)
        t = data[sel, t_col] / 1e6
        lines_b = [line_no[k] for k in sel]
        keep, dropped = clean_time(p, t, lines_b, rows=None)
        if dropped:  # compare the copies' values (positions and confidence) with the frame they repeat
            rows = pos[sel].reshape(len(sel), -1)
            if conf is not None:
                rows = np.concatenate([rows, conf[sel]], axis=1)
            clean_time(p, t, lines_b, rows=rows)
        sel = sel[keep]
        bid: Any = int(b) if float(b).is_integer() else float(b)
        meta = base_meta(p, format=fmt, device=device, body_id=bid if body_col >= 0 else None,
                         units="mm", time_unit="us")
        if dropped:
            meta["duplicate_lines_dropped"] = dropped
        whole = len(sel) == len(pos)  # one body, nothing dropped: hand the arrays over without a copy
        bpos = pos if whole else pos[sel]
        bconf = conf if (whole or conf is None) else conf[sel]
        bpos.setflags(write=False)
        if bconf is not None:
            bconf.setflags(write=False)
        motions.append(Motion(
            positions=bpos, time=data[sel, t_col] / 1e6, skeleton=sk,
            confidence=bconf, meta=meta,
        ))
    return motions[0] if len(motions) == 1 else motions


def read_orientations(path: str | Path, /, *, body_id: int | None = None) -> NDArray[np.float64]:
    """Joint orientations of an Azure Kinect ``*_orientations.csv`` as ``(n_frames, n_joints, 4)`` wxyz.

    Joints are in ``azure_kinect`` skeleton order; frames in file order (exact duplicate time
    stamps dropped like :func:`read_azure_csv`, so frames line up with the positions file).

    Parameters
    ----------
    path
        The orientations file.
    body_id
        Which body, when the file has several.
    """
    p = Path(path)
    lines = read_lines(p, what="an Azure Kinect CSV")
    cells, cols, t_col, body_col = _header(p, lines[0])
    if "w" not in {c for _, c in cols}:
        raise FileFormatError(p, "no (w) quaternion columns: this is not an orientations file",
                              where="line 1", fix="give the *_orientations.csv file")
    joints, colmap = _joint_layout(p, cols, "wxyz")
    data, line_no = _table(p, lines, len(cells))
    _, order = _skeleton_for(joints)
    q = np.stack([data[:, [colmap[c][k] for k in order]] for c in "wxyz"], axis=-1)
    if body_col >= 0:
        ids = np.unique(data[:, body_col])
        if body_id is None:
            if len(ids) > 1:
                raise FileFormatError(p, f"the file has several bodies {ids.astype(int).tolist()}",
                                      fix="pass body_id=...")
            body_id = int(ids[0])
        sel = np.flatnonzero(data[:, body_col] == body_id)
        if not sel.size:
            raise FileFormatError(p, f"no body {body_id}", fix=f"use one of {ids.astype(int).tolist()}")
    else:
        sel = np.arange(len(data))
    if t_col >= 0:
        keep, _ = clean_time(p, data[sel, t_col] / 1e6, [line_no[k] for k in sel])
        sel = sel[keep]
    return q[sel]


def _levels(conf: NDArray[np.float64] | None, pos: NDArray[np.float64]) -> NDArray[np.int8]:
    # int8, filled in place: no take-sized int64 temporaries on a long take
    lv = np.full(pos.shape[:2], 2, dtype=np.int8)
    if conf is not None:
        lv[conf < 0.75] = 1
        lv[conf < 0.25] = 0
    lv[np.isnan(pos[..., 0])] = 0
    return lv


def _fmt(v: float) -> str:
    return "nan" if v != v else f"{v:.6f}"


#: lines per block of the streaming writer
_BLOCK = 4096


def _lines(motions: Sequence[Motion], bids: Sequence[Any], has_conf: bool) -> Any:
    """The data lines, a block at a time, ordered by time stamp then body (as a stable sort)."""
    ts = [np.rint(m.time * 1e6).astype(np.int64) for m in motions]
    lvs = [_levels(m.confidence, m.positions) for m in motions]
    key_t = np.concatenate(ts) if ts else np.zeros(0, dtype=np.int64)
    key_k = np.concatenate([np.full(m.n_frames, k) for k, m in enumerate(motions)])
    key_f = np.concatenate([np.arange(m.n_frames) for m in motions])
    order = np.lexsort((key_k, key_t))   # stable: frames of one body keep their order
    for a in range(0, order.size, _BLOCK):
        out = []
        for r in order[a:a + _BLOCK]:
            k, fi = int(key_k[r]), int(key_f[r])
            m, lv = motions[k], lvs[k]
            mm = m.positions[fi] * 1000.0
            parts = [str(int(ts[k][fi])), str(bids[k])]
            for ji in range(m.n_joints):
                if has_conf:
                    parts.append(str(int(lv[fi, ji])))
                parts += [_fmt(float(mm[ji, 0])), _fmt(float(mm[ji, 1])), _fmt(float(mm[ji, 2]))]
            out.append(";".join(parts) + "\n")
        yield "".join(out)


def write_azure_csv(motion: Motion | Sequence[Motion], path: str | Path, /) -> None:
    """Write the Azure Kinect semicolon CSV layout (mm, confidence levels 0/1/2, µs time stamps).

    Several motions are written as several bodies (``body_idx`` from ``meta['body_id']``, else
    1, 2, ...), interleaved by time. Missing joints are written as ``nan`` with level 0. A
    ``.gz`` suffix writes gzip. The lines are streamed to the file a block at a time.
    """
    p = Path(path)
    motions = [motion] if isinstance(motion, Motion) else list(motion)
    sk = motions[0].skeleton
    for m in motions:
        if m.skeleton != sk:
            raise ParameterError("write_azure_csv: all bodies must have the same skeleton.")
    header = ["timestamp", "body_idx"]
    has_conf = sk.name == "azure_kinect" or any(m.confidence is not None for m in motions)
    for j in sk.joints:
        header += ([f"{j} (c)"] if has_conf else []) + [f"{j} (x)", f"{j} (y)", f"{j} (z)"]
    used: set[Any] = set()
    bids = []
    for k, m in enumerate(motions):
        bid = m.meta.get("body_id")
        if bid is None or bid in used:
            bid = k + 1
            while bid in used:
                bid += 1
        used.add(bid)
        bids.append(bid)
    head = ";".join(header) + "\n"
    if p.name.lower().endswith(".gz"):
        # the bytes of gzip.compress(text, mtime=0) (zlib's gzip stream, level 9), streamed
        z = zlib.compressobj(9, zlib.DEFLATED, 31)
        with atomic_write(p, "wb") as fb:
            fb.write(z.compress(head.encode("ascii")))
            for block in _lines(motions, bids, has_conf):
                fb.write(z.compress(block.encode("ascii")))
            fb.write(z.flush())
    else:
        with atomic_write(p, "w", encoding="ascii", newline="") as fh:
            fh.write(head)
            for block in _lines(motions, bids, has_conf):
                fh.write(block)


register(FormatSpec(
    name="azure_csv",
    suffixes=(".csv", ".csv.gz"),
    description="Azure Kinect / Orbbec Femto semicolon CSV with per-joint confidence (mm, µs)",
    reader=read_azure_csv,
    writer=write_azure_csv,
    sniff=_sniff,
    priority=10,
))
