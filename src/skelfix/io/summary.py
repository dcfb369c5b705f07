"""What ``skelfix info`` reports about a recording: sizes, rate, dropped frames, missing shares."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..motion import OBSERVED_MIN, Motion, thaw

__all__ = ["summarize", "summarize_motion", "dropped_frames"]


def dropped_frames(time: np.ndarray, /) -> tuple[int, int]:
    """``(n_gaps, n_dropped)``: spacings longer than 1.5 × the median, and the frames they lack.

    A spacing of ``k`` median periods counts as ``k - 1`` dropped frames (rounded).
    """
    if len(time) < 3:
        return 0, 0
    d = np.diff(np.asarray(time, dtype=np.float64))
    med = float(np.median(d))
    big = d > 1.5 * med
    return int(big.sum()), int(np.sum(np.rint(d[big] / med) - 1))


def summarize_motion(m: Motion, /) -> dict[str, Any]:
    """A JSON-able summary of one body."""
    miss = np.isnan(m.positions[..., 0])
    low = np.zeros_like(miss) if m.confidence is None else (~miss & (m.confidence < OBSERVED_MIN))
    none = np.zeros_like(miss) if m.confidence is None else (~miss & (m.confidence == 0))
    gaps, dropped = dropped_frames(m.time)
    n = max(m.n_frames, 1)
    return {
        "format": m.meta.get("format"),
        "skeleton": m.skeleton.name,
        "device": m.meta.get("device"),
        "body_id": thaw(m.meta.get("body_id")),
        "n_frames": m.n_frames,
        "n_joints": m.n_joints,
        "fps": round(m.fps, 6) if np.isfinite(m.fps) else None,
        "fps_assumed": bool(m.meta.get("fps_assumed", False)),
        "duration_s": round(m.duration_s, 6),
        "time_start_s": float(m.time[0]) if m.n_frames else None,
        "units": m.meta.get("units"),
        "has_confidence": m.confidence is not None,
        "dropped_frames": dropped,
        "time_gaps": gaps,
        "duplicate_lines_dropped": len(m.meta.get("duplicate_lines_dropped", ())),
        "missing_share": round(float(miss.mean()), 6) if m.n_frames else 0.0,
        "low_confidence_share": round(float(low.mean()), 6) if m.n_frames else 0.0,
        "joints": [
            {"joint": j, "missing": round(float(miss[:, k].sum() / n), 6),
             "low_confidence": round(float(low[:, k].sum() / n), 6),
             "no_confidence": round(float(none[:, k].sum() / n), 6)}
            for k, j in enumerate(m.joints)
        ],
    }


def summarize(motions: Motion | Sequence[Motion], /, *, source: str | None = None) -> dict[str, Any]:
    """Summary of a file's bodies: totals at the top level, plus a ``bodies`` list.

    For several bodies, ``n_frames`` counts the file's distinct time stamps (frames in which at
    least one body is tracked), ``duration_s`` spans all of them and ``fps`` is the first body's.
    """
    ms = [motions] if isinstance(motions, Motion) else list(motions)
    bodies = [summarize_motion(m) for m in ms]
    first = bodies[0]
    times = np.unique(np.concatenate([m.time for m in ms]))
    out: dict[str, Any] = {
        "file": source if source is not None else ms[0].meta.get("source"),
        "format": first["format"],
        "skeleton": first["skeleton"],
        "device": first["device"],
        "n_bodies": len(ms),
        "n_frames": int(times.size) if len(ms) > 1 else first["n_frames"],
        "n_joints": first["n_joints"],
        "fps": first["fps"],
        "fps_assumed": first["fps_assumed"],
        "duration_s": round(float(times[-1] - times[0]), 6) if times.size else 0.0,
        "units": first["units"],
        "dropped_frames": first["dropped_frames"] if len(ms) == 1 else sum(b["dropped_frames"] for b in bodies),
        "missing_share": first["missing_share"] if len(ms) == 1 else
        round(float(np.average([b["missing_share"] for b in bodies], weights=[b["n_frames"] for b in bodies])), 6),
        "low_confidence_share": first["low_confidence_share"] if len(ms) == 1 else
        round(float(np.average([b["low_confidence_share"] for b in bodies],
                               weights=[b["n_frames"] for b in bodies])), 6),
        "bodies": bodies,
    }
    return out
