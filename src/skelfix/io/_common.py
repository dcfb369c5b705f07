"""Helpers shared by the format modules: opening text, error wrapping, metadata, time policy."""

from __future__ import annotations

import gzip
import zlib
from collections.abc import Sequence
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
    "clean_time",
    "looks_binary",
]


def looks_binary(raw: bytes) -> bool:
    """True when the bytes are not plausibly a text file (NUL bytes or many control characters)."""
    if not raw:
        return False
    if b"\x00" in raw:
        return True
    ctrl = sum(1 for b in raw if b < 9 or 13 < b < 32)
    return ctrl > max(2, len(raw) // 100)


def read_bytes(path: Path) -> bytes:
    """The file's bytes, gunzipped when it starts with the gzip magic."""
    raw = Path(path).read_bytes()
    if raw[:2] == b"\x1f\x8b":
        try:
            return gzip.decompress(raw)
        except (OSError, EOFError, zlib.error) as e:
            raise FileFormatError(
                path, f"the gzip stream is damaged or truncated ({e})",
                fix="re-export or re-download the file (gzip -t tests it)",
            ) from None
    return raw


def read_text(path: Path, *, what: str = "text") -> str:
    """Decode the whole file as text (gzip-transparent); reject binary content with a clear error."""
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


def read_lines(path: Path, *, what: str = "text") -> list[str]:
    """The file's lines without line ends (CRLF and LF both accepted)."""
    return read_text(path, what=what).splitlines()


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


def clean_time(path: Path, time: NDArray[np.float64], lines: Sequence[int]) -> tuple[NDArray[np.intp], list[int]]:
    """Apply the time-stamp policy of every reader.

    * exact duplicate time stamps (the same frame written twice): the later copy is dropped and its
      line number returned, so the reader can record it in ``meta['duplicate_lines_dropped']``;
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
    keep = np.setdiff1d(np.arange(t.size), dup)
    return keep, [int(lines[int(k)]) for k in dup]
