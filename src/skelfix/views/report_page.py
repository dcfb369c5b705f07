"""A repair report a person reads: one self-contained HTML page with tables and pictures.

:func:`report_html` turns what :func:`skelfix.repair` returns (and the input it was given) into a
page for a coach, a lab notebook or a reviewer: the settings, what was found and why, what was
filled and how sure skelfix is (the expected error of each filled span), what was left alone, a
*repair map* (every joint over time: observed, filled — shaded by expected error —, swapped back,
left missing) and the trajectories through the longest repaired gaps, raw against repaired. The
figures need matplotlib (``pip install 'skelfix[plot]'``); without it the page has the tables and
says so. Nothing is fetched when the page is opened (images are embedded).

``skelfix repair IN -o OUT --report R.html`` writes it (``--report R.json`` the machine-readable
report; both may be given).
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import __version__
from ..axes import export_axes
from ..motion import OBSERVED_MIN, Motion
from ..report import Report

__all__ = ["report_html"]

#: categories of the repair map, in drawing order: (label, colour)
_MAP = (("observed", "#e8ecef"), ("filled", "#2a7ab9"), ("swapped back", "#8e44ad"),
        ("kept unrepaired", "#f0a30a"), ("left missing", "#d7301f"))
_MAX_ROWS = 15  # rows shown per span table; the rest is counted (all are in the JSON report)
#: at most this many time columns in the repair map: fewer than the ~1100 pixels of its axes, so
#: every column gets a pixel of its own (a longer take is drawn with several frames per column)
_MAP_COLS = 1000
#: at most this many points per curve in a trajectory panel (min/max envelope beyond it)
_CURVE_POINTS = 4000


def _esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _fmt(v: Any, nd: int = 1) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{nd}f}" if np.isfinite(v) else "–"
    return _esc(v)


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]], *, right: int = 1) -> str:
    """A plain HTML table; columns from ``right`` on are right-aligned (numbers)."""
    th = "".join(f"<th{' class=n' if i >= right else ''}>{_esc(h)}</th>" for i, h in enumerate(head))
    body = "".join(
        "<tr>" + "".join(f"<td{' class=n' if i >= right else ''}>{c}</td>" for i, c in enumerate(r))
        + "</tr>" for r in rows)
    return f"<table><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>"


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    fig.clear()  # the figure's artists go now, not when the page is done
    return ("<img alt='figure' src='data:image/png;base64,"
            + base64.b64encode(buf.getvalue()).decode("ascii") + "'>")


def _figure_module() -> Any:
    try:
        from matplotlib.figure import Figure  # optional dependency: the plot extra
    except ImportError:
        return None
    return Figure


def _columns(n_frames: int, max_cols: int) -> tuple[int, int]:
    """Frames per column and number of columns for a per-frame picture at most ``max_cols`` wide."""
    step = max(1, -(-n_frames // max(1, max_cols)))
    return step, -(-n_frames // step) if n_frames else 0


def _categories(raw: Motion, rep: Report, max_cols: int = _MAP_COLS) -> tuple[NDArray[np.int8], int]:
    """Per time column and joint: -1 never present, 0 observed, 1 filled, 2 swapped back, 3 kept
    unrepaired, 4 left missing, and the number of frames per column.

    A take longer than ``max_cols`` frames is drawn with several frames per column; each column
    shows the most serious category among its frames (so a one-frame gap in an hour stays
    visible). The observed samples are read in chunks of frames: nothing the size of the take is
    built (the page of an hour-long take costs what the page of a short one does)."""
    n, nj = raw.n_frames, raw.n_joints
    step, nb = _columns(n, max_cols)
    cat = np.full((nb, nj), -1, dtype=np.int8)
    chunk = step * max(1, 65536 // step)
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        present = ~np.isnan(raw.positions[a:b, :, 0])
        pad = -(b - a) % step
        if pad:
            present = np.concatenate([present, np.zeros((pad, nj), dtype=bool)])
        cat[a // step:a // step + present.shape[0] // step][
            present.reshape(-1, step, nj).any(axis=1)] = 0
    idx = {j: k for k, j in enumerate(raw.joints)}

    def mark(spans: Sequence[Mapping[str, Any]], k: int, joints: Any = None) -> None:
        for s in spans:
            c0, c1 = s["start"] // step, (s["stop"] - 1) // step + 1
            for j in (joints(s) if joints else (s["joint"],)):
                col = cat[c0:c1, idx[j]]
                np.maximum(col, k, out=col)

    mark(rep.filled, 1)
    mark(rep.swapped_back, 2, lambda s: str(s["joint"]).split("/"))
    mark(rep.kept_unrepaired, 3)
    mark(rep.left_missing, 4)
    return cat, step


def _repair_map(Figure: Any, raw: Motion, rep: Report, max_cols: int = _MAP_COLS) -> str:
    from matplotlib.colors import ListedColormap  # optional dependency: the plot extra
    from matplotlib.patches import Patch  # optional dependency: the plot extra

    nj = raw.n_joints
    cat, step = _categories(raw, rep, max_cols)
    nb = cat.shape[0]
    fig = Figure(figsize=(11, max(3.0, 0.17 * nj + 1.2)), layout="constrained")
    ax = fig.subplots()
    # seconds from the first frame, the clock of the JSON report and of skelfix check
    t = np.asarray(raw.time, dtype=np.float64) - (float(raw.time[0]) if raw.n_frames else 0.0)
    rgba = np.ones((nj, nb, 4))
    cmap = ListedColormap([c for _, c in _MAP])
    for k in range(len(_MAP)):
        rgba[(cat.T == k)] = cmap(k)
    # filled samples shaded by their span's expected error (darker = less sure); a column of
    # several frames takes the largest expected error of the filled spans in it
    errs = [float(s["expected_error_mm"]) for s in rep.filled if s.get("expected_error_mm") is not None]
    if errs:
        top = max(float(np.percentile(errs, 95)), 1e-9)
        idx = {j: k for k, j in enumerate(raw.joints)}
        worst = np.full((nj, nb), -np.inf)
        for s in rep.filled:
            e = s.get("expected_error_mm")
            if e is None:
                continue
            w = worst[idx[s["joint"]], s["start"] // step:(s["stop"] - 1) // step + 1]
            np.maximum(w, float(e), out=w)
        shade = np.isfinite(worst) & (cat.T == 1)
        wgt = 0.35 + 0.65 * np.minimum(1.0, worst[shade] / top)
        base = np.array([0.16, 0.48, 0.73])
        rgba[shade, :3] = 1.0 - wgt[:, None] * (1.0 - base)
    rgba[cat.T < 0] = (1.0, 1.0, 1.0, 1.0)
    half = 0.5 * float(np.median(np.diff(t[:10001]))) if t.size > 1 else 0.5
    # the last column may hold fewer than ``step`` frames: its right edge is where a full one ends
    right = float(t[-1]) + half + 2.0 * half * (nb * step - raw.n_frames)
    ax.imshow(rgba, aspect="auto", interpolation="nearest",
              extent=(float(t[0]) - half, right, nj - 0.5, -0.5))
    ax.set_yticks(range(nj), [str(j) for j in raw.joints], fontsize=6.5)
    ax.set_xlabel("time (s)" if step == 1 else
                  f"time (s); {step} frames per column, each showing the most serious state in it")
    ax.legend(handles=[Patch(color=c, label=lab) for lab, c in _MAP], loc="upper right",
              fontsize=7, ncols=5, framealpha=0.9)
    ax.set_title("Repair map" + (" (filled: darker = larger expected error)" if errs else ""),
                 fontsize=10)
    return _png(fig)


def _envelope(n: int, y: NDArray[np.float64], max_points: int = _CURVE_POINTS) -> NDArray[np.intp]:
    """Indices (in time order) of at most ``max_points`` samples of ``y`` (length ``n``) that keep
    its shape at the plot's resolution: the smallest and the largest sample of each bucket, so a
    one-sample spike survives. A bucket without a finite sample keeps one (NaN) sample, so a line
    still breaks there. Short series are returned whole."""
    if n <= max_points:
        return np.arange(n)
    size = -(-n // max(1, max_points // 2))
    nb = -(-n // size)
    flat = np.full(nb * size, np.nan)
    flat[:n] = y
    yy = flat.reshape(nb, size)
    bad = np.isnan(yy)
    lo = np.where(bad, np.inf, yy).argmin(axis=1)
    hi = np.where(bad, -np.inf, yy).argmax(axis=1)
    first = np.arange(nb) * size
    keep = np.unique(np.concatenate([first + lo, first + hi]))
    return keep[keep < n]


def _curve(ax: Any, t: NDArray[np.float64], y: NDArray[np.float64], *args: Any, **kw: Any) -> None:
    """``ax.plot(t, y, ...)`` with at most :data:`_CURVE_POINTS` points (min/max envelope)."""
    k = _envelope(len(y), y)
    ax.plot(t[k], y[k], *args, **kw)


def _trajectories(Figure: Any, raw: Motion, out: Motion, rep: Report, n: int = 3) -> str:
    spans = sorted(rep.filled, key=lambda s: -s["n_frames"])[:n]
    if not spans:
        return ""
    R = export_axes(raw)  # Y up, so "y" is height
    # seconds from the first frame, the clock of the JSON report and of skelfix check
    t = np.asarray(raw.time, dtype=np.float64) - (float(raw.time[0]) if raw.n_frames else 0.0)
    idx = {j: k for k, j in enumerate(raw.joints)}
    half = 0.5 * float(np.median(np.diff(t[:10001]))) if t.size > 1 else 0.5
    fig = Figure(figsize=(11, 2.6 * len(spans)), layout="constrained")
    axs = np.atleast_2d(fig.subplots(len(spans), 3, squeeze=False))
    for r, s in enumerate(spans):
        j = idx[s["joint"]]
        a, b = s["start"], s["stop"]
        w = max(15, 2 * (b - a))
        lo, hi = max(0, a - w), min(raw.n_frames, b + w)
        sl = slice(lo, hi)
        p_raw = (np.asarray(raw.positions[sl, j]) @ R.T) * 1000.0
        p_out = (np.asarray(out.positions[sl, j]) @ R.T) * 1000.0
        ob = ~np.isnan(raw.positions[sl, j, 0])  # observed_mask of this window only
        if raw.confidence is not None:
            ob &= raw.confidence[sl, j] >= OBSERVED_MIN
        for c, name in enumerate("xyz"):
            ax = axs[r, c]
            ax.axvspan(t[a] - half, t[b - 1] + half, color="#2a7ab9", alpha=0.08, lw=0)
            guess = np.where(~ob, p_raw[:, c], np.nan)
            _curve(ax, t[sl], np.where(ob, p_raw[:, c], np.nan), ".", ms=3, color="#555", label="observed")
            if np.isfinite(guess).any():
                _curve(ax, t[sl], guess, "x", ms=3.5, color="#d7301f", label="tracker's guess (low confidence)")
            _curve(ax, t[sl], p_out[:, c], "-", lw=1.2, color="#2a7ab9", label="repaired")
            ax.set_title(f"{s['joint']} {name} (mm), frames {a}-{b - 1}"
                         + (f", expected error {s['expected_error_mm']:.0f} mm"
                            if c == 0 and s.get("expected_error_mm") is not None else ""), fontsize=8)
            ax.tick_params(labelsize=7)
            if r == len(spans) - 1:
                ax.set_xlabel("time (s)", fontsize=8)
    axs[0, 0].legend(fontsize=6.5, loc="best")
    return _png(fig)


def _body_section(raw: Motion, out: Motion, rep: Report, Figure: Any) -> str:
    t = rep.totals
    n = max(1, int(t.get("samples", 0)))
    parts: list[str] = []
    title = "Body" + ("" if rep.body_id is None else f" {_esc(rep.body_id)}")
    dur = float(raw.time[-1] - raw.time[0]) if raw.n_frames > 1 else 0.0
    parts.append(f"<h2>{title}</h2><p>{raw.n_frames} frames, {dur:.2f} s, {raw.n_joints} joints "
                 f"({_esc(raw.skeleton.name)}). {_esc(rep.summary())}.</p>")
    rows = [[_esc(k.replace("_", " ")), f"{int(v)}", f"{100.0 * int(v) / n:.2f} %"]
            for k, v in (("samples", t.get("samples", 0)), ("masked", t.get("masked", 0)),
                         ("filled", t.get("filled", 0)), ("swapped_back", t.get("swapped_back", 0)),
                         ("kept_unrepaired", t.get("kept_unrepaired", 0)),
                         ("left_missing", t.get("left_missing", 0)),
                         ("unchanged_observed", t.get("unchanged_observed", 0)))]
    rows[1:1] = [[f"flagged: {_esc(r)}", f"{int(v)}", f"{100.0 * int(v) / n:.2f} %"]
                 for r, v in dict(t.get("flagged", {})).items()]
    parts.append("<h3>What was found and done</h3>" + _table(["", "samples", "share"], rows))
    if Figure is not None:
        parts.append(_repair_map(Figure, raw, rep))
    # per joint
    per: dict[str, dict[str, Any]] = {}
    for s in rep.filled:
        d = per.setdefault(s["joint"], {"spans": 0, "frames": 0, "longest": 0, "err": []})
        d["spans"] += 1
        d["frames"] += s["n_frames"]
        d["longest"] = max(d["longest"], s["n_frames"])
        if s.get("expected_error_mm") is not None:
            d["err"].append((s["n_frames"], float(s["expected_error_mm"])))
    missing: dict[str, int] = {}
    for s in rep.left_missing:
        missing[s["joint"]] = missing.get(s["joint"], 0) + s["n_frames"]
    kept: dict[str, int] = {}
    for s in rep.kept_unrepaired:
        kept[s["joint"]] = kept.get(s["joint"], 0) + s["n_frames"]
    if per or missing or kept:
        jr = []
        for j in raw.joints:
            if j not in per and j not in missing and j not in kept:
                continue
            d = per.get(j, {"spans": 0, "frames": 0, "longest": 0, "err": []})
            e = d["err"]
            mean_e = (sum(w * v for w, v in e) / sum(w for w, _ in e)) if e else None
            jr.append([_esc(j), f"{d['spans']}", f"{d['frames']}", f"{d['longest']}",
                       _fmt(mean_e), _fmt(max((v for _, v in e), default=None)),
                       f"{kept.get(j, 0)}", f"{missing.get(j, 0)}"])
        parts.append("<h3>Per joint</h3><p>Expected error: the mean 3-D error (mm) the same method "
                     "made on same-length stretches of this recording's observed data cut out "
                     "beside each gap (frame-weighted mean over the joint's spans, and the worst "
                     "span).</p>" + _table(["joint", "filled spans", "frames filled", "longest",
                                             "expected error mm", "worst span mm",
                                             "frames kept unrepaired", "frames left missing"], jr))
    if rep.filled:
        longest = sorted(rep.filled, key=lambda s: (-s["n_frames"], s["start"]))
        fr = [[_esc(s["joint"]), f"{s['start']}-{s['stop'] - 1}", f"{s['start_s']:.2f}-{s['stop_s']:.2f}",
               f"{s['n_frames']}", _fmt(s.get("expected_error_mm"))] for s in longest[:_MAX_ROWS]]
        more = len(longest) - len(fr)
        parts.append("<h3>Longest filled spans</h3>" + _table(
            ["joint", "frames", "seconds", "n", "expected error mm"], fr)
            + (f"<p>… and {more} shorter spans (all in the JSON report).</p>" if more > 0 else ""))
        if Figure is not None:
            parts.append("<h3>Through the longest repaired gaps</h3><p>Dots: the tracker's observed "
                         "samples; crosses: its own low-confidence guesses, which were replaced; "
                         "line: the repaired motion (a guess that could not be replaced is kept, marked "
                         "unrepaired). Shaded: the filled span.</p>"
                         + _trajectories(Figure, raw, out, rep))
    geo = [f for f in rep.flagged if f["reason"] not in ("missing", "low_confidence")]
    if geo:
        # what the geometric detectors found (the tracker's own missing/low-confidence samples are
        # in the map and the per-joint table), by reason, longest first
        gr = [[_esc(f["reason"].replace("_", " ")), _esc(f["joint"]), f"{f['start']}-{f['stop'] - 1}",
               f"{f['start_s']:.2f}-{f['stop_s']:.2f}", f"{f['n_frames']}"]
              for f in sorted(geo, key=lambda f: (f["reason"], -f["n_frames"], f["start"]))]
        by: dict[str, list[list[str]]] = {}
        for r in gr:
            by.setdefault(r[0], []).append(r)
        rows_: list[list[str]] = []
        for lst in by.values():
            rows_ += lst[:_MAX_ROWS]
        more = len(gr) - len(rows_)
        parts.append("<h3>What the detectors found</h3>" + _table(
            ["reason", "joint", "frames", "seconds", "n"], rows_, right=2)
            + (f"<p>… and {more} more spans (all in the JSON report).</p>" if more > 0 else ""))
    if rep.swapped_back:
        sr = [[_esc(s["joint"]), f"{s['start']}-{s['stop'] - 1}", f"{s['start_s']:.2f}-{s['stop_s']:.2f}",
               f"{s['n_frames']}"] for s in rep.swapped_back[:_MAX_ROWS]]
        parts.append("<h3>Left/right swaps exchanged back</h3>" + _table(["pair", "frames", "seconds", "n"], sr))
    if rep.kept_unrepaired:
        kr = [[_esc(s["joint"]), f"{s['start']}-{s['stop'] - 1}", f"{s['start_s']:.2f}-{s['stop_s']:.2f}",
               f"{s['n_frames']}", _esc(", ".join(s.get("reasons", ()))), _esc(s["why"])]
              for s in sorted(rep.kept_unrepaired, key=lambda s: -s["n_frames"])[:_MAX_ROWS]]
        more = len(rep.kept_unrepaired) - len(kr)
        parts.append("<h3>Kept unrepaired (the tracker's value, flagged)</h3><p>Flagged samples "
                     "that could not be filled keep the value the tracker gave; they are marked "
                     "unrepaired in the output (skelfix JSON, CSV _status = 2). "
                     "<code>--drop-unrepaired</code> deletes them instead.</p>"
                     + _table(["joint", "frames", "seconds", "n", "flagged as", "why"], kr, right=2)
                     + (f"<p>… and {more} more spans.</p>" if more > 0 else ""))
    if rep.left_missing:
        lm = [[_esc(s["joint"]), f"{s['start']}-{s['stop'] - 1}", f"{s['start_s']:.2f}-{s['stop_s']:.2f}",
               f"{s['n_frames']}", _esc(s["why"])]
              for s in sorted(rep.left_missing, key=lambda s: -s["n_frames"])[:_MAX_ROWS]]
        more = len(rep.left_missing) - len(lm)
        parts.append("<h3>Left missing (not invented)</h3>"
                     + _table(["joint", "frames", "seconds", "n", "why"], lm, right=2)
                     + (f"<p>… and {more} more spans.</p>" if more > 0 else ""))
    return "\n".join(parts)


_CSS = """body{font:14px/1.45 system-ui,sans-serif;max-width:1180px;margin:1.5em auto;padding:0 1em;color:#222}
h1{font-size:1.5em;margin-bottom:.2em}h2{margin-top:1.6em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:.5em 0 1em}td,th{padding:2px 10px;border-bottom:1px solid #eee;text-align:left}
td.n,th.n{text-align:right;font-variant-numeric:tabular-nums}img{max-width:100%}.note{color:#666}"""


def report_html(raw: Motion | Sequence[Motion], repaired: Motion | Sequence[Motion],
                reports: Report | Sequence[Report], /, *, source: str = "",
                output: str = "") -> str:
    """The HTML page for one repaired recording (one or several bodies).

    Parameters
    ----------
    raw, repaired, reports
        The input given to :func:`skelfix.repair`, its output Motion and its Report (or lists of
        them, one per body, in the same order).
    source, output
        File names shown on the page.

    Returns
    -------
    str
        A complete HTML document (UTF-8, no external resources).
    """
    raws = [raw] if isinstance(raw, Motion) else list(raw)
    outs = [repaired] if isinstance(repaired, Motion) else list(repaired)
    reps = [reports] if isinstance(reports, Report) else list(reports)
    if not (len(raws) == len(outs) == len(reps)):
        raise ValueError("report_html needs one raw motion, one repaired motion and one report per body")

    Figure = _figure_module()
    r0 = reps[0] if reps else None
    settings = "" if r0 is None else (
        f"method <b>{_esc(r0.method)}</b>, gaps up to {_fmt(r0.max_gap_s, 2)} s filled, reasons "
        f"{_esc(', '.join(r0.reasons))}, bone-length constraint {'on' if r0.constrain else 'off'}, "
        f"smoothing {_esc(r0.smooth or 'none')}")
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    head = (f"<h1>skelfix repair report</h1><p><b>{_esc(source)}</b>"
            + (f" → <b>{_esc(output)}</b>" if output else "")
            + f"</p><p>{settings}.</p><p class=note>skelfix {_esc(__version__)}, {now}. Observed "
            "samples that were not flagged are unchanged in the output. Every sample is measured "
            "(unchanged), filled, swapped back, kept unrepaired (flagged, not filled: the "
            "tracker's value kept) or left missing (the tracker gave none). Frames count from 0; "
            "times are seconds from the first frame of the recording, as in "
            "<code>skelfix check</code> and the JSON report.</p>")
    if Figure is None:
        head += ("<p class=note>The figures need matplotlib, which is not installed: "
                 "<code>pip install 'skelfix[plot]'</code>.</p>")
    body = "\n".join(_body_section(a, b, c, Figure) for a, b, c in zip(raws, outs, reps, strict=True))
    return (f"<!DOCTYPE html><html lang=en><head><meta charset=utf-8><title>skelfix report: "
            f"{_esc(source)}</title><style>{_CSS}</style></head><body>{head}\n{body}</body></html>\n")
