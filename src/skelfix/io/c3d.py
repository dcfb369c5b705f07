"""C3D marker files, through ``ezc3d`` (optional dependency: ``pip install 'skelfix[c3d]'``).

Reading: every 3-D point (POINT:LABELS, duplicates made unique with ``#2``...) becomes a joint of a
generic skeleton with no hierarchy (``skeleton.name == "markers"``); positions are converted from
POINT:UNITS (default mm) to metres; a point whose residual is negative (the standard's mark of an
invalid sample) or whose coordinates are not finite is missing (NaN). A point at exactly (0, 0, 0)
with a valid residual is kept as a point at the origin, so missing and zero stay distinct (files
from writers that mark gaps with zeros instead of a negative residual read as points at the origin).

Before ezc3d sees a file, its parameter section is walked strictly (:func:`check_parameter_section`)
and the frame counts are checked against the file size: a damaged section is a one-line error
naming the byte instead of a crash of the native parser. The rate is POINT:RATE (the header's rate when the parameter is
absent), ``meta['fps']``; time is ``arange(n) / rate`` (C3D has no time stamps).

Known-bad files: C3D writers in the wild break the standard (the c3d.org ``sample13`` files Dance and
golfswing store ANALOG:OFFSET as floats and POINT:DATA_START = 0; others have unknown parameter
types). ezc3d refuses those even with ``ignore_bad_formatting``; skelfix then reads the point data
with a small built-in reader of the C3D block layout (header, parameter section, float or
scaled-integer point records, analog samples skipped; Intel, DEC and MIPS processors), and records
``meta['c3d_reader'] = "skelfix"`` with ezc3d's complaint in ``meta['c3d_note']``. The built-in reader
is checked against ezc3d on the files ezc3d does read (tests). A file shorter than its header says
is reported as truncated.

Writing (ezc3d): points in millimetres, residual -1 for missing samples, POINT:RATE from the motion's
rate. Takes past the header's 16-bit frame range carry their count in TRIAL:ACTUAL_START_FIELD /
ACTUAL_END_FIELD and POINT:LONG_FRAMES, as the C3D standard says; the reader takes it from there.
ezc3d writes the header and the parameter section; skelfix then writes the point records a block of
frames at a time (the bytes ezc3d writes, without its copy of every frame; see
:func:`write_c3d`).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._errors import FileFormatError, MissingDependencyError, ParameterError, check_param
from ..atomic import atomic_path
from ..motion import Motion
from ..skeleton import Skeleton
from ..skeletons import get as get_skeleton
from ..skeletons import names as skeleton_names
from . import FormatSpec, register
from ._common import base_meta, check_plausible, read_bytes
from ._frame import output_flips, undo_frame

__all__ = ["read_c3d", "write_c3d", "read_c3d_builtin"]

_UNIT = {"mm": 0.001, "cm": 0.01, "m": 1.0, "dm": 0.1, "in": 0.0254, "inch": 0.0254}


def _ezc3d() -> Any:
    try:
        import ezc3d  # optional dependency: the c3d extra
    except ImportError:
        raise MissingDependencyError("ezc3d", "c3d", "Reading and writing C3D files") from None
    return ezc3d


def _sniff(head: bytes) -> bool:
    return len(head) >= 512 and head[1] == 0x50


# -- the built-in reader of the C3D block layout ------------------------------------------------
def _dec_to_ieee(raw: NDArray[np.uint8]) -> NDArray[np.float32]:
    """DEC (VAX F) floats, as stored by C3D 'DEC' processors, to IEEE float32."""
    b = raw.reshape(-1, 4)[:, [2, 3, 0, 1]].copy()
    v = b.view("<f4").reshape(-1) / 4.0
    return v.astype(np.float32)


class _Params:
    """The parameter section as ``{(GROUP, PARAM): value}``; unknown types are skipped."""

    def __init__(self, path: Path, buf: bytes, proc: int):
        self.path = path
        self.proc = proc
        self.values: dict[tuple[str, str], Any] = {}
        self._parse(buf)

    def _i16(self, b: bytes) -> int:
        return int(struct.unpack(">h" if self.proc == 86 else "<h", b)[0])

    def _floats(self, b: bytes) -> NDArray[np.float32]:
        a = np.frombuffer(b, dtype=np.uint8)
        if self.proc == 85:
            return _dec_to_ieee(a)
        return np.frombuffer(b, dtype=">f4" if self.proc == 86 else "<f4").astype(np.float32)

    def _parse(self, buf: bytes) -> None:
        groups: dict[int, str] = {}
        pending: list[tuple[int, str, Any]] = []
        k = 4
        while k + 2 <= len(buf):
            nlen = struct.unpack("b", buf[k:k + 1])[0]
            gid = struct.unpack("b", buf[k + 1:k + 2])[0]
            if nlen == 0:
                break
            nlen = abs(nlen)
            name = buf[k + 2:k + 2 + nlen].decode("latin-1").strip().upper()
            off_at = k + 2 + nlen
            if off_at + 2 > len(buf):
                break
            nxt = self._i16(buf[off_at:off_at + 2])
            body = off_at + 2
            if gid < 0:
                groups[-gid] = name
            else:
                try:
                    pending.append((gid, name, self._value(buf, body)))
                except (struct.error, ValueError, IndexError):
                    pass  # a parameter we cannot decode is not one we need
            if nxt <= 0:
                break
            k = off_at + nxt
        for gid, name, val in pending:
            self.values[(groups.get(gid, f"#{gid}"), name)] = val

    def _value(self, buf: bytes, at: int) -> Any:
        typ = struct.unpack("b", buf[at:at + 1])[0]
        nd = buf[at + 1]
        dims = list(buf[at + 2:at + 2 + nd])
        at += 2 + nd
        count = int(np.prod(dims)) if dims else 1
        size = {-1: 1, 1: 1, 2: 2, 4: 4}.get(typ)
        if size is None:
            raise ValueError("unknown parameter type")
        raw = buf[at:at + count * size]
        if len(raw) != count * size:
            raise ValueError("short parameter")
        if typ == -1:
            if nd <= 1:
                return raw.decode("latin-1").rstrip()
            w = dims[0]
            return [raw[i:i + w].decode("latin-1").strip() for i in range(0, len(raw), w)]
        if typ == 1:
            return np.frombuffer(raw, dtype=np.uint8).astype(np.int64)
        if typ == 2:
            return np.frombuffer(raw, dtype=">i2" if self.proc == 86 else "<i2").astype(np.int64)
        return self._floats(raw).astype(np.float64)

    def get(self, group: str, name: str, default: Any = None) -> Any:
        return self.values.get((group, name), default)


def check_parameter_section(path: Path, raw: bytes) -> bool:
    """Walk the parameter section strictly before a native parser sees it.

    ezc3d trusts the section's name lengths, offsets and dimensions, and a damaged byte there can
    make it read past its buffers and kill the process (signal 11). This walk checks every record
    the way a parser would follow it: name lengths and printable names, the offset to the next
    record inside the section, parameter types, dimensions and data inside the record.

    Returns True when ezc3d may be given the file, False when a record has a parameter type ezc3d
    does not know (it refuses such files; the built-in reader reads them). Raises
    :class:`FileFormatError` naming the byte when the section is damaged.
    """
    pstart = (raw[0] - 1) * 512
    proc = raw[pstart + 3]
    end = ">" if proc == 86 else "<"
    data_block = struct.unpack(end + "H", raw[16:18])[0]
    n_pblocks = raw[pstart + 2]
    stop = min(len(raw), max(pstart + max(1, n_pblocks) * 512, (data_block - 1) * 512))

    def bad(at: int, what: str) -> FileFormatError:
        return FileFormatError(path, f"the parameter section is damaged ({what})", where=f"byte {at}",
                               fix="the file is damaged; re-export or re-copy it")

    known_types = True
    k = pstart + 4
    n_records = 0
    while True:
        if k + 2 > stop:
            if n_records:
                return known_types  # the last record ends the section without a terminator
            raise bad(k, "no parameter record")
        nlen = struct.unpack("b", raw[k:k + 1])[0]
        gid = struct.unpack("b", raw[k + 1:k + 2])[0]
        if nlen == 0:
            return known_types
        n = abs(nlen)
        if gid == 0:
            raise bad(k + 1, "a record with group id 0")
        name = raw[k + 2:k + 2 + n]
        if len(name) != n or any(c < 0x20 or c > 0x7E for c in name):
            raise bad(k + 2, f"a name of {n} bytes that is not printable text")
        off_at = k + 2 + n
        if off_at + 2 > stop:
            raise bad(off_at, "a record runs past the end of the section")
        nxt = struct.unpack(end + "h", raw[off_at:off_at + 2])[0]
        body = off_at + 2
        if gid > 0:
            if body + 2 > stop:
                raise bad(body, "a parameter runs past the end of the section")
            typ = struct.unpack("b", raw[body:body + 1])[0]
            nd = raw[body + 1]
            if body + 2 + nd > stop:
                raise bad(body + 1, f"{nd} dimensions run past the end of the section")
            dims = list(raw[body + 2:body + 2 + nd])
            size = {-1: 1, 1: 1, 2: 2, 4: 4}.get(typ)
            if size is None:
                known_types = False
                size = 1
            count = 1
            for dm in dims:
                count *= dm
            rec_end = body + 2 + nd + count * size
            if rec_end > stop:
                raise bad(body, f"parameter {name.decode('latin-1')} holds {count * size} bytes past the "
                          "end of the section")
        else:
            rec_end = body
        # (the description that may follow is skipped: some writers leave it out, and the offset to
        # the next record then points at its length byte)
        n_records += 1
        if nxt == 0:
            return known_types
        if nxt < 0 or off_at + nxt > stop:
            raise bad(off_at, f"the offset {nxt} to the next record points outside the section")
        if off_at + nxt < rec_end:
            raise bad(off_at, f"the offset {nxt} to the next record points inside this one")
        k = off_at + nxt


def _first(v: Any, default: Any) -> Any:
    if v is None:
        return default
    if isinstance(v, np.ndarray):
        return v.reshape(-1)[0] if v.size else default
    if isinstance(v, list):
        return v[0] if v else default
    return v


def _layout(path: Path, raw: bytes) -> dict[str, Any]:
    if len(raw) < 512:
        raise FileFormatError(path, f"only {len(raw)} bytes; a C3D file has a 512-byte header",
                              where="byte 0", fix="the file is truncated; re-export it")
    if raw[1] != 0x50:
        raise FileFormatError(path, "not a C3D file (byte 2 of the header is not 0x50)", where="byte 1",
                              fix="check the file, or pass format=... for another layout")
    pblock = raw[0]
    pstart = (pblock - 1) * 512
    if pblock < 1 or pstart + 4 > len(raw):
        raise FileFormatError(path, f"the parameter section (block {pblock}) lies past the end of the file",
                              where="byte 0", fix="the file is truncated or damaged; re-export it")
    n_pblocks, proc = raw[pstart + 2], raw[pstart + 3]
    if proc not in (84, 85, 86):
        raise FileFormatError(path, f"unknown processor type {proc}", where=f"byte {pstart + 3}",
                              fix="the file is damaged or not C3D")
    end = ">" if proc == 86 else "<"
    h = struct.unpack(end + "8H", raw[2:18])
    n_points, analog_total, first, last = h[0], h[1], h[2], h[3]
    if proc == 85:
        scale_h = float(_dec_to_ieee(np.frombuffer(raw[12:16], np.uint8))[0])
        rate_h = float(_dec_to_ieee(np.frombuffer(raw[20:24], np.uint8))[0])
    else:
        scale_h = struct.unpack(end + "f", raw[12:16])[0]
        rate_h = struct.unpack(end + "f", raw[20:24])[0]
    data_block = struct.unpack(end + "H", raw[16:18])[0]
    # some writers understate the parameter block count (Dance.c3d: 3, but data starts at block 8)
    pend = min(len(raw), max(pstart + max(1, n_pblocks) * 512, (data_block - 1) * 512))
    prm = _Params(path, raw[pstart:pend], proc)
    return {"n_points": n_points, "analog_total": analog_total, "first": first, "last": last,
            "scale_h": scale_h, "rate_h": rate_h, "data_block": data_block, "proc": proc, "params": prm}


def _words_value(v: Any) -> int | None:
    """A TRIAL frame number: two unsigned 16-bit words, least significant first."""
    if not isinstance(v, np.ndarray) or v.dtype.kind != "i" or v.size != 2:
        return None
    w = v.reshape(-1).astype(np.int64) & 0xFFFF
    return int(w[0]) + (int(w[1]) << 16)


def _frame_count(L: dict[str, Any], raw: bytes, off: int, per_frame: int) -> tuple[int, str]:
    """How many frames the file holds, and where that was read.

    The header range (16 bits) counts, unless it or POINT:FRAMES says 65535: then, as the C3D
    standard says, a floating POINT:FRAMES, POINT:LONG_FRAMES or the TRIAL:ACTUAL_START_FIELD /
    ACTUAL_END_FIELD range (32-bit, lsb word first) counts, and without those the whole frames in the
    data section (writers that stop every count at 65535, such as ezc3d alone). A count larger than
    the file is left for the caller to report as truncation.
    """
    prm: _Params = L["params"]
    n = L["last"] - L["first"] + 1
    pf = prm.get("POINT", "FRAMES")
    pf_n = None
    if isinstance(pf, np.ndarray) and pf.size and np.isfinite(pf.reshape(-1)[0]):
        v = pf.reshape(-1)[0]
        pf_n = int(v) & 0xFFFF if pf.dtype.kind == "i" else int(v)   # int16 is read unsigned
    if pf_n is not None and pf_n > 0xFFFF:
        return pf_n, "POINT:FRAMES"                                   # stored as a float
    if not (L["last"] == 0xFFFF or pf_n == 0xFFFF):
        return n, "header"
    has = max(0, len(raw) - off) // per_frame if per_frame else 0
    candidates: list[tuple[int, str]] = []
    lf = prm.get("POINT", "LONG_FRAMES")
    if isinstance(lf, np.ndarray) and lf.size and np.isfinite(lf.reshape(-1)[0]):
        candidates.append((int(lf.reshape(-1)[0]), "POINT:LONG_FRAMES"))
    a, b = (_words_value(prm.get("TRIAL", k)) for k in ("ACTUAL_START_FIELD", "ACTUAL_END_FIELD"))
    if a is not None and b is not None and b >= a:
        candidates.append((b - a + 1, "TRIAL:ACTUAL_END_FIELD"))
        # some writers combine the words as lsb + 65535 * msb (a slip in the standard's text)
        wa, wb = (prm.get("TRIAL", k).reshape(-1).astype(np.int64) & 0xFFFF
                  for k in ("ACTUAL_START_FIELD", "ACTUAL_END_FIELD"))
        alt = int(wb[0] + 65535 * wb[1]) - int(wa[0] + 65535 * wa[1]) + 1
        if b - a + 1 > has >= alt > 0:
            candidates.append((alt, "TRIAL:ACTUAL_END_FIELD (lsb + 65535 msb)"))
    fits = [c for c in candidates if 0xFFFF < c[0] <= has]
    if fits:
        return fits[0]
    big = [c for c in candidates if c[0] > 0xFFFF]
    if big:
        return big[0]                                                 # more than the file: truncated
    rot = _first(prm.get("ROTATION", "USED"), 0)
    if has > max(n, pf_n or 0) and not rot:
        # the data section holds more whole frames than 65535; the zeros that pad the data to the
        # next block (1 to 512 bytes, as ezc3d writes them) are not frames
        pad_from = max(0, (len(raw) - off - 512 + per_frame - 1) // per_frame)
        end = has
        while end > max(pad_from, n) and not any(raw[off + (end - 1) * per_frame:off + end * per_frame]):
            end -= 1
        if end > max(n, pf_n or 0):
            return end, "data section"
    return max(n, pf_n or 0), "POINT:FRAMES" if (pf_n or 0) > n else "header"


def read_c3d_builtin(path: str | Path, /) -> tuple[NDArray[np.float64], NDArray[np.float64], list[str],
                                                   float, str]:
    """Point data of a C3D file with skelfix's own reader.

    Returns
    -------
    xyz, residual, labels, rate, units
        ``xyz`` ``(n_frames, n_points, 3)`` in file units, ``residual`` ``(n_frames, n_points)``
        (negative = invalid), the labels, POINT:RATE (else the header rate) and POINT:UNITS.

    The frame count is the header's range; when it or POINT:FRAMES says 65535 (16 bits full), a
    floating POINT:FRAMES, POINT:LONG_FRAMES or the TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD
    range counts, and without them the whole frames the data section holds (zero padding of the
    last block excluded). A count past the end of the file is a truncation error.
    """
    p = Path(path)
    raw = read_bytes(p)
    L = _layout(p, raw)
    prm: _Params = L["params"]
    n_points = int(_first(prm.get("POINT", "USED"), L["n_points"]))
    scale = float(_first(prm.get("POINT", "SCALE"), L["scale_h"]))
    rate = float(_first(prm.get("POINT", "RATE"), L["rate_h"]))
    start = int(_first(prm.get("POINT", "DATA_START"), 0)) or L["data_block"]
    is_float = scale < 0
    item = 4 if is_float else 2
    per_frame = (4 * n_points + L["analog_total"]) * item
    off = (start - 1) * 512
    n_frames, _ = _frame_count(L, raw, off, per_frame)
    if n_frames <= 0:
        raise FileFormatError(p, f"the header gives {n_frames} frames", where="byte 6",
                              fix="the file holds no frames")
    need = off + per_frame * n_frames
    if need > len(raw):
        have = max(0, (len(raw) - off) // per_frame) if per_frame else 0
        raise FileFormatError(
            p, f"the file ends after {have} of {n_frames} frames ({len(raw)} of {need} bytes; "
            "it is truncated)", where=f"byte {len(raw)}", fix="re-export or re-copy the complete file",
        )
    block = raw[off:need]
    endian = ">" if L["proc"] == 86 else "<"
    if is_float:
        if L["proc"] == 85:
            vals = _dec_to_ieee(np.frombuffer(block, np.uint8)).astype(np.float64)
        else:
            vals = np.frombuffer(block, dtype=endian + "f4").astype(np.float64)
    else:
        vals = np.frombuffer(block, dtype=endian + "i2").astype(np.float64)
    vals = vals.reshape(n_frames, -1)[:, :4 * n_points].reshape(n_frames, n_points, 4)
    if is_float:
        xyz = vals[..., :3]
        res = vals[..., 3]
    else:
        xyz = vals[..., :3] * abs(scale)
        res = vals[..., 3]
    labels = prm.get("POINT", "LABELS") or []
    if isinstance(labels, str):
        labels = [labels]
    labels = list(labels)
    for extra in ("LABELS2", "LABELS3"):
        more = prm.get("POINT", extra)
        if more:
            labels += [more] if isinstance(more, str) else list(more)
    labels = (labels + [f"POINT{i + 1}" for i in range(len(labels), n_points)])[:n_points]
    units = str(_first(prm.get("POINT", "UNITS"), "mm") or "mm").strip("\x00 ").lower() or "mm"
    return xyz, res, labels, rate, units


def _unique(labels: Sequence[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for i, lab in enumerate(labels):
        lab = lab.strip() or f"POINT{i + 1}"
        if lab in seen:
            seen[lab] += 1
            lab = f"{lab}#{seen[lab]}"
        else:
            seen[lab] = 1
        out.append(lab)
    return out


def _read_ezc3d(ez: Any, p: Path) -> tuple[NDArray[np.float64], NDArray[np.float64], list[str], float, str]:
    """The point data as ezc3d reads them, in the layout of :func:`read_c3d_builtin`."""
    c = ez.c3d(str(p), ignore_bad_formatting=True)
    pts = np.asarray(c["data"]["points"], dtype=np.float64)  # (4, n_points, n_frames)
    xyz = np.transpose(pts[:3], (2, 1, 0))
    res = np.asarray(c["data"]["meta_points"]["residuals"], dtype=np.float64)[0].T
    prm = c["parameters"]["POINT"]
    labels = list(prm["LABELS"]["value"])
    rate = float(np.asarray(prm["RATE"]["value"]).reshape(-1)[0]) if "RATE" in prm else \
        float(c["header"]["points"]["frame_rate"])
    u = prm.get("UNITS", {}).get("value", ["mm"])
    units = (u[0] if u else "mm").strip("\x00 ").lower() or "mm"
    labels = (labels + [f"POINT{i + 1}" for i in range(len(labels), xyz.shape[1])])[:xyz.shape[1]]
    return xyz, res, labels, rate, units


def read_c3d(path: str | Path, /, *, fps: float | None = None) -> Motion:
    """Read the 3-D points of a C3D file as a marker Motion (metres, NaN where invalid).

    The frame count is the header's, or (when it or POINT:FRAMES says 65535) the one in the long-take
    parameters or the data section (see :func:`read_c3d_builtin`). ezc3d reads only the header's
    16-bit range (a known ezc3d limit, 1.7.2): a file that holds more frames is read by the built-in
    reader, with ``meta['c3d_reader'] = "skelfix"`` and the reason in ``meta['c3d_note']``.

    Parameters
    ----------
    path
        The file; never modified.
    fps
        Override the file's frame rate (for files whose header rate is known to be wrong).
    """
    if fps is not None and not (isinstance(fps, int | float) and fps > 0):
        raise ParameterError(f"The 'fps' parameter of read must be a float > 0. Got {fps!r} instead.")
    p = Path(path)
    ez = _ezc3d()
    raw = p.read_bytes()
    lay = _layout(p, raw)  # clear errors for non-C3D / truncated headers before ezc3d sees it
    sk_prm = lay["params"]
    native_ok = check_parameter_section(p, raw)  # a damaged section would crash ezc3d: refuse it here
    # every frame the header promises must be in the file (ezc3d pads a truncated file silently and
    # allocates what damaged counts declare): the built-in reader checks the counts against the size
    builtin = read_c3d_builtin(p)
    note = None
    got, reader = builtin, "skelfix"
    header_n = lay["last"] - lay["first"] + 1
    if not native_ok:
        note = "ezc3d refused the file: a parameter of a type ezc3d does not know"
    elif builtin[0].shape[0] > header_n:
        # ezc3d counts frames by the header's 16-bit range only: it would read the first ones
        note = (f"ezc3d reads the header's 16-bit frame range only ({header_n} frames, at most 65535) "
                f"of the {builtin[0].shape[0]} the file holds: the built-in reader read them all")
    else:
        try:
            got, reader = _read_ezc3d(ez, p), "ezc3d"
        except (OSError, ValueError, RuntimeError, IndexError, KeyError) as e:
            note = f"ezc3d refused the file: {str(e).splitlines()[0] if str(e) else type(e).__name__}"
    xyz, res, labels, rate, units = got
    scale = _UNIT.get(units, 0.001)
    pos = xyz * scale
    # the standard's invalid mark is a negative residual; a point at exactly (0, 0, 0) with a valid
    # residual is a point at the origin (kept, so that missing and zero stay distinct)
    bad = (res < 0) | ~np.isfinite(xyz).all(axis=-1)
    pos[bad] = np.nan
    file_rate = rate
    if fps is not None:
        rate = float(fps)
    if not (np.isfinite(rate) and 0 < rate <= 1e5):
        raise FileFormatError(p, f"the frame rate is {rate}", where="POINT:RATE",
                              fix="pass fps=... (skelfix info/convert --fps) with the real rate")
    sk = Skeleton.generic("markers", _unique(labels))
    check_plausible(p, pos, joints=sk.joints, where="frame")
    # what skelfix's writer recorded: the frame it turned the data to, the start time, the skeleton
    pos = undo_frame(pos, _first(sk_prm.get("SKELFIX", "AXES"), ""))
    t0 = 0.0
    start = _first(sk_prm.get("SKELFIX", "START_S"), None)
    if start is not None and fps is None:
        try:
            t0 = float(str(start).strip("\x00 "))
        except ValueError:
            t0 = 0.0
    device = None
    cand = str(_first(sk_prm.get("SKELFIX", "SKELETON"), "") or "").strip("\x00 ")
    if cand in skeleton_names() and list(get_skeleton(cand).joints) == list(sk.joints):
        sk, device = get_skeleton(cand), cand
    meta = base_meta(p, format="c3d", device=device, units=units, fps=rate, c3d_reader=reader,
                     c3d_file_rate=file_rate)
    if note:
        meta["c3d_note"] = note
    return Motion(positions=pos, time=t0 + np.arange(pos.shape[0]) / rate, skeleton=sk, meta=meta)


def write_c3d(motion: Motion | Sequence[Motion], path: str | Path, /, *, axes: str = "y-up",
              block: int | None = 4096) -> None:
    """Write the positions as C3D points (mm) with ezc3d; missing samples get residual -1.

    ``axes="y-up"`` (default) turns a tracker's camera space to Y up, subject facing +Z (OpenSim,
    Pose2Sim); ``"tracker"`` keeps the camera space (see :mod:`skelfix.io._frame`). The frame goes to
    ``POINT:X_SCREEN``/``Y_SCREEN`` (``+X``/``+Y``: Y is up on screen) and ``SKELFIX:AXES``. The start
    time is kept: the header's first frame is ``round(t0 * rate) + 1`` and ``SKELFIX:START_S`` holds
    ``t0`` exactly (as text); ``SKELFIX:SKELETON`` names a tracker skeleton. C3D has one constant rate:
    frames the tracker dropped are not re-inserted (resample first, ``skelfix convert --resample``).

    ``block``: ezc3d writes the header and the parameter section (from the first frame), skelfix the
    point records, ``block`` frames at a time (float32 ``x y z residual`` per point, as ezc3d writes
    them), so memory stays in proportion to the block, not the take; the file is byte for byte the one
    ezc3d writes alone (``block=None``, which holds ezc3d's own copy of every frame: about 16x the
    positions array).

    Takes whose last frame is past 65 535 (the header's 16-bit range; a late start counts) are written
    as the C3D standard says (c3d.org, "the C3D frame count"): header range 1..65535, POINT:FRAMES
    65535, TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD = the real first and last frame as two
    unsigned 16-bit words (lsb, msb), POINT:LONG_FRAMES = the frame count (float); every point record
    is written, and :func:`read_c3d` reads every frame back. ezc3d 1.7.2 reads only the header's range:
    it sees the first 65 535 frames of such a file. Takes within the range are written as before.
    """
    p = Path(path)
    if not isinstance(motion, Motion):
        raise FileFormatError(p, "a C3D file holds one marker set", fix="write one Motion per file")
    check_param("write_c3d", "block", block, block is None or (isinstance(block, int) and block >= 1),
                "None or an int >= 1")
    ez = _ezc3d()
    c = ez.c3d()
    rate = motion.fps
    if not np.isfinite(rate) or rate <= 0:
        rate = 30.0
    flips, frame_tag = output_flips(motion, axes, p)
    c["parameters"]["POINT"]["RATE"]["value"] = [float(rate)]
    c["parameters"]["POINT"]["LABELS"]["value"] = list(motion.joints)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    if frame_tag != "tracker":
        c.add_parameter("POINT", "X_SCREEN", ["+X"])
        c.add_parameter("POINT", "Y_SCREEN", ["+Y"])
    t0 = float(motion.time[0]) if motion.n_frames else 0.0
    c.add_parameter("SKELFIX", "AXES", [frame_tag])
    c.add_parameter("SKELFIX", "START_S", [repr(t0)])
    if motion.skeleton.name in skeleton_names():
        c.add_parameter("SKELFIX", "SKELETON", [motion.skeleton.name])
    first_frame = max(0, int(round(t0 * rate)))
    n = motion.n_frames
    long_take = first_frame + n > 0xFFFF    # the 16-bit header range cannot hold the frames
    if long_take:
        # the C3D frame count (c3d.org): header range 1..65535, the real range and count in the
        # parameters (32-bit TRIAL words, float POINT:LONG_FRAMES); POINT:FRAMES stays 65535
        c.add_parameter("POINT", "LONG_FRAMES", [float(n)])
        c.add_parameter("TRIAL", "ACTUAL_START_FIELD", _words(ez, first_frame + 1))
        c.add_parameter("TRIAL", "ACTUAL_END_FIELD", _words(ez, first_frame + n))
    hdr_first = 0 if long_take else first_frame
    c["header"]["points"]["first_frame"] = hdr_first  # ezc3d counts from 0
    stream = block is not None and n > 1
    head = _point_block(motion, flips, 0, 1 if stream else n)      # (frames, joints, 4) float32
    pts = np.ones((4, motion.n_joints, len(head)))
    pts[:3] = np.transpose(head[..., :3], (2, 1, 0))
    c["data"]["points"] = pts
    res = head[..., 3].astype(np.float64).T[None]
    c["data"]["meta_points"] = {"residuals": res, "camera_masks": np.zeros((7, *res.shape[1:]), dtype=bool)}
    with atomic_path(p) as tmp:
        c.write(str(tmp))
        if stream:
            assert block is not None
            _stream_points(tmp, motion, flips, hdr_first, block)


def _words(ez: Any, value: int) -> Any:
    """A 32-bit frame number as the two unsigned 16-bit words (lsb, msb) of a TRIAL parameter, in
    the int vector ezc3d stores as int16 (a word above 32 767 is passed as its signed twin: the same
    two bytes)."""
    lsb, msb = value & 0xFFFF, (value >> 16) & 0xFFFF
    return ez.ezc3d.VecInt([w - 0x10000 if w > 0x7FFF else w for w in (lsb, msb)])


def _point_block(motion: Motion, flips: NDArray[np.float64] | None, a: int, b: int) -> NDArray[np.float32]:
    """Frames ``a:b`` as C3D point records: mm in the output frame, missing at 0 with residual -1
    (float32, the values ezc3d writes for the float64 points it is given)."""
    pos = np.asarray(motion.positions[a:b])
    pos = (pos if flips is None else pos * flips) * 1000.0
    miss = np.isnan(pos[..., 0])
    out = np.empty((*pos.shape[:2], 4), dtype=np.float32)
    out[..., :3] = np.where(miss[..., None], 0.0, pos)
    out[..., 3] = np.where(miss, -1.0, 0.0)
    return out


def _stream_points(tmp: Path, motion: Motion, flips: NDArray[np.float64] | None, first_frame: int,
                   block: int) -> None:
    """Replace the one-frame point data ezc3d wrote to ``tmp`` by every frame, ``block`` at a time,
    and set the three fields that count frames as ezc3d sets them: header word 5 (the last frame,
    at most 65 535; a longer take's range is in its TRIAL parameters), POINT:FRAMES (at most
    65 535) and ROTATION:DATA_START (the block after the point data, 16 bits as ezc3d stores it);
    the data are padded with zeros to the next block."""
    raw = tmp.read_bytes()
    data_start = struct.unpack("<H", raw[16:18])[0]               # header word 9: first data block
    at = (data_start - 1) * 512
    one = motion.n_joints * 16
    if raw[0] != 2 or raw[1] != 0x50 or len(raw) != at + (one // 512 + 1) * 512:
        raise RuntimeError(f"ezc3d wrote a C3D layout skelfix does not stream into ({tmp.name})")
    n = motion.n_frames
    head = bytearray(raw[:at])
    fields = _value_offsets(bytes(head))
    head[8:10] = struct.pack("<H", min(first_frame + n, 0xFFFF))
    frames_at = fields[("POINT", "FRAMES")]
    head[frames_at:frames_at + 2] = struct.pack("<H", min(n, 0xFFFF))
    size = n * one
    if ("ROTATION", "DATA_START") in fields:
        rot_at = fields[("ROTATION", "DATA_START")]
        head[rot_at:rot_at + 2] = struct.pack("<H", (data_start + size // 512 + 1) & 0xFFFF)
    with open(tmp, "wb") as f:
        f.write(head)
        for a in range(0, n, block):
            f.write(_point_block(motion, flips, a, min(n, a + block)).tobytes())
        f.write(bytes(512 - size % 512))


def _value_offsets(head: bytes) -> dict[tuple[str, str], int]:
    """Byte offset in ``head`` (a little-endian C3D header and parameter section, as ezc3d writes
    them) of the first value of every parameter of type int16, by (GROUP, NAME)."""
    start = (head[0] - 1) * 512
    groups: dict[int, str] = {}
    found: dict[tuple[int, str], int] = {}
    k = start + 4
    while k + 2 <= len(head):
        nlen, gid = struct.unpack("bb", head[k:k + 2])
        if nlen == 0:
            break
        name = head[k + 2:k + 2 + abs(nlen)].decode("latin-1").upper()
        off = k + 2 + abs(nlen)
        nxt = struct.unpack("<h", head[off:off + 2])[0]
        if gid < 0:
            groups[-gid] = name
        elif head[off + 2] == 2:                                  # type int16
            found[(gid, name)] = off + 4 + head[off + 3]          # past type, dims count and dims
        if nxt <= 0:
            break
        k = off + nxt
    return {(groups.get(g, f"#{g}"), name): at for (g, name), at in found.items()}


register(FormatSpec(
    name="c3d",
    suffixes=(".c3d",),
    description="C3D marker trajectories (ezc3d; tolerant built-in reader for non-standard files)",
    reader=read_c3d,
    writer=write_c3d,
    sniff=_sniff,
))
