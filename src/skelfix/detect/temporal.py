"""Temporal detectors: physically impossible jumps and left/right swaps between frames."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .._errors import check_param
from ..flags import Flags
from ..motion import Motion

__all__ = ["jump", "left_right_swap", "swap_back"]


def _positive(func: str, name: str, value: object) -> None:
    check_param(func, name, value,
                isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0,
                "a float > 0")


def _speeds(p: NDArray[np.float64], t: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """Indices of present samples of one joint and the speed into each (NaN for the first)."""
    idx = np.flatnonzero(~np.isnan(p[:, 0]))
    v = np.full(idx.size, np.nan)
    if idx.size > 1:
        v[1:] = np.linalg.norm(np.diff(p[idx], axis=0), axis=1) / np.diff(t[idx])
    return idx, v


def jump(motion: Motion, /, *, max_speed_mps: float = 10.0, max_accel_mps2: float = 400.0,
         max_span_s: float = 1.0) -> Flags:
    """Flag samples reached by a physically impossible jump.

    Speeds and accelerations use the real time stamps between consecutive *present* samples of each
    joint (a dropped frame is not a jump). A jump *event* is a step whose speed exceeds
    ``max_speed_mps``, or whose change of velocity over the local time step exceeds
    ``max_accel_mps2``. Events are paired: the samples from one event up to the next event within
    ``max_span_s`` are the displaced stretch (a one-frame spike flags one frame, a joint that jumps
    away and back flags what lay between). An event without a return flags only its own sample. Smaller
    one-sample spikes are caught by the centred acceleration: a sample where it exceeds
    ``max_accel_mps2`` and at least 1.5 times that of both neighbours is flagged.

    Notes
    -----
    The defaults are above what limbs reach in sport (a boxer's fist peaks near 10 m/s; at 30 Hz the
    tracker's noise gives accelerations of tens of m/s²), so they flag teleports, not fast motion.
    """
    _positive("jump", "max_speed_mps", max_speed_mps)
    _positive("jump", "max_accel_mps2", max_accel_mps2)
    _positive("jump", "max_span_s", max_span_s)
    pos = np.asarray(motion.positions)
    t = np.asarray(motion.time)
    n, nj = motion.n_frames, motion.n_joints
    flag = np.zeros((n, nj), dtype=bool)
    for j in range(nj):
        idx, v = _speeds(pos[:, j], t)
        if idx.size < 2:
            continue
        tt = t[idx]
        with np.errstate(invalid="ignore"):
            ev = v > max_speed_mps
        evs = np.flatnonzero(ev)
        used = np.zeros(idx.size, dtype=bool)
        for k in evs:
            if used[k]:
                continue
            later = evs[(evs > k) & (tt[evs] - tt[k] <= max_span_s)]
            if later.size:
                stop = later[0]
                flag[idx[k:stop], j] = True
                used[k:stop + 1] = True
            else:
                flag[idx[k], j] = True
                used[k] = True
        if idx.size > 2:
            # one-sample spikes below the speed limit: centred acceleration, local maximum only
            vel = np.diff(pos[idx, j], axis=0) / np.diff(tt)[:, None]
            acc = np.linalg.norm(np.diff(vel, axis=0), axis=1) / (0.5 * (tt[2:] - tt[:-2]))
            pad = np.concatenate(([0.0], acc, [0.0]))
            # a displaced sample bends the path twice as hard as its neighbours; a step (which the
            # speed test handles) bends it equally at both ends
            peak = (acc > max_accel_mps2) & (acc >= 1.5 * np.fmax(pad[:-2], pad[2:]))
            flag[idx[1:-1][peak], j] = True
    return Flags.single("jump", flag, motion.joints,
                        details={"max_speed_mps": max_speed_mps, "max_accel_mps2": max_accel_mps2})


def left_right_swap(motion: Motion, /, *, ratio: float = 0.5, min_separation_m: float = 0.1) -> Flags:
    """Flag frames where a left/right joint pair has exchanged places (the turning-gymnast failure).

    For each symmetric pair with parents (shoulders, elbows, wrists, hips, knees, ankles, ...) the cost
    of keeping the assignment between consecutive present frames, ``|L_t - L_{t-1}| + |R_t - R_{t-1}|``,
    is compared with the swapped one, ``|L_t - R_{t-1}| + |R_t - L_{t-1}|``. A pair swaps when the
    swapped cost is below ``ratio`` × the kept cost and the two joints lie at least
    ``min_separation_m`` apart (close joints cannot be told apart). Trackers swap whole limbs, so a
    pair whose parents form a pair (the hands below the wrists, the feet below the ankles) also
    swaps when its parent pair does, unless it clearly did not (its joints far enough apart to tell
    and its swapped cost not below its kept cost): hands held together follow the wrists they hang
    from. Each pair's swap state toggles at each swap; the frames in the minority state (the state
    held for fewer frames over the recording) are flagged, for both joints of the pair.
    """
    _positive("left_right_swap", "ratio", ratio)
    _positive("left_right_swap", "min_separation_m", min_separation_m)
    sk = motion.skeleton
    pos = np.asarray(motion.positions)
    n, nj = motion.n_frames, motion.n_joints
    flag = np.zeros((n, nj), dtype=bool)
    events: dict[str, list[int]] = {}
    rank = {j: k for k, j in enumerate(sk.order)}
    pairs = sorted(((a, b) for a, b in sk.symmetric_pairs if a < b), key=lambda p: rank[p[0]])
    toggled_at: dict[tuple[int, int], NDArray[np.bool_]] = {}  # per pair: swap at frame f
    for a, b in pairs:
        both = np.flatnonzero(~np.isnan(pos[:, a, 0]) & ~np.isnan(pos[:, b, 0]))
        if both.size < 2:
            continue
        L, R = pos[both, a], pos[both, b]
        keep = np.linalg.norm(L[1:] - L[:-1], axis=1) + np.linalg.norm(R[1:] - R[:-1], axis=1)
        swap = np.linalg.norm(L[1:] - R[:-1], axis=1) + np.linalg.norm(R[1:] - L[:-1], axis=1)
        sep = np.minimum(np.linalg.norm(L[1:] - R[1:], axis=1), np.linalg.norm(L[:-1] - R[:-1], axis=1))
        toggle = (swap < ratio * keep) & (sep >= min_separation_m)
        pa, pb = sk.parents[a], sk.parents[b]
        up = toggled_at.get((min(pa, pb), max(pa, pb)))
        if up is not None:  # the parent pair swapped here: follow it unless clearly not swapped
            clear_keep = (sep >= min_separation_m) & (swap >= keep)
            toggle |= up[both[1:]] & ~clear_keep
        at = np.zeros(n, dtype=bool)
        at[both[1:][toggle]] = True
        toggled_at[(a, b)] = at
        if not toggle.any():
            continue
        state = np.concatenate(([False], np.cumsum(toggle) % 2 == 1))
        minority = state if state.sum() * 2 <= state.size else ~state
        rows = both[minority]
        flag[rows, a] = True
        flag[rows, b] = True
        events[f"{sk.joints[a]}/{sk.joints[b]}"] = [int(both[k + 1]) for k in np.flatnonzero(toggle)]
    return Flags.single("left_right_swap", flag, motion.joints, details={"toggles": events})


def swap_back(motion: Motion, flags: Flags, /) -> tuple[Motion, NDArray[np.bool_]]:
    """Undo the left/right swaps that :func:`left_right_swap` found, instead of deleting them.

    In every frame where both joints of a symmetric pair are flagged ``left_right_swap``, the two
    joints exchange their positions (and confidences): the tracker measured both, it only put them
    on the wrong side, so the measurement is kept rather than masked and re-estimated.

    Returns
    -------
    (Motion, ndarray)
        The corrected motion (one ``swap_back`` history entry; ``filled`` unchanged) and the
        ``(n_frames, n_joints)`` mask of the samples that were exchanged.
    """
    if "left_right_swap" not in flags.masks:
        return motion, np.zeros((motion.n_frames, motion.n_joints), dtype=bool)
    f = np.asarray(flags["left_right_swap"], dtype=bool)
    pos = np.array(motion.positions, copy=True)
    conf0 = motion.confidence
    conf = None if conf0 is None else np.array(conf0, copy=True)
    done = np.zeros(f.shape, dtype=bool)
    pairs = {}
    for a, b in motion.skeleton.symmetric_pairs:
        rows = np.flatnonzero(f[:, a] & f[:, b] & ~done[:, a] & ~done[:, b])
        if rows.size == 0:
            continue
        pos[rows, a], pos[rows, b] = motion.positions[rows, b], motion.positions[rows, a]
        if conf is not None and conf0 is not None:
            conf[rows, a], conf[rows, b] = conf0[rows, b], conf0[rows, a]
        done[rows, a] = done[rows, b] = True
        pairs[f"{motion.skeleton.joints[a]}/{motion.skeleton.joints[b]}"] = int(rows.size)
    if not done.any():
        return motion, done
    return motion.replace(positions=pos, confidence=conf, op="swap_back",
                          params={"frames_per_pair": pairs}), done
