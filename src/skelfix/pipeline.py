"""The whole repair: detect -> mask -> fill -> constrain -> smooth, with a report of what changed.

:func:`repair` is what ``skelfix repair`` runs on every body of a file. It never changes an observed
sample that was not flagged: the fill writes only masked (NaN) samples, the bone-length projection
moves only filled samples, and smoothing (when asked for) touches only filled samples unless told
otherwise.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import detect
from ._errors import ParameterError, check_param
from .constrain import bone_lengths, length_stats, unfilled_lengths
from .expected_error import expected_errors
from .filling import fill, get_method
from .flags import REASONS, Flags
from .gap_rule import check_max_gap_s
from .motion import Motion
from .report import Report, build_report
from .smoothing import smooth as _smooth

__all__ = ["repair", "run_stages", "Stages", "Report", "DEFAULT_REASONS",
           "DEFAULT_REASONS_NO_CONFIDENCE", "default_reasons", "expected_errors"]

#: what :func:`repair` masks by default: samples with no position and samples the tracker itself
#: marks as guessed (Azure LOW/NONE, Kinect Inferred/NotTracked). The geometric detectors
#: (``bone_length``, ``joint_limit``, ``collision``, ``jump``, ``left_right_swap``) are opt-in
#: (``reasons="all"`` or a list).
DEFAULT_REASONS: tuple[str, ...] = ("missing", "low_confidence")

#: what :func:`repair` masks by default in a recording with no confidence (optical mocap: BVH, C3D,
#: TRC): there is no tracker guess to find, so samples with no position and tracker glitches
#: (``jump``: a sample faster than any body moves, see :func:`skelfix.detect.jump`).
DEFAULT_REASONS_NO_CONFIDENCE: tuple[str, ...] = ("missing", "jump")


def default_reasons(motion: Motion, /) -> tuple[str, ...]:
    """The reasons :func:`repair` masks when none are given: :data:`DEFAULT_REASONS` for a tracker
    that reports confidence, :data:`DEFAULT_REASONS_NO_CONFIDENCE` for a source without it."""
    return DEFAULT_REASONS if motion.confidence is not None else DEFAULT_REASONS_NO_CONFIDENCE


def _reasons(reasons: str | Iterable[str] | None, motion: Motion) -> tuple[str, ...]:
    if reasons is None:
        return default_reasons(motion)
    if isinstance(reasons, str):
        if reasons == "all":
            return REASONS
        reasons = [r.strip() for r in reasons.split(",") if r.strip()]
    rs = tuple(reasons)
    for r in rs:
        check_param("repair", "reasons", r, r in REASONS, f"'all' or names from {REASONS}")
    return rs


def _detect(motion: Motion, reasons: tuple[str, ...], options: Mapping[str, Any]) -> Flags:
    return detect.find_problems(motion, reasons=list(reasons), **dict(options))


def _restore_kept(out: Motion, work: Motion, kept: NDArray[np.bool_], motion: Motion) -> Motion:
    """``out`` with the ``kept`` samples at ``work``'s (the tracker's) values, marked unrepaired.

    Written in place when ``out``'s array is the stages' own (not ``work``'s or the input
    ``motion``'s): no second take-sized array; ``out`` must not be used afterwards."""
    if not kept.any():
        return out
    pos = out.positions
    if (pos.flags.owndata and pos.dtype == np.float64 and not np.shares_memory(pos, work.positions)
            and not np.shares_memory(pos, motion.positions)):
        pos.setflags(write=True)   # the stages' own array (see above)
    else:
        pos = np.array(pos, dtype=np.float64, copy=True)
    pos[kept] = np.asarray(work.positions)[kept]
    pos.setflags(write=False)      # ours alone: the new Motion shares it
    return out.replace(positions=pos, unrepaired=np.asarray(out.unrepaired) | kept,
                       op="keep_unrepaired", params={"n": int(kept.sum())})


def _set_aside(filled: Motion, wrote: NDArray[np.bool_]) -> Callable[[Motion, bool], Motion]:
    """Hold the fill's output as the values it ``wrote`` only; the function returned rebuilds it
    from the motion the fill saw (a fill changes nothing else), bit for bit, as a Motion of its own
    (``fresh``: that motion was made for this and its array is taken over instead of copied)."""
    values = np.asarray(filled.positions)[wrote]
    shell = {f.name: getattr(filled, f.name) for f in fields(filled) if f.name != "positions"}

    def rebuild(masked: Motion, fresh: bool) -> Motion:
        pos = masked.positions
        if fresh and pos.flags.owndata:
            pos.setflags(write=True)
        else:
            pos = np.array(pos, copy=True)
        pos[wrote] = values
        pos.setflags(write=False)  # ours alone: the Motion shares it
        return Motion(positions=pos, **shell)
    return rebuild


@dataclass(frozen=True)
class Stages:
    """What :func:`run_stages` did to one body: the output and the masks the report is built from.

    ``flags`` are the detectors' findings, ``reasons`` the reasons asked for, ``work`` the input
    after any left/right swap-back, ``masked`` the samples that were NaN before the fill, ``wrote``
    the samples the fill wrote, ``swapped`` the samples exchanged back, ``kept`` the masked samples
    the fill could not write that keep the tracker's value (unrepaired), ``left`` the masked samples
    left without a value, ``expected`` the expected-error entries by ``(joint, start)``, ``method``
    and ``smooth`` the names the stages used.
    """

    out: Motion
    work: Motion
    flags: Flags
    reasons: tuple[str, ...]
    masked: NDArray[np.bool_]
    wrote: NDArray[np.bool_]
    swapped: NDArray[np.bool_]
    left: NDArray[np.bool_]
    kept: NDArray[np.bool_]
    expected: Mapping[tuple[int, int], Mapping[str, Any]]
    method: str
    smooth: str | None


def run_stages(
    motion: Motion,
    /,
    *,
    method: str,
    max_gap_s: float | None,
    smooth: str | None,
    reasons: tuple[str, ...],
    constrain: bool,
    smooth_only_filled: bool,
    drop_unrepaired: bool,
    method_params: Mapping[str, Any] | None,
    smooth_params: Mapping[str, Any] | None,
    detect_options: Mapping[str, Any] | None,
    expected_error: bool,
    swap_back: bool,
) -> Stages:
    """The stages of :func:`repair` (detect -> swap back -> mask -> fill -> constrain -> smooth), no report.

    The parameters are :func:`repair`'s, already checked (``reasons`` resolved to names).
    """
    rs = reasons
    swapped = np.zeros((motion.n_frames, motion.n_joints), dtype=bool)
    work = motion
    mask_rs = rs
    if swap_back and "left_right_swap" in rs:
        swaps = _detect(motion, ("left_right_swap",), detect_options or {})
        work, swapped = detect.swap_back(motion, swaps)
        rest = tuple(r for r in rs if r != "left_right_swap")
        flags = (_detect(work, rest, detect_options or {}) if rest
                 else Flags.empty(motion.n_frames, motion.joints)) | swaps
        mask_rs = rest
    else:
        flags = _detect(motion, rs, detect_options or {})
    masked_motion = detect.mask(work, flags, reasons=mask_rs) if mask_rs else work
    masked = np.isnan(masked_motion.positions[..., 0])
    fm = get_method(method, **dict(method_params or {}))
    # (memory: a masked motion made here is the fill's own scratch array, and is made again
    # where the expected-error pass needs it; see docs/benchmarks.md "Long takes")
    fresh = masked_motion is not work
    out = fill(masked_motion, method=fm, max_gap_s=max_gap_s, source=work if fresh else None)
    masked_motion = work
    # the masked samples the fill wrote (NaN before it, a value after); also right for a take
    # repaired before, whose filled mask already holds earlier fills
    wrote = masked & ~np.isnan(np.asarray(out.positions)[..., 0])
    expected: dict[tuple[int, int], dict[str, Any]] = {}
    left = masked & ~wrote
    # a flagged sample the fill could not write keeps the tracker's value (after any swap-back),
    # marked unrepaired: it goes back before the constraint, so that a filled joint's bone to a
    # kept one is constrained against the value the output holds (see _restore_kept)
    kept = (left & ~np.isnan(np.asarray(work.positions)[..., 0]) if not drop_unrepaired
            else np.zeros_like(left))
    lengths = stats = None
    restored = False
    if constrain and wrote.any():
        # computed once, shared with the pseudo-gap pass: the calibrated lengths and the length
        # statistics (kept tracker guesses count in neither; the kept samples are still NaN in
        # ``out`` here and excluded anyway, so this equals the measurement on the output with the
        # kept samples restored, which happens just before the constraint below)
        lengths = unfilled_lengths(out)
        stats = length_stats(out.positions, wrote | kept, out.skeleton, lengths, out.time)
    if expected_error and wrote.any():
        # (memory on long takes: the pass needs only the masked motion, so the fill's output waits
        # as the values it wrote and is rebuilt after it, see _set_aside)
        rebuild = _set_aside(out, wrote)
        del out
        for e in expected_errors(detect.mask(work, flags, reasons=mask_rs) if fresh else work, wrote,
                                 fm, constrain=constrain, lengths=lengths, stats=stats,
                                 source=work if fresh else None):
            expected[(e["joint"], e["start"])] = e
        out = rebuild(detect.mask(work, flags, reasons=mask_rs) if fresh else work, fresh)
    del masked_motion
    if constrain and wrote.any():
        # a flagged sample the fill could not write goes back before the constraint (see kept)
        out, restored = _restore_kept(out, work, kept, motion), True
        out = bone_lengths(out, lengths=lengths, stats=stats, in_place=True)   # ours alone
    smooth_name = None
    if smooth is not None:
        out = _smooth(out, method=smooth, only_filled=smooth_only_filled,
                      **dict(smooth_params or {}))
        smooth_name = out.history[-1]["params"]["method"]
        if constrain and wrote.any():
            # smoothing moves filled samples off their lengths again: project once more
            out = bone_lengths(out, lengths=lengths, stats=stats)
    if not restored or smooth is not None:  # nothing measured is lost (see above)
        out = _restore_kept(out, work, kept, motion)
    left = left & ~kept
    if swapped.any():  # skelfix changed these samples: say so in the output's filled mask
        out = out.replace(filled=np.asarray(out.filled) | swapped)
    before = np.asarray(motion.unrepaired)
    if before.any():  # a recording repaired before: what is filled or swapped now is repaired
        out = out.replace(unrepaired=(before & ~wrote & ~swapped) | kept)
    fill_params: Mapping[str, Any] = next(
        (h["params"] for h in reversed(out.history) if h["op"] == "fill"), {})
    return Stages(out=out, work=work, flags=flags, reasons=rs, masked=masked, wrote=wrote,
                  swapped=swapped, left=left, kept=kept, expected=expected,
                  method=str(fill_params.get("method", method)), smooth=smooth_name)


def repair(
    motion: Motion,
    /,
    *,
    method: str = "dsra",
    max_gap_s: float | None = 1.0,
    smooth: str | None = None,
    reasons: str | Iterable[str] | None = None,
    constrain: bool = True,
    smooth_only_filled: bool = True,
    drop_unrepaired: bool = False,
    method_params: Mapping[str, Any] | None = None,
    smooth_params: Mapping[str, Any] | None = None,
    detect_options: Mapping[str, Any] | None = None,
    expected_error: bool = True,
    swap_back: bool = True,
) -> tuple[Motion, Report]:
    """Detect, mask, fill, constrain and (optionally) smooth one body; report what changed.

    Parameters
    ----------
    motion
        One body (not modified). For a multi-body file call this once per body.
    method
        A fill method from :func:`skelfix.filling.methods` (default the paper's ``dsra``).
    max_gap_s
        Longest gap (seconds, > 0) to fill; ``None``: no limit (every gap with observed data on
        both sides). The rule is :mod:`skelfix.gap_rule`, the same in ``fill``, ``stream`` and
        ``batch``.
    smooth
        A smoothing method name (:func:`skelfix.smoothing.methods`) or None (no smoothing).
    reasons
        Which problems to mask: ``None`` = :func:`default_reasons` (``missing`` and
        ``low_confidence`` for a tracker with confidence; ``missing`` and ``jump`` for a source
        without, e.g. optical BVH), ``"all"``, a comma-separated string or a list of reason names
        (see :data:`skelfix.flags.REASONS`). ``report.reasons`` says which were checked.
    constrain
        Put the filled samples at plausible bone lengths (:func:`skelfix.constrain.bone_lengths`: the
        lengths at each gap's edges, relaxing toward the calibrated ones in long gaps),
        after filling and, when smoothing, once more after smoothing.
    smooth_only_filled
        Smoothing changes only filled samples (default). False smooths observed samples too.
    drop_unrepaired
        **Nothing measured is lost by default** (False): a flagged sample that cannot be filled
        (gap longer than ``max_gap_s``, at the start or end of the take, or the method could not
        estimate it) keeps the tracker's value if it had one, is marked in the output's
        ``unrepaired`` mask and is listed in ``report.kept_unrepaired`` with its reason and why.
        True deletes such samples (NaN; listed in ``report.left_missing``), as skelfix did before.
    method_params, smooth_params, detect_options
        Passed to the fill method, the smoother and :func:`skelfix.detect.find_problems`.
    expected_error
        Put an ``expected_error_mm`` on every filled span of the report (default): the same method
        fills same-length pseudo-gaps cut into the observed data beside each gap (one a side, in
        one more call of the method; :func:`expected_errors` with ``per_side=2`` cuts two a side,
        steadier but 1.63x the repair's CPU time with ``dsra`` on a 10-minute walk,
        docs/benchmarks.md, "the expected error, honest") and their mean error is reported
        (smoothing is not included); ``average`` hands over
        the pseudo-gap fills it made while scoring its candidates instead (see
        :meth:`skelfix.filling.average.Average.pseudo_fills`). False skips it.
    swap_back
        When ``left_right_swap`` is among ``reasons``: exchange each swapped left/right pair back
        (:func:`skelfix.detect.swap_back`; the tracker measured both joints, on the wrong sides)
        before the other detectors run, instead of masking and re-estimating them (default). The
        exchanged samples are marked ``filled`` in the output (skelfix changed them) and listed in
        ``report.swapped_back``; the constraint stage does not move them. False masks and fills
        them like any other flag.

    Returns
    -------
    (Motion, Report)
        The repaired motion (its ``filled`` mask marks every sample skelfix wrote; ``history``
        lists each stage) and the report.

    Notes
    -----
    Observed samples that were not flagged are bit-identical in the output unless
    ``smooth_only_filled=False``. Every sample of the output is one of: measured (unchanged),
    filled, swapped back, kept unrepaired (the tracker's value, flagged) or left missing (the
    tracker gave none, or ``drop_unrepaired``); ``report.totals["status"]`` counts each.

    Examples
    --------
    >>> import numpy as np
    >>> from skelfix import Motion, skeletons
    >>> sk = skeletons.get("kinect_v1")
    >>> t = np.arange(60) / 30
    >>> pos = np.tile(np.linspace(0, 1, 20)[None, :, None], (60, 1, 3)) + t[:, None, None]
    >>> pos[20:25, 7] = np.nan
    >>> fixed, report = repair(Motion(positions=pos, time=t, skeleton=sk), method="linear")
    >>> report.totals["filled"], bool(np.isfinite(fixed.positions).all())
    (5, True)
    """
    if not isinstance(motion, Motion):
        raise ParameterError(
            f"repair takes one skelfix.Motion; got {type(motion).__name__}. For a file with "
            "several bodies call repair on each (skelfix.read returns a list)."
        )
    max_gap_s = check_max_gap_s("repair", max_gap_s)
    check_param("repair", "constrain", constrain, isinstance(constrain, bool), "a bool")
    check_param("repair", "drop_unrepaired", drop_unrepaired, isinstance(drop_unrepaired, bool),
                "a bool")
    check_param("repair", "expected_error", expected_error, isinstance(expected_error, bool),
                "a bool")
    check_param("repair", "smooth_only_filled", smooth_only_filled,
                isinstance(smooth_only_filled, bool), "a bool")
    st = run_stages(motion, method=method, max_gap_s=max_gap_s, smooth=smooth,
                    reasons=_reasons(reasons, motion), constrain=constrain,
                    smooth_only_filled=smooth_only_filled, drop_unrepaired=drop_unrepaired,
                    method_params=method_params, smooth_params=smooth_params,
                    detect_options=detect_options, expected_error=expected_error,
                    swap_back=swap_back)
    report = build_report(motion, flags=st.flags, reasons=st.reasons, masked=st.masked,
                          wrote=st.wrote, swapped=st.swapped, left=st.left, kept=st.kept,
                          expected=st.expected,
                          method=st.method, max_gap_s=max_gap_s, constrain=constrain,
                          smooth=st.smooth)
    return st.out, report
