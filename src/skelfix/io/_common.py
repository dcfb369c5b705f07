"""Helpers shared by the format modules: opening text, error wrapping, metadata, time policy."""

from __future__ import annotations

import sys
import zlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._errors import FileFormatError

__all__ = [
    "read_text",
    "read_lines",
    "base_meta",
    "parse_floats",
    "parse_table",
    "clean_time",
    "looks_binary",
    "check_plausible",
    "MAX_LINE_CHARS",
    "MAX_GZIP_RATIO",
    "MAX_COORD_M",
]

#: the longest line a line-based reader accepts (a 32-joint Azure CSV line is about 1.5 kB)
MAX_LINE_CHARS = 1 << 20
#: gzip input may expand to at most this many times its compressed size (text exports expand 3-10x) ...
MAX_GZIP_RATIO = 100
#: ... or to this many bytes, whichever is larger
MIN_GZIP_ALLOWANCE = 64 << 20
#: coordinates farther than this from the origin (in metres) are not a room-sized capture
MAX_COORD_M = 1.0e4


def looks_binary(raw: bytes) -> bool:
    """True when the bytes are not plausibly a text file (NUL bytes or many control characters)."""
    if not raw:
        return False
    if b"\x00" in raw:
        return True
    ctrl = sum(1 for b in raw if b < 9 or 13 < b < 32)
    return ctrl > max(2, len(raw) // 100)


def gunzip_bounded(path: Path, raw: bytes) -> bytes:
    """Decompress gzip bytes, refusing output beyond ``MAX_GZIP_RATIO`` x the input (a gzip bomb).

    Concatenated gzip members are decompressed in turn, like ``gzip.decompress``.
    """
    limit = max(MIN_GZIP_ALLOWANCE, MAX_GZIP_RATIO * len(raw))
    out: list[bytes] = []
    total = 0
    data = raw
    try:
        while data:
            d = zlib.decompressobj(16 + zlib.MAX_WBITS)
            buf = data
            while buf:
                chunk = d.decompress(buf, 1 << 22)
                total += len(chunk)
                if total > limit:
                    raise FileFormatError(
                        path, f"the gzip stream expands to more than {limit // (1 << 20)} MB "
                        f"({MAX_GZIP_RATIO}x its {len(raw)} bytes): not a plausible export",
                        where=f"byte {len(raw) - len(buf)}",
                        fix="check the file (it may be damaged or a decompression bomb); "
                            "decompress it yourself if it is genuine",
                    )
                out.append(chunk)
                buf = d.unconsumed_tail
                if d.eof:
                    break
            if not d.eof:
                raise EOFError("compressed file ended before the end-of-stream marker was reached")
            data = d.unused_data.lstrip(b"\x00")
            if data and data[:2] != b"\x1f\x8b":
                break  # trailing garbage after the last member, as gzip tolerates
    except (OSError, EOFError, zlib.error) as e:
        raise FileFormatError(
            path, f"the gzip stream is damaged or truncated ({e})",
            fix="re-export or re-download the file (gzip -t tests it)",
        ) from None
    return b"".join(out)


def read_bytes(path: Path) -> bytes:
    """The file's bytes, gunzipped (with a bound on the expansion) when it starts with the gzip magic."""
    raw = Path(path).read_bytes()
    if raw[:2] == b"\x1f\x8b":
        return gunzip_bounded(Path(path), raw)
    return raw


def read_text(path: Path, *, what: str = "text", raw: bytes | None = None) -> str:
    """Decode the whole file as text (gzip-transparent); reject binary content with a clear error.

    ``raw``: the file's bytes when the caller has read them already (:func:`read_bytes`).
    """
    if raw is None:
        raw = read_bytes(path)
    if not raw.strip():
        raise FileFormatError(path, "the file is empty", fix="check that the export finished")
    if looks_binary(raw[:65536]):
        nul = raw.find(b"\x00")
        where = f"byte {nul}" if nul >= 0 else None
        raise FileFormatError(
            path, f"the file is binary, not {what}", where=where,
            fix="check that this is the right file (it may be damaged or of another format)",
        )
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        try:
            return raw.decode("latin-1")
        except UnicodeDecodeError:  # pragma: no cover - latin-1 decodes everything
            raise FileFormatError(path, f"not valid text ({e})", where=f"byte {e.start}") from None


def read_lines(path: Path, *, what: str = "text", max_line: int = MAX_LINE_CHARS,
               raw: bytes | None = None) -> list[str]:
    """The file's lines without line ends (CRLF and LF both accepted).

    A line longer than ``max_line`` characters is refused before the file is split (a damaged file
    or one of another layout would otherwise be parsed as one enormous header or frame).
    """
    text = read_text(path, what=what, raw=raw)
    raw = None
    first = text.find("\n")
    if (first < 0 and len(text) > max_line) or first > max_line:
        raise FileFormatError(path, f"line 1 is longer than {max_line} characters", where="line 1",
                              fix=f"this is not {what} (or it is damaged); check the file")
    lines = text.splitlines()
    del text
    longest = max(map(len, lines), default=0)
    if longest > max_line:
        k = next(i for i, ln in enumerate(lines) if len(ln) > max_line)
        raise FileFormatError(path, f"line {k + 1} is {longest} characters long (the limit is {max_line})",
                              where=f"line {k + 1}", fix="the file is damaged; re-export it")
    return lines


#: bytes per block of the block-wise text readers (Kinect v1, KERAAL)
TEXT_BLOCK = 8 << 20


def text_blocks(raw: bytes, *, max_line: int = MAX_LINE_CHARS,
                block: int | None = None) -> list[tuple[int, int]] | None:
    """Where to cut a file's bytes (:func:`read_bytes`) into blocks of whole lines of about ``block``
    bytes, so that a reader splits and parses one block at a time (:func:`block_lines`) instead of
    holding the text and the list of its lines (:func:`read_lines`).

    None when the blocks would not give :func:`read_lines`' lines or its checks: an empty, binary
    or non-ASCII file, or a line longer than ``max_line`` (the caller then takes :func:`read_lines`,
    which names the problem).
    """
    if not raw.strip() or looks_binary(raw[:65536]) or not raw.isascii():
        return None
    first = raw.find(b"\n")
    if (first < 0 and len(raw) > max_line) or first > max_line:
        return None
    size = TEXT_BLOCK if block is None else block
    cuts: list[tuple[int, int]] = []
    start = 0
    while start < len(raw):
        stop = raw.find(b"\n", min(len(raw), start + size))
        stop = len(raw) if stop < 0 else stop + 1
        if stop - start > size + max_line + 2:
            return None   # the line across the cut is longer than max_line
        cuts.append((start, stop))
        start = stop
    return cuts


def block_lines(raw: bytes, cut: tuple[int, int], *, max_line: int = MAX_LINE_CHARS) -> list[str] | None:
    """The lines of one block of :func:`text_blocks` (as :func:`read_lines` splits them), or None
    when one is longer than ``max_line``."""
    lines = raw[cut[0]:cut[1]].decode("ascii").splitlines()
    if max(map(len, lines), default=0) > max_line:
        return None
    return lines


#: below this many bytes numpy's parser is used: importing pandas costs more than it saves
PANDAS_MIN_BYTES = 4 << 20


def _pandas(size: int) -> Any:
    """The pandas module for a table of ``size`` bytes, or None (small table, or not installed)."""
    if size < PANDAS_MIN_BYTES:
        return None
    try:
        import pandas as pd
    except ImportError:
        return None
    return pd


def _precise(pd: Any) -> dict[str, Any]:
    """pandas < 3 parses floats correctly rounded only with ``float_precision="round_trip"``; pandas 3
    does by default and deprecates the option."""
    try:
        major = int(str(pd.__version__).split(".")[0])
    except ValueError:
        major = 3
    return {"float_precision": "round_trip"} if major < 3 else {}


def parse_table(lines: Sequence[str], ncols: int, sep: str | None, *,
                size: int | None = None) -> NDArray[np.float64] | None:
    """Fast path: the lines as an ``(n, ncols)`` float table, or None when any line is irregular.

    Each line must hold exactly ``ncols`` fields separated by ``sep`` (one trailing ``sep`` allowed);
    empty cells and ``nan`` are NaN. ``sep=None`` splits at runs of whitespace, and then a table with
    any NaN is returned as None (a short line would read as NaN-padded). The C parser of pandas is
    used when it is installed, else :func:`numpy.loadtxt`. On None the caller parses line by line to
    name the bad line and column. Values are correctly rounded (the same floats ``float()`` gives).
    ``size``: the bytes of the whole table when ``lines`` are one block of it (the parser is
    chosen for the whole table, so a file read block by block is parsed as in one go).
    """
    if not lines:
        return None
    if sep is None:
        out = _guarded(lines, ncols, None, size)
        if out is None or np.isnan(out).any():
            return None
        return out
    counts = np.fromiter((ln.count(sep) for ln in lines), dtype=np.int64, count=len(lines))
    if not np.all(counts == ncols - 1):
        trail = counts == ncols
        if not np.all((counts == ncols - 1) | trail):
            return None
        if not all(lines[int(i)].rstrip().endswith(sep) for i in np.flatnonzero(trail)):
            return None
    for ln in (lines[0], lines[-1]):
        if '"' in ln or "'" in ln:
            return None
    return _guarded(lines, ncols, sep, size)


def _guarded(lines: Sequence[str], ncols: int, sep: str | None,
             size: int | None = None) -> NDArray[np.float64] | None:
    import warnings

    pd = _pandas(sum(map(len, lines[:64])) * max(1, len(lines) // 64) if size is None else size)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a parser warning means an irregular file: take the slow path
            out = _parse_table(pd, lines, ncols, sep)
    except Exception:  # noqa: BLE001 - any parser complaint: let the line-by-line path name the line
        return None
    if out.shape != (len(lines), ncols):
        return None
    return np.ascontiguousarray(out)


def _parse_table(pd: Any, lines: Sequence[str], ncols: int, sep: str | None) -> NDArray[np.float64]:
    if pd is None:
        return np.asarray(np.loadtxt(lines, delimiter=sep, usecols=None if sep is None else range(ncols),
                                     dtype=np.float64, ndmin=2, comments=None), dtype=np.float64)
    import csv
    import io

    buf = io.BytesIO("\n".join(lines).encode("utf-8", "surrogateescape"))
    df = pd.read_csv(buf, sep=r"\s+" if sep is None else sep, header=None,
                     usecols=None if sep is None else range(ncols), dtype=np.float64,
                     engine="c", **_precise(pd), keep_default_na=False,
                     na_values=["", "nan", "NaN", "-nan"], quoting=csv.QUOTE_NONE,
                     skip_blank_lines=False, comment=None, skipinitialspace=sep is not None)
    return np.asarray(df.to_numpy(dtype=np.float64), dtype=np.float64)


#: bytes per block of the fast CSV path
_CSV_BLOCK = 2 << 20


def parse_csv_bytes(body: bytes, ncols: int, sep: str, start: int = 0, *,
                    sink: Callable[[int, NDArray[np.float64]], None] | None = None,
                    ) -> NDArray[np.float64] | None:
    """Fast path for a whole CSV body held as bytes (from offset ``start``, e.g. after the header):
    an ``(n_lines, ncols)`` table or None.

    pandas' C parser reads the bytes directly (no text copy, no list of lines); None (the caller then
    parses line by line and names the bad line) when pandas is not installed, the body has blank or
    quoted lines, a line has another number of fields, or a cell is not a number.

    ``sink``: instead of building the table, hand each block of rows to ``sink(first_row, block)``
    (``(k, ncols)``, valid only during the call) and return an ``(n_lines, 0)`` array, so a reader
    can put the values where they belong without a table of the whole file; on None the caller
    discards what it was given.
    """
    pd = _pandas(len(body) - start)
    if pd is None:
        return None
    if (start >= len(body) or body.find(b'"', start) >= 0 or body.find(b"\n\n", start) >= 0
            or body[start:start + 1] == b"\n" or body.find(b"\r\n\r\n", start) >= 0):
        return None
    n_lines = body.count(b"\n", start) + (0 if body.endswith(b"\n") else 1)
    import csv
    import io
    import warnings

    out: NDArray[np.float64] | None = None
    row = 0
    try:
        # a block of lines at a time into one preallocated table: memory is the table plus one block
        while start < len(body):
            stop = body.find(b"\n", min(len(body), start + _CSV_BLOCK))
            stop = len(body) if stop < 0 else stop + 1
            piece = body[start:stop]
            k = piece.count(b"\n") + (0 if piece.endswith(b"\n") else 1)
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                df = pd.read_csv(io.BytesIO(piece), sep=sep, header=None, dtype=np.float64, engine="c",
                                 **_precise(pd), keep_default_na=False,
                                 na_values=["", "nan", "NaN", "-nan"], quoting=csv.QUOTE_NONE,
                                 skip_blank_lines=False, comment=None, skipinitialspace=True,
                                 encoding="utf-8")
            block = df.to_numpy(dtype=np.float64)
            del df, piece
            if out is None:
                if block.shape[1] not in (ncols, ncols + 1):
                    return None
                out = np.empty((n_lines if sink is None else 0, block.shape[1]))
            if block.shape != (k, out.shape[1]) or row + k > n_lines:
                return None
            if sink is None:
                out[row:row + k] = block
            else:
                if block.shape[1] == ncols + 1 and not np.isnan(block[:, -1]).all():
                    return None   # a trailing separator: the extra column must be empty everywhere
                if np.isnan(block[:, :ncols]).any():
                    return None   # as below: a table with empty cells takes the line-by-line path
                sink(row, block[:, :ncols])
            row += k
            start = stop
    except Exception:  # noqa: BLE001 - any complaint: the line-by-line path names the place
        return None
    if out is None or row != n_lines:
        return None
    if sink is not None:
        return np.empty((n_lines, 0))
    if out.shape[1] == ncols + 1:  # a trailing separator: the extra column must be empty everywhere
        if not np.isnan(out[:, -1]).all():
            return None
        out = out[:, :ncols]
    if np.isnan(out).any():
        # a short line would read NaN-padded: make sure every line has exactly ncols fields
        for ln in body[start:].split(b"\n")[:n_lines]:
            k = ln.rstrip(b"\r").count(sep.encode())
            if not (k == ncols - 1 or (k == ncols and ln.rstrip(b"\r ").endswith(sep.encode()))):
                return None
    return np.ascontiguousarray(out)


def release_freed_heap() -> None:
    """Give the memory a parser freed back to the system (glibc's ``malloc_trim``; elsewhere nothing).

    A parse of a long take leaves tens of megabytes of freed small blocks that glibc keeps in the
    process for later; the repair that follows allocates large arrays outside that heap, so without
    this the freed blocks only add to the peak.
    """
    global _TRIM
    if _TRIM is None:
        _TRIM = False
        if sys.platform.startswith("linux"):
            try:
                import ctypes

                _TRIM = ctypes.CDLL("libc.so.6").malloc_trim
            except (OSError, AttributeError):
                _TRIM = False
    if _TRIM:
        _TRIM(0)


_TRIM: Any = None


def check_plausible(path: Path, pos_m: NDArray[np.float64], line_no: Sequence[int] | None = None, *,
                    joints: Sequence[str] | None = None, limit_m: float = MAX_COORD_M,
                    where: str = "line") -> None:
    """Reject coordinates farther than ``limit_m`` metres (1e308 is a damaged export, not a pose).

    ``pos_m`` is ``(n_frames, n_joints, 3)`` in metres; the error names the joint and the line
    (``line_no[frame]``) or the frame.
    """
    a = np.asarray(pos_m)
    if a.size == 0:
        return
    hit = None
    with np.errstate(invalid="ignore"):
        for s in range(0, len(a), 4096):  # a block of frames at a time: no take-sized temporary
            big = np.abs(a[s:s + 4096]) > limit_m
            if big.any():
                f0, j0, _ = (int(v) for v in np.argwhere(big)[0])
                hit = (s + f0, j0)
                break
    if hit is None:
        return
    f, j = hit
    name = joints[j] if joints is not None and j < len(joints) else f"joint {j}"
    at = f"{where} {line_no[f]}" if line_no is not None and f < len(line_no) else f"frame {f}"
    raise FileFormatError(path, f"{name} is {float(np.abs(a[f, j]).max()):.3g} m from the origin, "
                          f"beyond any capture volume (limit {limit_m:g} m)", where=at,
                          fix="the export is damaged or in other units; re-export it")


def parse_floats(path: Path, cells: Sequence[str], *, line: int, first_col: int = 1,
                 names: Sequence[str] | None = None) -> NDArray[np.float64]:
    """Parse text cells as floats; empty cells and ``nan`` become NaN.

    On a bad cell raise :class:`FileFormatError` naming the line and column (1-based).
    """
    try:
        return np.array([float(c) if c.strip() else np.nan for c in cells], dtype=np.float64)
    except ValueError:
        for k, c in enumerate(cells):
            try:
                if c.strip():
                    float(c)
            except ValueError:
                col = f"column {first_col + k}"
                if names is not None and k < len(names):
                    col += f" ({names[k]})"
                raise FileFormatError(
                    path, f"{c.strip()[:40]!r} is not a number", where=f"line {line}, {col}",
                    fix="the file is damaged or not this layout; re-export it",
                ) from None
        raise  # pragma: no cover


def json_int(s: str) -> int | float:
    """``parse_int`` hook of ``json.loads``: a huge integer becomes a float (inf when beyond float range).

    ``json.loads`` would otherwise build a 400-digit ``int`` that overflows on conversion to float
    (and refuse more than 4300 digits); the finiteness and plausibility checks then name the place.
    """
    return int(s) if len(s) <= 18 else float(s)


def check_finite_or_nan(path: Path, values: NDArray[np.float64], lines: Sequence[int]) -> None:
    """Reject infinite values (a damaged export)."""
    bad = np.isinf(values)
    if bad.any():
        r = int(np.argwhere(bad)[0][0])
        raise FileFormatError(path, "an infinite value", where=f"line {lines[r]}",
                              fix="the export is damaged; re-export it")


def base_meta(path: Path, *, format: str, device: str | None, body_id: Any = None,
              units: str = "m", **extra: Any) -> dict[str, Any]:
    """The metadata every reader sets (``source`` is the absolute path)."""
    meta: dict[str, Any] = {
        "source": str(Path(path).resolve()),
        "format": format,
        "device": device,
        "body_id": body_id,
        "units": units,
    }
    meta.update(extra)
    return meta


def clean_time(path: Path, time: NDArray[np.float64], lines: Sequence[int],
               rows: NDArray[np.float64] | None = None) -> tuple[NDArray[np.intp], list[int]]:
    """Apply the time-stamp policy of every reader.

    * exact duplicate time stamps (the same frame written twice): the later copy is dropped and its
      line number returned, so the reader can record it in ``meta['duplicate_lines_dropped']``;
    * when ``rows`` (the frame contents, one row per time stamp) are given, a repeated time stamp
      whose row *differs* from the first one is a :class:`FileFormatError` naming both lines (two
      different frames cannot share a time; nothing is dropped silently);
    * a time stamp earlier than the previous one: :class:`FileFormatError` naming the line.

    Returns
    -------
    keep, dropped_lines
        Indices of the rows to keep and the 1-based line numbers of the dropped duplicates.
    """
    t = np.asarray(time, dtype=np.float64)
    if not np.isfinite(t).all():
        r = int(np.argmax(~np.isfinite(t)))
        raise FileFormatError(path, "the time stamp is missing or not a number", where=f"line {lines[r]}",
                              fix="every frame needs a time stamp; re-export the file")
    if t.size < 2:
        return np.arange(t.size), []
    d = np.diff(t)
    back = np.flatnonzero(d < 0)
    if back.size:
        k = int(back[0]) + 1
        raise FileFormatError(
            path, f"the time stamp {t[k]:.6g} s goes back in time (previous frame {t[k - 1]:.6g} s)",
            where=f"line {lines[k]}",
            fix="sort the frames by time, or split the file where the recording restarted",
        )
    dup = np.flatnonzero(d == 0) + 1
    if dup.size and rows is not None:
        table = np.asarray(rows).reshape(t.size, -1)
        # the first row of each run of equal stamps is the one kept; compare every copy with it
        first = np.maximum.accumulate(np.where(np.r_[True, d != 0], np.arange(t.size), 0))
        cur, ref = table[dup], table[first[dup]]
        differ = ~((cur == ref) | (np.isnan(cur) & np.isnan(ref))).all(axis=1)
        if differ.any():
            k = int(dup[np.argmax(differ)])
            n_same = int(np.count_nonzero(t == t[k]))
            raise FileFormatError(
                path, f"lines {lines[int(first[k])]} and {lines[k]} hold different frames with the same time "
                f"stamp {t[k]:.6g} s ({n_same} lines share it)", where=f"line {lines[k]}",
                fix="the time column is damaged or not unique; re-export the file, or fix the time stamps",
            )
    keep = np.setdiff1d(np.arange(t.size), dup)
    return keep, [int(lines[int(k)]) for k in dup]
