"""Reading and writing recordings through a format registry.

Each format is one module in this package that calls :func:`register` at import. ``read`` picks the
format by suffix and, where suffixes are ambiguous (``.csv``, ``.txt``), by sniffing the first bytes.

Rules every reader and writer follows:

* readers never modify their input and convert lengths to metres (``meta['units']`` keeps the
  original unit);
* readers raise :class:`~skelfix.FileFormatError` naming the file, the line or byte, and the fix;
* writers go through :func:`skelfix.atomic.atomic_write`: a temporary file in the target folder,
  then a rename, and they refuse to overwrite the file the motion was read from.
"""

from __future__ import annotations

import gzip
import inspect
import os
import struct
import warnings
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import import_module
from importlib.resources import files
from pathlib import Path
from typing import Any

from .._errors import DataError, FileFormatError, MissingDependencyError, ParameterError, UnitsWarning
from ..atomic import refuse_input_overwrite
from ..motion import Motion
from ._common import looks_binary, release_freed_heap

__all__ = ["read", "write", "register", "formats", "FormatSpec", "detect_format", "example_path"]

Reader = Callable[..., "Motion | list[Motion]"]
Writer = Callable[..., None]
Sniffer = Callable[[bytes], bool]


@dataclass(frozen=True)
class FormatSpec:
    name: str
    suffixes: tuple[str, ...]
    description: str
    reader: Reader | None = None
    writer: Writer | None = None
    sniff: Sniffer | None = None
    priority: int = 0  # higher sniffs first among formats sharing a suffix


_REGISTRY: dict[str, FormatSpec] = {}
_LOADED = False

# format modules, imported lazily on first use
_MODULES = (
    "skelfix_json",
    "azure_csv",
    "azure_json",
    "kinect_v2_csv",
    "keraal",
    "uiprmd",
    "kinect_v1_csv",
    "kindergator_csv",
    "ntu",
    "bvh",
    "c3d",
    "trc",
    "generic_csv",
    "gltf",
)


def register(spec: FormatSpec) -> FormatSpec:
    """Add a format to the registry (called by each format module at import)."""
    _REGISTRY[spec.name] = spec
    return spec


def _load() -> None:
    global _LOADED
    if _LOADED:
        return
    for mod in _MODULES:
        import_module(f".{mod}", __name__)
    _LOADED = True


def formats() -> dict[str, FormatSpec]:
    """The registered formats by name."""
    _load()
    return dict(_REGISTRY)


def _suffix(path: Path) -> str:
    name = path.name.lower()
    for s in (".csv.gz", ".txt.gz", ".json.gz", ".skeleton.gz"):
        if name.endswith(s):
            return s
    return path.suffix.lower()


def _head(path: Path, n: int = 4096) -> bytes:
    with open(path, "rb") as f:
        raw = f.read(n)
    if raw[:2] == b"\x1f\x8b":
        try:
            with gzip.open(path, "rb") as g:
                return g.read(n)
        except (OSError, EOFError, zlib.error) as e:
            raise FileFormatError(path, f"gzip stream is damaged ({e})",
                                  fix="re-export or re-download the file") from None
    return raw


def detect_format(path: str | os.PathLike[str], /, *, for_writing: bool = False) -> str:
    """The registered format name for ``path`` (by suffix, then by sniffing the content)."""
    _load()
    p = Path(path)
    suf = _suffix(p)
    cands = [s for s in _REGISTRY.values() if suf in s.suffixes
             and (s.writer if for_writing else s.reader) is not None]
    if not cands:
        known = sorted({x for s in _REGISTRY.values() for x in s.suffixes
                        if (s.writer if for_writing else s.reader) is not None})
        what = "write" if for_writing else "read"
        raise FileFormatError(
            p, f"unknown file type {suf or '(no suffix)'!r}",
            fix=f"skelfix can {what} {', '.join(known)}; rename the file or pass format=...",
        )
    if for_writing or len(cands) == 1:
        cands.sort(key=lambda s: -s.priority)
        return cands[0].name
    head = _head(p)
    if not head.strip():
        raise FileFormatError(p, "the file is empty", fix="check that the export finished")

    if looks_binary(head):
        nul = head.find(b"\x00")
        raise FileFormatError(
            p, f"the file is binary, not a {suf} text export", where=f"byte {nul}" if nul >= 0 else None,
            fix="check that this is the right file (it may be damaged or of another format)",
        )
    for spec in sorted(cands, key=lambda s: -s.priority):
        if spec.sniff is not None and spec.sniff(head):
            return spec.name
    names = ", ".join(sorted(s.name for s in cands))
    raise FileFormatError(
        p, f"the content does not match any known {suf} layout ({names})",
        where="line 1",
        fix="check the file is a skeleton export, or pass format=... explicitly",
    )


def read(path: str | os.PathLike[str], /, *, format: str = "auto", **options: Any) -> Motion | list[Motion]:
    """Read a recording.

    Parameters
    ----------
    path
        The file. Never modified.
    format
        ``"auto"`` (suffix and content) or a name from :func:`formats`.
    **options
        Passed to the format's reader (e.g. ``fps=`` for files without time stamps).

    Returns
    -------
    Motion or list of Motion
        One ``Motion`` per tracked body: a single ``Motion`` when the file holds one body,
        otherwise a list ordered by body id.

    Raises
    ------
    FileFormatError
        The file is empty, truncated, garbage or not the layout its name claims.
    FileNotFoundError
        The file does not exist.
    """
    _load()
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such file; check the path")
    if p.is_dir():
        raise FileFormatError(p, "is a folder, not a recording", fix="give one file")
    name = detect_format(p) if format == "auto" else format
    if name not in _REGISTRY or _REGISTRY[name].reader is None:
        raise ParameterError(
            f"The 'format' parameter of read must be 'auto' or one of "
            f"{sorted(n for n, s in _REGISTRY.items() if s.reader)}. Got {format!r} instead."
        )
    if p.stat().st_size == 0:
        raise FileFormatError(p, "the file is empty", fix="check that the export finished")
    reader = _REGISTRY[name].reader
    assert reader is not None
    from ._units import USER_UNITS, apply_units

    units = options.pop("units", None)
    if units is not None and units != "auto" and units not in USER_UNITS:
        raise ParameterError(f"The 'units' parameter of read must be 'auto' or one of {list(USER_UNITS)}. "
                             f"Got {units!r} instead.")
    if units not in (None, "auto") and _takes(reader, "units"):
        options["units"] = units  # the reader applies it itself (BVH: offsets and channels)
    if options:
        params = inspect.signature(reader).parameters
        accepted = [k for k, v in params.items() if v.kind is inspect.Parameter.KEYWORD_ONLY]
        unknown = sorted(set(options) - set(accepted))
        if unknown and not any(v.kind is inspect.Parameter.VAR_KEYWORD for v in params.values()):
            raise ParameterError(
                f"The {name} reader does not take {', '.join(unknown)} (it takes "
                f"{', '.join(accepted) or 'no options'}); e.g. fps= applies only to files without "
                "time stamps."
            )
    try:
        # a reader builds its Motion in the file's own numbers before the unit is decided below
        # (apply_units: meta["units_decision"] / "units_warning"), so Motion's own units check says
        # nothing useful here
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnitsWarning)
            got = reader(p, **options)
    except (FileFormatError, ParameterError, MissingDependencyError, OSError):
        raise
    except (DataError, ValueError, IndexError, KeyError, EOFError, UnicodeDecodeError,
            struct.error, zlib.error, RuntimeError, TypeError, OverflowError, AttributeError,
            ZeroDivisionError, MemoryError, RecursionError) as e:
        # safety net: a reader should raise FileFormatError itself; never let a parser error escape
        detail = str(e).split("\n")[0][:200] or type(e).__name__
        raise FileFormatError(
            p, f"could not be read as {name} ({detail})",
            fix=f"check that the file is a complete {_REGISTRY[name].description} export, "
                "or pass format=...",
        ) from e
    release_freed_heap()   # the parser's freed blocks (a long take: tens of MB kept by malloc)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnitsWarning)
        return apply_units(got, units)


def _takes(reader: Reader, option: str) -> bool:
    import inspect

    params = inspect.signature(reader).parameters
    return option in params and params[option].kind is inspect.Parameter.KEYWORD_ONLY


def example_path() -> Path:
    """Path of the bundled example recording (a real Azure Kinect clip of squats, MIT licence).

    >>> example_path().name
    'example_azure_squats.csv.gz'
    """

    return Path(str(files("skelfix") / "data" / "example_azure_squats.csv.gz"))


def write(motion: Motion | Sequence[Motion], path: str | os.PathLike[str], /, *,
          format: str = "auto", overwrite: bool = True, **options: Any) -> Path:
    """Write one Motion (or several bodies, where the format holds several) to ``path``.

    The file is written atomically (temporary file, then rename). Writing onto the file a motion
    was read from is refused with :class:`~skelfix.OverwriteError`; ``overwrite=False`` also
    refuses any existing file. With ``format="auto"`` the format follows the suffix; a ``.csv``
    or ``.csv.gz`` motion read from a tracker's CSV layout (e.g. Azure Kinect) is written back in
    that layout, any other goes to the generic wide CSV.
    """
    _load()

    p = Path(path)
    motions = [motion] if isinstance(motion, Motion) else list(motion)
    if format == "auto":
        name = detect_format(p, for_writing=True)
        # a CSV read in a tracker's own CSV layout is written back in that layout
        own = motions[0].meta.get("format") if motions else None
        if (_suffix(p) in (".csv", ".csv.gz") and own in _REGISTRY and _REGISTRY[own].writer
                and _suffix(p) in _REGISTRY[own].suffixes):
            name = str(own)
    else:
        name = format
    if name not in _REGISTRY or _REGISTRY[name].writer is None:
        raise ParameterError(
            f"The 'format' parameter of write must be 'auto' or one of "
            f"{sorted(n for n, s in _REGISTRY.items() if s.writer)}. Got {format!r} instead."
        )
    refuse_input_overwrite(motions, p, overwrite=overwrite)
    writer = _REGISTRY[name].writer
    assert writer is not None
    writer(motions if len(motions) > 1 else motions[0], p, **options)
    return p
