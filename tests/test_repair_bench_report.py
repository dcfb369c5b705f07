"""The bench report's "ratio to the best per-coordinate interpolation" tables (issue 4's target)."""

from __future__ import annotations

import pytest

from skelfix.bench.report import interp_ratios, to_markdown

BASE = {"group": "azure", "mode": "two-sided", "n_gaps": 3, "filled_share": 1.0, "p95_mm": 1.0,
        "bone_err_mm": 1.0, "seconds_per_gap": 0.001, "error": None}


def _rec(pattern: str, g: int, method: str, med: float, **kw: object) -> dict[str, object]:
    return {**BASE, "pattern": pattern, "gap_frames": g, "method": method, "med_mm": med, **kw}


RECS = [
    _rec("joint", 6, "linear", 20.0), _rec("joint", 6, "pchip", 10.0), _rec("joint", 6, "spline", 12.0),
    _rec("joint", 6, "kalman", 4.0), _rec("joint", 6, "dsra", 11.0), _rec("joint", 6, "static", 30.0),
    _rec("joint", 30, "linear", 50.0), _rec("joint", 30, "pchip", 40.0, filled_share=0.5),
    _rec("joint", 30, "dsra", 20.0), _rec("joint", 30, "static", 25.0),
    _rec("chain", 30, "spline", 100.0), _rec("chain", 30, "dsra", 90.0),
    _rec("chain", 30, "static", 1.0, filled_share=0.9),
]


@pytest.mark.parametrize(("pattern", "g", "method", "ratio", "best"), [
    ("joint", 6, "dsra", 1.10, "pchip"),      # against pchip 10, not the (better) kalman baseline
    ("joint", 6, "static", 3.00, "pchip"),
    ("joint", 30, "dsra", 0.40, "linear"),    # pchip did not fill everything: not a reference
    ("joint", 30, "static", 0.50, "linear"),
    ("chain", 30, "dsra", 0.90, "spline"),
])
def test_ratio_to_best_interpolation(pattern, g, method, ratio, best):
    got = {(r["pattern"], r["gap_frames"], r["method"]): r for r in interp_ratios(RECS)}
    r = got[(pattern, g, method)]
    assert r["ratio"] == pytest.approx(ratio)
    assert r["best_interp"] == best


def test_incomplete_and_baseline_methods_get_no_ratio():
    keys = {(r["pattern"], r["gap_frames"], r["method"]) for r in interp_ratios(RECS)}
    assert ("chain", 30, "static") not in keys      # filled 90%
    assert not any(m in ("kalman", "linear", "pchip", "spline") for _, _, m in keys)


def test_markdown_has_row_ratios_and_the_summary():
    md = to_markdown(RECS)
    lines = md.splitlines()
    i = lines.index("MED over the best per-coordinate interpolation (linear, pchip, spline) of the row:")
    rows = [ln for ln in lines[i:] if ln.startswith("| joint | 6 |")]
    assert [c.strip() for c in rows[0].strip("|").split("|")] == ["joint", "6", "pchip 10.0", "1.10", "3.00"]
    short = next(ln for ln in lines if ln.startswith("| azure | two-sided | < 15 frames |"))
    long = next(ln for ln in lines if ln.startswith("| azure | two-sided | 15+ frames |"))
    # dsra long rows: joint 30 (0.40) and chain 30 (0.90) -> mean 0.65, worst 0.90
    assert [c.strip() for c in long.strip("|").split("|")][3:] == ["2", "0.65 (0.90)", "0.50 (0.50)"]
    assert [c.strip() for c in short.strip("|").split("|")][3:] == ["1", "1.10 (1.10)", "3.00 (3.00)"]
