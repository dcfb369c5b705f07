"""The benchmark loop: cut gaps, fill them with every method through the public driver, score.

Each gap case is one fill call on one window of one sequence: the truth (observed samples only)
from ``context_s`` seconds before the gap to ``context_s`` after it, with the case's entries
deleted (NaN). Two-sided mode calls :func:`skelfix.fill` with ``max_gap_s=None``; causal mode
replays the window through :func:`skelfix.stream.run_causal` (``lookahead=0`` unless asked). Every
registered method goes through the same call on the same masks, so figures are comparable within
one run.
"""

from __future__ import annotations

import contextlib
import os
import platform
import time as _time
from collections.abc import Callable, Mapping
from collections.abc import Sequence as Seq
from importlib import import_module
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import __version__
from .._errors import ParameterError, SkelfixError, check_param
from ..calibrate import bone_lengths
from ..constrain import constrain_array, length_targets
from ..filling import FillMethod, fill, get_method
from ..filling import methods as registered_methods
from ..motion import Motion, take_frames
from .data import Sequence, load
from .gaps import GAP_FRAMES, MODES, PATTERNS, GapCase, load_cases, real_templates, save_cases, simulate_cases
from .metrics import GapScore, aggregate, score_gap

__all__ = ["run_benchmark", "BenchmarkResult", "QUICK", "machine_info", "causal_available"]

#: the ``--quick`` subset (CI, under a minute)
QUICK: dict[str, Any] = {
    "methods": ("linear", "pchip", "spline"),
    "gap_frames": (6, 30),
    "patterns": ("joint", "chain"),
    "reps": 3,
    "sequences_per_group": 1,
    "context_s": 2.0,
}
#: defaults of a full run, chosen so that every registered method on the shared recordings
#: finishes in under 20 minutes on 2 cores (docs/benchmarks.md has the measured time)
DEFAULTS: dict[str, Any] = {
    "reps": 5,
    "sequences_per_group": 4,
    "context_s": 2.0,
}

Progress = Callable[[int, int], None]


class BenchmarkResult(list):  # type: ignore[type-arg]
    """The records (``list[dict]``), with ``meta`` (run settings, data, machine) and ``cases``."""

    def __init__(self, records: Seq[dict[str, Any]], meta: dict[str, Any],
                 cases: Seq[GapCase] = ()) -> None:
        super().__init__(records)
        self.meta = meta
        self.cases = list(cases)


def _spread(seqs: Seq[Sequence], per_group: int) -> list[Sequence]:
    """At most ``per_group`` sequences of each group, spread evenly over the group's file order."""
    by_group: dict[str, list[Sequence]] = {}
    for s in seqs:
        by_group.setdefault(s.group, []).append(s)
    keep: set[str] = set()
    for members in by_group.values():
        if len(members) <= per_group:
            keep.update(s.id for s in members)
        else:
            idx = np.unique(np.round(np.linspace(0, len(members) - 1, per_group)).astype(int))
            keep.update(members[i].id for i in idx)
    return [s for s in seqs if s.id in keep]


def causal_available() -> bool:
    """True when :func:`skelfix.stream.run_causal` exists in this installation."""
    try:
        mod = import_module("skelfix.stream")
    except ModuleNotFoundError:
        return False
    return hasattr(mod, "run_causal")


def machine_info() -> dict[str, Any]:
    """CPU model, core count, platform and Python version of this machine."""
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "numpy": np.__version__}


def _resolve_methods(methods: Seq[str | FillMethod] | None) -> list[FillMethod]:
    if methods is None:
        return [get_method(n) for n in sorted(registered_methods())]
    out = []
    for m in methods:
        if isinstance(m, str) and m not in registered_methods():
            raise ParameterError(
                f"The 'methods' parameter of bench must name registered fill methods "
                f"{sorted(registered_methods())}. Got {m!r} instead.")
        out.append(get_method(m))
    return out


def _count_flags(detector: Callable[..., Any], motion: Motion) -> int | None:
    try:
        flags = detector(motion)
    except SkelfixError:
        return None
    return int(flags.any().sum())


def run_benchmark(
    data: Seq[str | os.PathLike[str]] = (),
    /,
    *,
    sequences: Seq[Sequence] | None = None,
    methods: Seq[str | FillMethod] | None = None,
    gap_frames: Seq[int] | None = None,
    patterns: Seq[str] | None = None,
    modes: Seq[str] | None = None,
    reps: int | None = None,
    seed: int = 0,
    masks: str | os.PathLike[str] | None = None,
    save_masks: str | os.PathLike[str] | None = None,
    quick: bool = False,
    context_s: float | None = None,
    sequences_per_group: int | None = None,
    groups: Seq[str] | None = None,
    causal_methods: Seq[str] | None = None,
    lookahead: int = 0,
    holdout_of: str | None = None,
    blas_threads: int | None = 1,
    progress: Progress | None = None,
    constrain_targets: str = "edges",
    causal_options: Mapping[str, Any] | None = None,
) -> BenchmarkResult:
    """Run the evaluation protocol of ``BENCHMARK.md``.

    Parameters
    ----------
    data
        Folders (or files) of recordings; read with :func:`skelfix.read` and grouped by tracker.
    sequences
        Already loaded sequences instead of ``data`` (see :func:`skelfix.bench.data.load`).
    methods
        Registered method names or :class:`~skelfix.filling.FillMethod` instances; default every
        registered method (``quick``: linear, pchip, spline).
    gap_frames
        Gap lengths in frames at 30 Hz; default 3, 6, 15, 30, 60.
    patterns
        From ``joint``, ``chain``, ``side``, ``real``; default all.
    modes
        ``two-sided`` and/or ``causal``; default both when :mod:`skelfix.stream` provides
        ``run_causal``, else two-sided only (``meta['modes_skipped']`` says so).
    reps
        Cases per sequence and setting; default :data:`DEFAULTS` (``quick``: 3). BENCHMARK.md's
        20 repetitions fit the time budget only for a few methods: pass ``reps=20`` for them.
    seed
        Placement seed.
    masks
        Load the gap cases from this file (written by ``save_masks``) instead of simulating them;
        ``gap_frames``, ``patterns`` and ``reps``, when given, then keep only the saved cases of
        those lengths, patterns and repetitions (``rep < reps``), and ``groups`` those groups.
    save_masks
        Write the cases used to this file.
    quick
        The small CI subset :data:`QUICK` (explicit arguments still win).
    context_s
        Seconds of the sequence kept on each side of a gap in the window that is filled
        (default 2).
    sequences_per_group
        Use only N sequences of each group, spread evenly over the group's files in path order
        (the first and the last included; default :data:`DEFAULTS`; ``quick``: 1; 0 = all).
    groups
        Use only these groups.
    causal_methods
        Methods run in causal mode, or ``"all"``. Default with ``lookahead=0``: ``dsra`` when
        registered, else the first method (at look-ahead 0 the stream compensator only
        extrapolates and never calls the fill method, so every method would score the same);
        with ``lookahead > 0``: all.
    lookahead
        Frames of look-ahead ``K`` of the stream compensator in causal mode (0 = purely causal).
    causal_options
        Other :class:`skelfix.stream.Compensator` options in causal mode (e.g. ``{"model":
        "prior"}``); ``meta["settings"]["causal_options"]`` records them.
    holdout_of
        ``"prior"``: score only recordings of subjects the shipped learned prior was never trained
        or validated on (:func:`skelfix.filling.prior.training_subjects`; ``docs/prior.md``).
    blas_threads
        Threads the BLAS library may use during the run (through ``threadpoolctl`` when it is
        installed; None leaves it alone). Each fill is a small problem, and a multi-threaded BLAS
        on small matrices is slower and makes timings noisy on a shared machine.
    progress
        Called as ``progress(done, total)`` after each fill (the CLI draws a bar with it).
    constrain_targets
        What the ``*_constrained`` columns project onto: ``"edges"`` (what ``skelfix repair``
        does, :func:`skelfix.constrain.length_targets`) or ``"calibrated"`` (the earlier stage,
        every filled bone at the sequence's calibrated length), for before/after comparisons.

    Returns
    -------
    BenchmarkResult
        One record per (method, group, pattern, gap_frames, mode) with the keys of
        ``BENCHMARK.md`` (``med_mm``, ``median_mm``, ``p95_mm``, ``max_mm``, ``rmse_mm``,
        ``bone_err_mm``, ``seconds_per_gap``, ...), and ``.meta``.

    Raises
    ------
    ParameterError
        Bad settings, or causal mode asked for when :mod:`skelfix.stream` is missing.
    """
    q = QUICK if quick else DEFAULTS
    # with saved masks, the settings the caller gave select among the saved cases
    pick_gaps, pick_patterns, pick_reps = gap_frames is not None, patterns is not None, reps is not None
    gap_frames = tuple(gap_frames if gap_frames is not None else q.get("gap_frames", GAP_FRAMES))
    patterns = tuple(patterns if patterns is not None else q.get("patterns", PATTERNS))
    reps = int(reps if reps is not None else q["reps"])
    context_s = float(context_s if context_s is not None else q["context_s"])
    per_group = sequences_per_group if sequences_per_group is not None else q["sequences_per_group"]
    if per_group == 0:
        per_group = None
    if methods is None and quick:
        methods = [m for m in QUICK["methods"] if m in registered_methods()]
    check_param("bench", "context_s", context_s, context_s > 0, "a float > 0")
    from ..constrain import TARGETS
    check_param("bench", "constrain_targets", constrain_targets, constrain_targets in TARGETS,
                f"one of {TARGETS}")
    for p in patterns:
        check_param("bench", "patterns", p, p in PATTERNS, f"names from {PATTERNS}")
    have_causal = causal_available()
    skipped_modes: list[str] = []
    if modes is None:
        modes = ("two-sided", "causal") if have_causal else ("two-sided",)
        if not have_causal:
            skipped_modes.append("causal")
    modes = tuple(modes)
    for md in modes:
        check_param("bench", "modes", md, md in MODES, f"names from {MODES}")
    if "causal" in modes and not have_causal:
        raise ParameterError(
            "Causal mode replays each case through skelfix.stream.run_causal, which this "
            "installation does not have yet; run with --modes two-sided.")
    meths = _resolve_methods(methods)
    if not meths:
        raise ParameterError("The 'methods' parameter of bench must name at least one method.")
    names = [m.name for m in meths]
    check_param("bench", "lookahead", lookahead, isinstance(lookahead, int)
                and not isinstance(lookahead, bool) and lookahead >= 0, "an int >= 0")
    if causal_methods is None and lookahead > 0:
        causal = set(names)
    elif causal_methods is None:
        causal = {"dsra"} if "dsra" in names else {names[0]}
    elif causal_methods == "all" or list(causal_methods) == ["all"]:
        causal = set(names)
    else:
        causal = set(causal_methods)
        for c in causal:
            check_param("bench", "causal_methods", c, c in names,
                        f"'all' or names from the methods being run {names}")

    t_start = _time.perf_counter()
    skipped_files: list[dict[str, str]] = []
    if sequences is None:
        if not data:
            raise ParameterError("bench needs recordings: give data folders (--data DIR).")
        sequences, skipped_files = load(data)
    all_seqs = list(sequences)
    seqs = [s for s in all_seqs if groups is None or s.group in groups]
    if holdout_of is not None:
        check_param("bench", "holdout_of", holdout_of, holdout_of == "prior", "'prior' or None")
        from ..filling.prior import subject_key, training_subjects
        seen = training_subjects()
        seqs = [s for s in seqs if subject_key(s.source) not in seen]
    if per_group is not None:
        seqs = _spread(seqs, per_group)
    if not seqs:
        raise ParameterError(f"bench found no sequences in the groups {list(groups or [])}.")
    by_id = {s.id: s for s in seqs}
    joints = {s.id: list(s.truth.joints) for s in seqs}

    if masks is not None:
        cases = [c for c in load_cases(masks, joints={s.id: list(s.truth.joints) for s in all_seqs})
                 if c.sequence in by_id and (not pick_gaps or c.gap_frames in gap_frames)
                 and (not pick_patterns or c.pattern in patterns) and (not pick_reps or c.rep < reps)]
        if not cases:
            raise ParameterError(f"bench: no saved case in {masks} matches the groups, patterns, gap "
                                 "lengths and repetitions asked for; widen them or drop them to score "
                                 "every saved case.")
    else:
        templates = real_templates({s.id: (~s.lost, s.truth.skeleton) for s in all_seqs
                                    if s.lost is not None}) if "real" in patterns else []
        cases = simulate_cases([(s.id, s.observed, s.truth.skeleton, s.fps) for s in seqs],
                               gap_frames=gap_frames, patterns=patterns, reps=reps, seed=seed,
                               templates=templates)
    if save_masks is not None:
        save_cases(cases, save_masks, joints=joints, seed=seed)

    detect = import_module("skelfix.detect")
    detectors = {k: getattr(detect, k, None) for k in ("joint_limit", "collision")}
    stream_run = import_module("skelfix.stream").run_causal if "causal" in modes else None
    lengths = {s.id: bone_lengths(s.truth) for s in seqs}

    with contextlib.ExitStack() as stack:
        if blas_threads is not None:
            try:
                from threadpoolctl import threadpool_limits  # optional dependency: the bench extra
            except ImportError:
                pass
            else:
                stack.enter_context(threadpool_limits(limits=blas_threads))
        scores, errors = _loop(cases, by_id, meths, modes, context_s, detectors, stream_run, lengths,
                               causal, lookahead, progress, constrain_targets,
                               dict(causal_options or {}))
    records = _records(scores, errors, cases, by_id)
    meta = {
        "skelfix_version": __version__,
        "seed": seed,
        "settings": {"methods": [m.name for m in meths],
                     "method_params": {m.name: m.get_params() for m in meths},
                     "gap_frames": list(gap_frames), "patterns": list(patterns),
                     "modes": list(modes), "reps": reps, "context_s": context_s, "quick": quick,
                     "holdout_of": holdout_of,
                     "masks": str(masks) if masks is not None else None,
                     "blas_threads": blas_threads,
                     "causal_methods": sorted(causal) if "causal" in modes else [],
                     "causal_options": dict(causal_options or {}),
                     "lookahead": lookahead, "constrain_targets": constrain_targets},
        "modes_skipped": skipped_modes,
        "data": [{"sequence": s.id, "group": s.group, "frames": s.truth.n_frames,
                  "fps": round(s.fps, 3), "file": Path(s.source).name} for s in seqs],
        "skipped_files": skipped_files,
        "n_cases": len(cases),
        "machine": machine_info(),
        "wall_s": _time.perf_counter() - t_start,
        "detectors": {k: v is not None for k, v in detectors.items()},
    }
    return BenchmarkResult(records, meta, cases)


_Key = tuple[str, str, str, int, str]


def case_window(seq: Sequence, case: GapCase, context_s: float
                ) -> tuple[int, NDArray[np.float64], NDArray[np.bool_], Motion]:
    """The window a method fills for ``case``: ``context_s`` seconds of ``seq`` on each side of the
    gap. Returns its first frame, the truth there, the deleted samples and the Motion to fill."""
    n = seq.truth.n_frames
    w = int(round(context_s * seq.fps))
    a, b = max(0, case.start - w), min(n, case.stop + w)
    truth = seq.truth.positions[a:b]
    deleted = case.deleted(b - a, offset=a)
    inp = np.array(truth, copy=True)
    inp[deleted] = np.nan
    return a, truth, deleted, Motion(positions=inp, time=seq.truth.time[a:b],
                                     skeleton=seq.truth.skeleton, meta=seq.truth.meta)


def _loop(cases: Seq[GapCase], by_id: Mapping[str, Sequence], meths: Seq[FillMethod],
          modes: Seq[str], context_s: float, detectors: Mapping[str, Any], stream_run: Any,
          lengths: Mapping[str, Any], causal: set[str], lookahead: int, progress: Progress | None,
          targets: str = "edges", causal_options: Mapping[str, Any] | None = None,
          ) -> tuple[dict[_Key, list[GapScore]], dict[_Key, str]]:
    scores: dict[_Key, list[GapScore]] = {}
    errors: dict[tuple[str, str, str, int, str], str] = {}
    runs = [(m, md) for m in meths for md in modes if md == "two-sided" or m.name in causal]
    total = len(cases) * len(runs)
    done = 0
    for c in cases:
        s = by_id[c.sequence]
        a, truth, deleted, m_in = case_window(s, c, context_s)
        gap_sl = slice(c.start - a, c.stop - a)
        base_counts: dict[str, int | None] = {}
        for k, det in detectors.items():
            if det is not None:
                base_counts[k] = _count_flags(det, take_frames(
                    Motion(positions=truth, time=m_in.time, skeleton=m_in.skeleton), gap_sl))
        for meth, md in runs:
            key = (meth.name, s.group, c.pattern, c.gap_frames, md)
            done += 1
            if key in errors:
                if progress is not None:
                    progress(done, total)
                continue
            t0 = _time.perf_counter()
            try:
                if md == "two-sided":
                    out = fill(m_in, method=meth, max_gap_s=None)
                else:
                    assert stream_run is not None
                    out = stream_run(m_in, lookahead=lookahead, method=meth, max_gap_s=None,
                                     **(causal_options or {}))
            except Exception as e:  # a method that crashes is reported, not fatal
                errors[key] = f"{type(e).__name__}: {e}"[:300]
                if progress is not None:
                    progress(done, total)
                continue
            dt = _time.perf_counter() - t0
            sc = score_gap(out.positions, truth, deleted, m_in.time,
                           parents=m_in.skeleton.parents, bone_lengths_m=lengths[s.id])
            sc.seconds, sc.n_frames = dt, m_in.n_frames
            if md == "two-sided":  # and after the repair's constraint stage (filled entries only)
                movable = deleted & np.isfinite(out.positions[..., 0])
                cpos = constrain_array(out.positions, movable, m_in.skeleton, lengths[s.id],
                                       m_in.time, targets=targets)
                if targets == "edges":
                    goal, band = length_targets(out.positions, movable, m_in.skeleton,
                                                lengths[s.id], m_in.time)
                else:
                    goal, band = lengths[s.id], None
                cs = score_gap(cpos, truth, deleted, m_in.time, parents=m_in.skeleton.parents,
                               bone_lengths_m=goal, bone_tolerance_m=band)
                sc.med_constrained_mm, sc.bone_err_constrained_mm = cs.med_mm, cs.bone_err_mm
                sc.vel_jump_constrained_mm_s = cs.vel_jump_mm_s
                sc.acc_jump_constrained_mm_s2 = cs.acc_jump_mm_s2
            for k, det in detectors.items():
                attr = "joint_limit_introduced" if k == "joint_limit" else "collisions_introduced"
                base = base_counts.get(k)
                if det is not None and base is not None:
                    got = _count_flags(det, take_frames(out, gap_sl))
                    setattr(sc, attr, None if got is None else got - base)
            scores.setdefault(key, []).append(sc)
            if progress is not None:
                progress(done, total)

    return scores, errors


def _records(scores: Mapping[_Key, list[GapScore]], errors: Mapping[_Key, str],
             cases: Seq[GapCase], by_id: Mapping[str, Sequence]) -> list[dict[str, Any]]:
    n_seq: dict[tuple[str, str, int], set[str]] = {}
    for cc in cases:
        n_seq.setdefault((by_id[cc.sequence].group, cc.pattern, cc.gap_frames), set()).add(cc.sequence)
    records = []
    for key in sorted(set(scores) | set(errors), key=lambda k: (k[1], MODES.index(k[4]),
                                                                PATTERNS.index(k[2]), k[3], k[0])):
        meth_name, group, pattern, g, md = key
        rec: dict[str, Any] = {"method": meth_name, "group": group, "pattern": pattern,
                               "gap_frames": g, "gap_s": g / 30.0, "mode": md}
        rec.update(aggregate(scores.get(key, [])))
        rec["n_sequences"] = len(n_seq.get((group, pattern, g), ()))
        rec["error"] = errors.get(key)
        records.append(rec)
    return records


def records_by(records: Seq[Mapping[str, Any]], /, **where: Any) -> list[Mapping[str, Any]]:
    """The records matching every ``key=value`` given."""
    return [r for r in records if all(r.get(k) == v for k, v in where.items())]
