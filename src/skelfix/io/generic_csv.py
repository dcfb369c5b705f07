"""skelfix's simple wide CSV: one row per frame, comma-separated, metres.

Layout::

    # skelfix-csv 1; skeleton=azure_kinect; parents=-1 0 1 2 ...; body_id=1
    time_s,PELVIS_x,PELVIS_y,PELVIS_z,PELVIS_conf,SPINE_NAVEL_x,...
    0.3335,0.044451725,0.085544258,2.215282715,1.0,...

* line 1 (optional when reading): ``# skelfix-csv 1`` with the skeleton name, its parent indices
  (so a BVH or marker skeleton reads back as the same skeleton) and the body id;
* line 2: ``time_s`` then per joint ``<joint>_x``, ``_y``, ``_z`` and, when the motion has
  confidence, ``_conf`` (0-1), and, when skelfix repaired it, ``_status``: 0 measured (as the tracker
  gave it), 1 filled (written by skelfix), 2 kept unrepaired (flagged, could not be filled, the
  tracker's value kept; see ``skelfix repair --help``);
* an empty cell is a missing value (NaN).

Numbers are written with Python's shortest round-trip repr, so values read back exactly. A CSV
without the ``#`` line (e.g. made in a spreadsheet) reads too: its joint names select a tracker
skeleton when they are exactly that skeleton's joints, else a marker set without hierarchy.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._errors import FileFormatError, ParameterError
from ..atomic import atomic_write
from ..motion import Motion
from ..skeleton import Skeleton
from ..skeletons import get as get_skeleton
from ..skeletons import names as skeleton_names
from . import FormatSpec, register
from ._common import MAX_COORD_M, base_meta, check_plausible, clean_time, parse_floats, read_lines

__all__ = ["read_generic_csv", "write_generic_csv"]

# the _status column: 0 measured, 1 filled, 2 kept unrepaired
_STATUS = (0.0, 1.0, 2.0)
_STATUS_TXT = ("0", "1", "2")

_TAG = "# skelfix-csv"


def _sniff(head: bytes) -> bool:
    s = head.lstrip()
    return s.startswith(_TAG.encode()) or s.startswith(b"time_s,")


def _parse_tag(p: Path, line: str) -> dict[str, str]:
    out: dict[str, str] = {}
    parts = [x.strip() for x in line[len(_TAG):].split(";")]
    if not parts or parts[0] != "1":
        raise FileFormatError(p, f"skelfix-csv version {parts[0] if parts else '?'!r} is not supported",
                              where="line 1", fix="this skelfix reads version 1; upgrade skelfix")
    for part in parts[1:]:
        if "=" in part:
            k, v = part.split("=", 1)
            out[k.strip()] = v.strip()
    return out


def _skeleton(p: Path, joints: list[str], tag: dict[str, str]) -> Skeleton:
    name = tag.get("skeleton", "")
    parents = None
    if "parents" in tag:
        try:
            parents = [int(x) for x in tag["parents"].split()]
        except ValueError:
            raise FileFormatError(p, "parents= is not a list of integers", where="line 1",
                                  fix="write parents as space-separated indices, -1 for a root") from None
        if len(parents) != len(joints):
            raise FileFormatError(p, f"parents= lists {len(parents)} joints, the header {len(joints)}",
                                  where="line 1", fix="give one parent index per joint")
    cands = [name] if name in skeleton_names() else ([] if name else skeleton_names())
    for c in cands:
        sk = get_skeleton(c)
        if list(sk.joints) == joints and (parents is None or list(sk.parents) == parents):
            return sk
    try:
        return Skeleton.generic(name or "markers", joints, parents)
    except ValueError as e:
        raise FileFormatError(p, str(e), where="line 1", fix="correct the skeleton line") from None


def read_generic_csv(path: str | Path, /) -> Motion:
    """Read a skelfix wide CSV (see the module notes)."""
    p = Path(path)
    lines = read_lines(p, what="a CSV file")
    tag: dict[str, str] = {}
    k = 0
    if lines[0].startswith(_TAG):
        tag = _parse_tag(p, lines[0])
        k = 1
    if k >= len(lines):
        raise FileFormatError(p, "no column header after the skelfix-csv line", where="line 2",
                              fix="the file is truncated; re-export it")
    header = [h.strip() for h in lines[k].split(",")]
    if header[0] != "time_s":
        raise FileFormatError(p, f"the first column is {header[0][:30]!r}, not time_s", where=f"line {k + 1}",
                              fix="the header must be time_s,<joint>_x,<joint>_y,<joint>_z[,<joint>_conf],...")
    joints: list[str] = []
    cols: dict[str, dict[str, int]] = {}
    for c, h in enumerate(header[1:], start=1):
        base, _, comp = h.rpartition("_")
        if comp not in ("x", "y", "z", "conf", "status") or not base:
            raise FileFormatError(p, f"column {h[:40]!r} is not <joint>_x/_y/_z/_conf/_status",
                                  where=f"line {k + 1}, column {c + 1}", fix="rename the column")
        if base not in cols:
            joints.append(base)
            cols[base] = {}
        cols[base][comp] = c
    for j in joints:
        if not {"x", "y", "z"} <= set(cols[j]):
            raise FileFormatError(p, f"joint {j} lacks an _x, _y or _z column", where=f"line {k + 1}",
                                  fix="every joint needs _x, _y and _z")
    has_conf = any("conf" in cols[j] for j in joints)
    if has_conf and not all("conf" in cols[j] for j in joints):
        raise FileFormatError(p, "only some joints have a _conf column", where=f"line {k + 1}",
                              fix="give _conf for every joint or for none")
    rows, line_no = [], []
    for i, line in enumerate(lines[k + 1:], start=k + 2):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != len(header):
            cut = " (the file looks truncated)" if i == len(lines) else ""
            raise FileFormatError(p, f"{len(cells)} fields where the header has {len(header)}{cut}",
                                  where=f"line {i}", fix="the file is damaged or cut short; re-export it")
        rows.append(parse_floats(p, cells, line=i, names=header))
        line_no.append(i)
    if not rows:
        raise FileFormatError(p, "the header is there but no frames follow", where=f"line {k + 2}",
                              fix="check that the export finished")
    data = np.vstack(rows)
    if np.isinf(data).any():
        r = int(np.argwhere(np.isinf(data))[0][0])
        raise FileFormatError(p, "an infinite value", where=f"line {line_no[r]}", fix="use an empty cell for missing")
    keep, dropped = clean_time(p, data[:, 0], line_no)
    data = data[keep]
    sk = _skeleton(p, joints, tag)
    order = [joints.index(j) for j in sk.joints]
    pos = np.stack([data[:, [cols[joints[o]][c] for o in order]] for c in "xyz"], axis=-1)
    conf = None
    if has_conf:
        conf = data[:, [cols[joints[o]]["conf"] for o in order]]
        bad = np.isnan(conf) | (conf < 0) | (conf > 1)
        if bad.any():
            r = int(np.argwhere(bad)[0][0])
            raise FileFormatError(p, "a _conf value is empty or outside 0-1", where=f"line {line_no[keep[r]]}",
                                  fix="confidence must be a number in [0, 1]")
    filled = unrep = np.zeros(pos.shape[:2], dtype=bool)
    if any("status" in cols[j] for j in joints):
        if not all("status" in cols[j] for j in joints):
            raise FileFormatError(p, "only some joints have a _status column", where=f"line {k + 1}",
                                  fix="give _status for every joint or for none")
        stat = data[:, [cols[joints[o]]["status"] for o in order]]
        bad = ~np.isin(stat, _STATUS)
        if bad.any():
            r = int(np.argwhere(bad)[0][0])
            raise FileFormatError(p, "a _status value is not 0, 1 or 2", where=f"line {line_no[keep[r]]}",
                                  fix="0 = measured, 1 = filled, 2 = kept unrepaired")
        filled, unrep = stat == 1, stat == 2
    bid: Any = tag.get("body_id")
    if bid is not None:
        try:
            bid = int(bid)
        except ValueError:
            pass
    device = sk.name if sk.name in skeleton_names() else None
    meta = base_meta(p, format="generic_csv", device=device, body_id=bid, units="m")
    if not tag:  # no '# skelfix-csv' line: made elsewhere, so the unit is not certain (io/_units.py)
        meta["units_uncertain"] = True
    if dropped:
        meta["duplicate_lines_dropped"] = dropped
    # no coordinate beyond any capture volume (x1000 when the unit is not certain: a spreadsheet in mm)
    check_plausible(p, pos, joints=sk.joints, where="data row",
                    limit_m=MAX_COORD_M * (1000.0 if meta.get("units_uncertain") else 1.0))
    return Motion(positions=pos, time=data[:, 0], skeleton=sk, confidence=conf, meta=meta,
                  filled=filled, unrepaired=unrep)


def write_generic_csv(motion: Motion | Sequence[Motion], path: str | Path, /) -> None:
    """Write the wide CSV (one body; metres; empty cells for missing values)."""
    p = Path(path)
    if not isinstance(motion, Motion):
        raise FileFormatError(p, "the skelfix CSV holds one body",
                              fix="write one file per body, or use .json for several")
    bad = [j for j in motion.joints if "," in j or ";" in j or "\n" in j]
    if bad:
        raise ParameterError(f"write_generic_csv: joint names {bad} contain ',' or ';'; rename them.")
    tag = f"{_TAG} 1; skeleton={motion.skeleton.name}; parents={' '.join(map(str, motion.skeleton.parents))}"
    if motion.meta.get("body_id") is not None:
        tag += f"; body_id={motion.meta['body_id']}"
    filled, unrep = np.asarray(motion.filled), np.asarray(motion.unrepaired)
    status = None
    if filled.any() or unrep.any():   # the flags of a repair: one _status column per joint
        status = np.zeros(filled.shape, dtype=np.int8)
        status[filled] = 1
        status[unrep] = 2
    head = ["time_s"]
    for j in motion.joints:
        head += [f"{j}_x", f"{j}_y", f"{j}_z"] + ([f"{j}_conf"] if motion.confidence is not None else [])
        head += [f"{j}_status"] if status is not None else []
    pos = motion.positions
    conf = motion.confidence
    with atomic_write(p, "w", encoding="utf-8", newline="") as fh:
        fh.write(tag + "\n" + ",".join(head) + "\n")
        out: list[str] = []
        for fi in range(motion.n_frames):   # streamed a block of lines at a time (long takes)
            cells = [repr(float(motion.time[fi]))]
            for ji in range(motion.n_joints):
                x, y, z = pos[fi, ji]
                cells += ["", "", ""] if x != x else [repr(float(x)), repr(float(y)), repr(float(z))]
                if conf is not None:
                    cells.append(repr(float(conf[fi, ji])))
                if status is not None:
                    cells.append(_STATUS_TXT[status[fi, ji]])
            out.append(",".join(cells) + "\n")
            if len(out) == 4096:
                fh.writelines(out)
                out.clear()
        fh.writelines(out)


register(FormatSpec(
    name="generic_csv",
    suffixes=(".csv",),
    description="skelfix wide CSV (time_s, <joint>_x/_y/_z[/_conf], metres)",
    reader=read_generic_csv,
    writer=write_generic_csv,
    sniff=_sniff,
    priority=15,
))
