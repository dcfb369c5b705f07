"""Benchmark output: the JSON document and the markdown tables."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..io._atomic import atomic_write

__all__ = ["BASELINES", "to_json", "write_json", "to_markdown", "write_markdown"]

#: the established methods the field ships (everything else is "ours" and gets a ratio)
BASELINES: tuple[str, ...] = ("linear", "pchip", "spline", "pattern", "rigid", "pca", "kalman",
                              "gapfill_spline", "gapfill_pattern", "gapfill_rigid")


def to_json(records: Sequence[Mapping[str, Any]], meta: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``{"meta": ..., "records": [...]}``."""
    return {"meta": dict(meta or {}), "records": [dict(r) for r in records]}


def write_json(records: Sequence[Mapping[str, Any]], path: str | os.PathLike[str], /, *,
               meta: Mapping[str, Any] | None = None) -> Path:
    """Write :func:`to_json` atomically."""
    p = Path(path)
    with atomic_write(p, "w", encoding="utf-8") as f:
        json.dump(to_json(records, meta), f, indent=1, allow_nan=False, default=_plain)
    return p


def _plain(v: Any) -> Any:
    if hasattr(v, "item"):
        return v.item()
    if isinstance(v, Mapping):
        return dict(v)
    if isinstance(v, tuple):
        return list(v)
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def _fmt(v: float | None, nd: int = 1) -> str:
    return "–" if v is None else f"{v:.{nd}f}"


def _table(rows: Sequence[Mapping[str, Any]], methods: Sequence[str], key: str, *,
           nd: int, ratios: bool) -> list[str]:
    lines = ["| pattern | gap (frames) | n | " + " | ".join(methods) + " |",
             "|---|---:|---:|" + "---:|" * len(methods)]
    cells: dict[tuple[str, int], dict[str, Mapping[str, Any]]] = {}
    for r in rows:
        cells.setdefault((r["pattern"], r["gap_frames"]), {})[r["method"]] = r
    for (pattern, g), by_m in cells.items():
        vals = {m: by_m[m].get(key) for m in methods if m in by_m}
        full = {m: v for m, v in vals.items() if v is not None
                and (by_m[m].get("filled_share") or 0) >= 0.999}
        best = min(full, key=lambda m: full[m]) if full else None
        base = [full[m] for m in full if m in BASELINES]
        best_base = min(base) if base else None
        n = max((by_m[m].get("n_gaps") or 0) for m in by_m)
        out = []
        for m in methods:
            rm = by_m.get(m)
            v = None if rm is None else rm.get(key)
            if rm is not None and rm.get("error"):
                out.append("error")
                continue
            txt = _fmt(v, nd)
            if v is not None and rm is not None and (rm.get("filled_share") or 0) < 0.999:
                txt += f" ({100 * (rm.get('filled_share') or 0):.0f}% filled)"
            elif ratios and v is not None and best_base:
                txt += f" ({v / best_base:.2f}×)"
            if m == best:
                txt = f"**{txt}**"
            out.append(txt)
        lines.append(f"| {pattern} | {g} | {n} | " + " | ".join(out) + " |")
    return lines


def to_markdown(records: Sequence[Mapping[str, Any]], meta: Mapping[str, Any] | None = None) -> str:
    """Markdown tables, one per (group, mode): MED (mm) with the ratio to the best baseline of the
    row, then p95 (mm), bone-length error (mm) and milliseconds per gap. Best method per row in bold
    (among methods that filled every deleted entry)."""
    methods: list[str] = []
    for r in records:
        if r["method"] not in methods:
            methods.append(r["method"])
    methods.sort(key=lambda m: (m not in BASELINES, BASELINES.index(m) if m in BASELINES else 0, m))
    out: list[str] = []
    sections: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in records:
        sections.setdefault((r["group"], r["mode"]), []).append(r)
    for (group, mode), rows in sections.items():
        ms = [m for m in methods if any(r["method"] == m for r in rows)]
        out.append(f"### {group}, {mode}\n")
        out.append("MED (mm), in brackets the ratio to the best baseline of the row:\n")
        out += _table(rows, ms, "med_mm", nd=1, ratios=True)
        out.append("\n95th percentile of the per-gap MED (mm):\n")
        out += _table(rows, ms, "p95_mm", nd=1, ratios=False)
        out.append("\nBone-length error in the filled frames (mm):\n")
        out += _table(rows, ms, "bone_err_mm", nd=1, ratios=False)
        ms_rows = [{**r, "ms_per_gap": None if r.get("seconds_per_gap") is None
                    else 1000 * r["seconds_per_gap"]} for r in rows]
        out.append("\nMilliseconds per gap (one fill call on the gap's window):\n")
        out += _table(ms_rows, ms, "ms_per_gap", nd=2, ratios=False)
        errs = [r for r in rows if r.get("error")]
        if errs:
            out.append("\nErrors:\n")
            seen = set()
            for r in errs:
                if (r["method"], r["error"]) not in seen:
                    seen.add((r["method"], r["error"]))
                    out.append(f"- `{r['method']}`: {r['error']}")
        out.append("")
    if meta:
        out.append(f"seed {meta.get('seed')}, {meta.get('n_cases')} gap cases, "
                   f"skelfix {meta.get('skelfix_version')}, wall {meta.get('wall_s', 0):.0f} s")
    return "\n".join(out) + "\n"


def write_markdown(records: Sequence[Mapping[str, Any]], path: str | os.PathLike[str], /, *,
                   meta: Mapping[str, Any] | None = None) -> Path:
    """Write :func:`to_markdown` atomically."""
    p = Path(path)
    with atomic_write(p, "w", encoding="utf-8") as f:
        f.write(to_markdown(records, meta))
    return p
