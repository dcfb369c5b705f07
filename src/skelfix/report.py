"""The :class:`Report` of a repair: a plain data type, and :func:`build_report` that fills it in.

:func:`skelfix.repair` returns a ``Report`` per body; the views (the HTML report page, the viewer)
and the CLI read it from here. It holds only plain values (ints, floats, strings, tuples of
mappings), so it can be written as JSON (:meth:`Report.to_dict`) and read without skelfix's stages.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .flags import Flags, runs
from .gap_rule import WHY, frame_period, gap_runs
from .motion import Motion, thaw

__all__ = ["Report", "build_report", "CLOCK"]


#: the clock of every report, ``skelfix check`` and the viewer: seconds from the first frame of the
#: recording (its own time stamps minus the first one; ``Report.time_origin_s`` holds that one)
CLOCK = "seconds from the first frame"


def _span(joint: str, a: int, b: int, time: NDArray[np.float64], **extra: Any) -> dict[str, Any]:
    t0 = float(time[0])
    return {"joint": joint, "start": int(a), "stop": int(b), "n_frames": int(b - a),
            "start_s": float(time[a]) - t0, "stop_s": float(time[b - 1]) - t0, **extra}


@dataclass(frozen=True)
class Report:
    """What :func:`skelfix.repair` found and did to one body.

    Attributes
    ----------
    source, body_id
        Where the motion came from (``meta``).
    method, max_gap_s, reasons, constrain, smooth
        The settings used.
    n_frames, n_joints
        Size of the motion.
    flagged
        Every flagged span: ``{"reason", "joint", "start", "stop", "n_frames", "start_s",
        "stop_s"}`` (frames, ``stop`` exclusive; times of the first and last frame of the span, in
        seconds from the first frame of the recording, :data:`CLOCK`, as ``skelfix check``).
    filled
        Every run of samples written: ``{"joint", "start", "stop", ..., "method"}``, with
        ``"expected_error_mm"`` (mean 3-D error, mm, of what is written, constraint included: the
        same method's error on same-length pseudo-gaps beside it, each rescaled by how much harder
        the span looks than the pseudo-gap, :func:`skelfix.expected_error.expected_errors`; None when
        nothing comparable could be measured) and ``"expected_error_from"`` (``"pseudo-gaps beside
        it"``, ``"shorter pseudo-gaps beside it"``, ``"similar gaps"`` or None) unless
        ``repair(expected_error=False)``.
    swapped_back
        Every run of frames where a left/right pair was exchanged back (``repair(swap_back=True)``
        with ``left_right_swap`` among the reasons): ``{"joint": "LEFT/RIGHT", "start", ...}``.
    kept_unrepaired
        Every run of flagged samples that could not be filled and keep the tracker's value
        (``repair``'s default; marked in the output's ``unrepaired`` mask), with ``"why"`` as in
        ``left_missing`` and ``"reasons"``, the flags that put them there.
    left_missing
        Every run of masked or missing samples left without a value, with ``"why"``:
        ``"longer than max_gap_s"``, ``"at the start or end of the recording"``, ``"not observed
        anywhere in the recording"`` or ``"the method could not estimate it"``.
    totals
        Counts: ``flagged`` per reason, ``masked``, ``filled``, ``swapped_back``,
        ``kept_unrepaired``, ``left_missing``, ``unchanged_observed`` and ``samples``; ``status``:
        every sample of the output as ``measured`` (unchanged), ``filled``, ``swapped_back``,
        ``kept_unrepaired`` or ``left_missing`` (these add up to ``samples``), and
        ``not_masked_missing`` for NaN samples outside the reasons asked for.
    time_origin_s
        The recording's own time stamp of its first frame (the report's times are relative to it).
    """

    source: str | None
    body_id: Any
    method: str
    max_gap_s: float | None
    reasons: tuple[str, ...]
    constrain: bool
    smooth: str | None
    n_frames: int
    n_joints: int
    flagged: tuple[Mapping[str, Any], ...] = ()
    filled: tuple[Mapping[str, Any], ...] = ()
    left_missing: tuple[Mapping[str, Any], ...] = ()
    swapped_back: tuple[Mapping[str, Any], ...] = ()
    totals: Mapping[str, Any] = field(default_factory=dict)
    kept_unrepaired: tuple[Mapping[str, Any], ...] = ()
    time_origin_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (plain lists, ints, floats, strings)."""
        return {
            "source": self.source,
            "body_id": thaw(self.body_id),
            "settings": {"method": self.method, "max_gap_s": self.max_gap_s,
                         "reasons": list(self.reasons), "constrain": self.constrain,
                         "smooth": self.smooth},
            "n_frames": self.n_frames,
            "n_joints": self.n_joints,
            "clock": CLOCK,
            "time_origin_s": self.time_origin_s,
            "totals": thaw(dict(self.totals)),
            "flagged": [dict(s) for s in self.flagged],
            "filled": [dict(s) for s in self.filled],
            "kept_unrepaired": [dict(s) for s in self.kept_unrepaired],
            "left_missing": [dict(s) for s in self.left_missing],
            "swapped_back": [dict(s) for s in self.swapped_back],
        }

    def summary(self) -> str:
        """One line for a terminal."""
        t = self.totals
        sw = t.get("swapped_back", 0)
        kp = t.get("kept_unrepaired", 0)
        return (f"{t.get('masked', 0)} samples flagged, {t.get('filled', 0)} filled with "
                f"{self.method}, " + (f"{sw} swapped back left/right, " if sw else "") +
                (f"{kp} kept unrepaired (the tracker's value, flagged; "
                 f"{len(self.kept_unrepaired)} spans), " if kp else "") +
                f"{t.get('left_missing', 0)} left missing ({len(self.left_missing)} spans)")


def build_report(
    motion: Motion,
    /,
    *,
    flags: Flags,
    reasons: Sequence[str],
    masked: NDArray[np.bool_],
    wrote: NDArray[np.bool_],
    swapped: NDArray[np.bool_],
    left: NDArray[np.bool_],
    kept: NDArray[np.bool_] | None = None,
    expected: Mapping[tuple[int, int], Mapping[str, Any]],
    method: str,
    max_gap_s: float | None,
    constrain: bool,
    smooth: str | None,
) -> Report:
    """The :class:`Report` of one repaired body from what the stages did.

    Parameters
    ----------
    motion
        The input body (before any stage).
    flags, reasons
        What the detectors found and which reasons were asked for.
    masked, wrote, swapped, left
        ``(n_frames, n_joints)`` masks: samples masked (NaN before the fill), written by the fill,
        exchanged back left/right, and masked samples left without a value.
    kept
        Masked samples the fill could not write that keep the tracker's value (None: none).
    expected
        Expected-error entries of :func:`skelfix.pipeline.expected_errors` by ``(joint, start)``.
    method, max_gap_s, constrain, smooth
        The settings used (``method`` and ``smooth`` as the stages named them).
    """
    rs = tuple(reasons)
    time = motion.time
    joints = motion.joints
    n = motion.n_frames
    flagged = []
    for s in flags.spans():
        if s["reason"] in rs:
            flagged.append({"reason": s["reason"],
                            **_span(s["joint"], s["start"], s["stop"], time)})
    if kept is None:
        kept = np.zeros_like(left)
    filled_spans = []
    left_spans = []
    kept_spans = []
    dt = frame_period(time)
    # the gap rule's verdict on every masked run, per sample (-1: not in a masked run)
    verdict = np.full(masked.shape, -1, dtype=np.int8)
    for j, a, b, c in zip(*(x.tolist() for x in gap_runs(masked, time, max_gap_s=max_gap_s)),
                          strict=True):
        verdict[a:b, j] = c
    for j in range(motion.n_joints):
        for a, b in runs(wrote[:, j]):
            ex = expected.get((j, a))
            more = {} if ex is None else {
                "expected_error_mm": ex["expected_error_mm"],
                "expected_error_from": ex["expected_error_from"]}
            filled_spans.append(_span(joints[j], a, b, time, method=method, **more))
        for a, b in runs(left[:, j]):
            why = WHY.get(int(verdict[a, j]), "the method could not estimate it")
            extra: dict[str, Any] = {"why": why}
            if 0 < a and b < n:
                extra["duration_s"] = float(time[b] - time[a - 1]) - dt
            left_spans.append(_span(joints[j], a, b, time, **extra))
        for a, b in runs(kept[:, j]):
            why = WHY.get(int(verdict[a, j]), "the method could not estimate it")
            by = [r for r in rs if flags[r][a:b, j].any()]
            more = {"duration_s": float(time[b] - time[a - 1]) - dt} if 0 < a and b < n else {}
            kept_spans.append(_span(joints[j], a, b, time, why=why, reasons=by, **more))
    swapped_spans = []
    for a_, b_ in motion.skeleton.symmetric_pairs:
        if a_ < b_ and swapped[:, a_].any():
            for a, b in runs(swapped[:, a_] & swapped[:, b_]):
                swapped_spans.append(_span(f"{joints[a_]}/{joints[b_]}", a, b, time))
    swapped_spans.sort(key=lambda s: (s["start"], s["joint"]))
    filled_spans.sort(key=lambda s: (s["start"], s["joint"]))
    left_spans.sort(key=lambda s: (s["start"], s["joint"]))
    kept_spans.sort(key=lambda s: (s["start"], s["joint"]))
    present_in = ~np.isnan(motion.positions[..., 0])
    unchanged = present_in & ~masked & ~swapped
    totals = {
        "samples": int(masked.size),
        "flagged": {r: int(flags[r].sum()) for r in rs},
        "masked": int(masked.sum()),
        "filled": int(wrote.sum()),
        "swapped_back": int(swapped.sum()),
        "kept_unrepaired": int(kept.sum()),
        "left_missing": int(left.sum()),
        "unchanged_observed": int(unchanged.sum()),
        "status": {"measured": int(unchanged.sum()), "filled": int(wrote.sum()),
                   "swapped_back": int((swapped & ~masked).sum()), "kept_unrepaired": int(kept.sum()),
                   "left_missing": int(left.sum()),
                   "not_masked_missing": int((~present_in & ~masked).sum())},
    }
    return Report(
        source=motion.meta.get("source"),
        body_id=motion.meta.get("body_id"),
        method=method,
        max_gap_s=max_gap_s,
        reasons=rs,
        constrain=constrain,
        smooth=smooth,
        n_frames=n,
        n_joints=motion.n_joints,
        flagged=tuple(flagged),
        filled=tuple(filled_spans),
        left_missing=tuple(left_spans),
        swapped_back=tuple(swapped_spans),
        totals=totals,
        kept_unrepaired=tuple(kept_spans),
        time_origin_s=float(time[0]) if n else 0.0,
    )
