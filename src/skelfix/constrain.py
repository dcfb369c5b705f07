"""Constraint stage: plausible bone lengths in filled frames without moving observed joints.

This runs after filling and before smoothing. It works on any fill method's output. Each bone with
a filled end gets a target length per frame (:func:`length_targets`): the lengths observed at the
span's edges, interpolated, relaxing toward the subject's calibrated length only in gaps long
against the time over which that bone's observed length stays correlated, so that a filled joint
meets its observed neighbours without a step (a tracker's bone lengths drift with the pose; putting
a filled joint at the calibrated length while the observed frames beside it keep the drifted one
puts a jump into the motion at both edges). Then, in each frame where a bone touching a filled joint
lies outside its plausible interval, the filled joints connected to it are solved for together
(:func:`_solve`, the chain solve): the nearest pose to the fill, weighted so that a joint close to
its own observed frames hardly moves, in which every bone touching a filled joint has its length,
with every observed joint fixed (an elbow filled between an observed shoulder and an observed wrist
lands where the two spheres meet, nearest to the fill; where they do not meet, on the straight limb
between them). With the edge-following targets the correction of each filled sample fades in
over :data:`FADE_S` from the joint's nearest observed sample, so that the output keeps the fill's
velocity into the observed frames (no step at a span's edges, where a tracker's observed neighbour
jitters out of the interval), except where the fill is broken (a bone more than one interval width
outside its interval is mended in every frame). ``targets="calibrated"`` solves for the calibrated
lengths instead (no interval, no fade). Observed samples, and samples that are not marked ``filled``, are never
changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._errors import ParameterError, check_param
from .motion import Motion, observed_mask
from .skeleton import Skeleton

__all__ = ["bone_lengths", "constrain_array", "length_targets", "length_stats", "LengthStats",
           "project_bone_lengths", "TARGETS", "unfilled_lengths"]

#: what the filled bones are projected onto (see :func:`bone_lengths`)
TARGETS: tuple[str, ...] = ("edges", "calibrated")

_EPS = 1e-9
#: the length statistics of a bone come from at most this many stretches of this many frames
_STAT_CHUNKS = 8
_STAT_FRAMES = 1024
#: half-width of the plausible length interval, in standard deviations of the target (~95 %)
_BAND_SIGMAS = 2.0


def _as_frames(lengths: NDArray[np.float64], n: int, nj: int) -> NDArray[np.float64]:
    lf = np.asarray(lengths, dtype=np.float64)
    if lf.ndim == 1:
        return np.broadcast_to(lf, (n, nj))
    return lf


def project_bone_lengths(
    positions: NDArray[np.float64],
    movable: NDArray[np.bool_],
    skeleton: Skeleton,
    lengths: NDArray[np.float64],
    tolerance: NDArray[np.float64] | None = None,
    /,
    *,
    fade_frames: float = 0.0,
) -> NDArray[np.float64]:
    """Array kernel of :func:`bone_lengths`: move ``movable`` samples onto their target lengths.

    Parameters
    ----------
    positions
        ``(n_frames, n_joints, 3)``; not modified.
    movable
        ``(n_frames, n_joints)`` samples that may move (the filled ones).
    skeleton
        Hierarchy.
    lengths
        ``(n_joints,)`` length of the bone ending at each joint, the same in every frame, or
        ``(n_frames, n_joints)`` a target per frame (:func:`length_targets`). NaN = unknown: the
        joint is left where it is (in that frame).
    tolerance
        ``(n_frames, n_joints)`` half-width of the plausible interval around ``lengths`` (None =
        exact lengths): a bone whose length in the fill is inside ``lengths ± tolerance`` keeps
        it, one outside is moved to the nearest end of the interval.
    fade_frames
        Fade each sample's correction in over this many frames from the joint's nearest fixed
        sample (:func:`_fade`; 0 = none, the exact lengths in every frame). :func:`bone_lengths`
        and :func:`constrain_array` pass :data:`FADE_S` with edge-following targets.

    Returns
    -------
    ndarray
        A new array; samples not ``movable`` are bit-identical.
    """
    return _solve(np.array(positions, dtype=np.float64, copy=True), movable, skeleton, lengths,
                  tolerance, fade_frames)[0]


#: Gauss-Newton steps of the chain solve at most (a frame stops as soon as its lengths are met)
_GN_STEPS = 30
#: a bone counts as met when its length is this close to its interval (m)
_MET = 1e-9
#: relative compliance of each length constraint: keeps the normal equations regular where a
#: limb is straight or its targets cannot all be met (the error is then shared in proportion to
#: the bone lengths, and no fixed joint moves)
_COMPLIANCE = 1e-9
#: with a plausible interval (``tolerance``), a bone this close outside it (m) is left alone, and
#: one further out is moved to this distance from it: below any tracker's jitter, and where a limb
#: is nearly straight it saves a filled joint moving centimetres sideways for a fraction of a
#: millimetre of length (a step at the span's edge)
_SLACK = 0.75e-3
#: a connected set of filled joints moves where it moves at most _LEVER times as far as its
#: bones are off, and keeps the fill where it would move further (moving along a bone changes its
#: length one for one; a limb near straight between two observed joints turns millimetres of
#: length into centimetres of position)
_LEVER = 3.0
#: with edge-following targets, the correction of a filled sample fades in over this long (s) from
#: the nearest observed sample of the same joint (:func:`_fade`): the fill meets its observed
#: frames with its own velocity, and the constraint adds no velocity step where a span starts or
#: ends (a correction ``delta`` in the first filled frame is a velocity step of ``delta / dt``:
#: 1 cm at 30 Hz is 300 mm/s, the size of a tracker's own edge steps). The bones of the first
#: frames then keep part of the fill's length error.
FADE_S = 0.1


def _edge_distance(fixed: NDArray[np.bool_], rows: NDArray[np.intp], j: int) -> NDArray[np.float64]:
    """Frames from each of ``rows`` to the nearest frame where joint ``j`` is fixed (inf: none)."""
    n = fixed.shape[0]
    idx = np.arange(n)
    prev = np.maximum.accumulate(np.where(fixed[:, j], idx, -n - 1))[rows]
    nxt = np.minimum.accumulate(np.where(fixed[:, j], idx, 3 * n + 1)[::-1])[::-1][rows]
    d = np.minimum(rows - prev, nxt - rows).astype(np.float64)
    return np.where(d > n, np.inf, d)


def _fade(d: NDArray[np.float64], frames: float) -> NDArray[np.float64]:
    """Share of the correction kept ``d`` frames from the nearest observed sample: a smoothstep
    from 0 at ``d = 0`` (the observed frame) to 1 at ``d = frames + 1``, flat at both ends, so the
    corrected motion keeps the fill's velocity into the observed frames."""
    if not frames > 0:
        return np.ones_like(d)
    u = np.clip(d / (frames + 1.0), 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _fade_frames(time: NDArray[np.float64] | None) -> float:
    """:data:`FADE_S` in frames of ``time`` (30 Hz when there is no time)."""
    if time is None or np.size(time) < 2:
        return FADE_S * 30.0
    dt = float(np.median(np.diff(np.asarray(time, dtype=np.float64))))
    return FADE_S / dt if dt > 0 else FADE_S * 30.0


def _solve(
    out: NDArray[np.float64],
    movable: NDArray[np.bool_],
    skeleton: Skeleton,
    lengths: NDArray[np.float64],
    tolerance: NDArray[np.float64] | None = None,
    fade_frames: float = 0.0,
) -> tuple[NDArray[np.float64], int]:
    """The chain solve, in place on ``out``; also returns how many samples moved.

    In every frame where a bone touching a movable sample lies outside its interval
    (``lengths ± tolerance``), the movable samples connected to it (through bones between movable
    samples) are moved together to the nearest point, weighted, where every bone touching them lies
    inside its interval; the fixed samples around them stay where they are (both ends of a chain:
    an elbow filled between an observed shoulder and wrist lands where the two spheres meet,
    nearest to the fill; where they do not meet, on the straight limb between them). The weight of
    a movable sample is ``1 / d**2``, ``d`` the frames to the nearest fixed sample of the same
    joint, so of a set, the joint nearest its own observed frames moves least (a wrist whose span
    starts inside its elbow's keeps its edge, and the elbow, mid-span, takes the correction: no
    step where the wrist's span meets its observed frames). Gauss-Newton on the constraints'
    normal equations, batched over the frames that share one set of movable and fixed joints.

    A connected set whose move would be much longer than its bones were off (:data:`_LEVER`: a
    nearly straight limb between observed joints, where the lengths cannot be met without moving
    the joint centimetres sideways) keeps the fill in that frame instead.

    With ``fade_frames > 0`` the move of each sample is scaled by :func:`_fade` of its distance
    to the joint's nearest fixed sample (at 3 frames: 16 % of the correction in the frame next to
    an observed one, 50 % in the next, 84 %, then the whole of it from the fourth; no step at a
    span's edges), unless its connected set is broken in that frame (a bone more than one width
    of its interval outside it; at two widths the whole correction is kept whatever the distance).
    """
    n, nj = out.shape[:2]
    if n == 0 or nj == 0:
        return out, 0
    lf = _as_frames(lengths, n, nj)
    tol = None if tolerance is None else _as_frames(tolerance, n, nj) + _SLACK
    movable = np.asarray(movable, dtype=bool)
    moves = _solve_pass(out, movable, skeleton, lf, tol)
    if not moves:
        return out, 0
    fixed = None
    dist: dict[int, NDArray[np.float64]] = {}   # per joint, frames to its nearest fixed sample
    if fade_frames > 0:
        fixed = ~movable & np.isfinite(out[..., 0])
    n_moved = 0
    for fr, S, mv, gate, broken in moves:   # (each frame is in one group: every sample moves once)
        if fixed is not None:
            for i, j in enumerate(S):
                if int(j) not in dist:
                    dist[int(j)] = _edge_distance(fixed, np.arange(n), int(j))
                w = _fade(dist[int(j)][fr], fade_frames)
                gate[:, i] = gate[:, i] * np.maximum(w, broken[:, i])
        step = mv * gate[..., None]
        out[fr[:, None], S[None, :]] += step
        n_moved += int((step != 0).any(axis=2).sum())
    return out, n_moved


#: the binomial kernel (frames -2 .. 2) that smooths the first pass's correction in time
_SMOOTH = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0


def _solve_smooth(
    out: NDArray[np.float64],
    movable: NDArray[np.bool_],
    skeleton: Skeleton,
    lengths: NDArray[np.float64],
    tolerance: NDArray[np.float64] | None,
    fade_frames: float,
) -> tuple[NDArray[np.float64], int]:
    """The chain solve smoothed in time, in place on ``out``; also returns how many samples moved.

    A first pass of :func:`_solve` corrects each frame on its own; that correction, per joint, is
    smoothed over time (:data:`_SMOOTH`, a binomial kernel over five frames, over the joint's
    movable frames only and normalised there, so a correction that is the same in every frame of a
    span stays whole; in the frames the fade reaches, the first pass's faded correction is kept) and
    added to the fill; a second pass then meets the lengths the smoothing left outside their
    intervals, starting from that smoothed pose, so what it still has to move is small. Against
    one pass the correction kicks the motion less from frame to frame (where a connected set
    swings near the axis of two spheres, or the lever rule keeps the fill in one frame and not
    the next), and a set the lever rule kept in the first pass may meet its lengths in the second
    from the nearer pose.
    """
    mov = np.asarray(movable, dtype=bool) & np.isfinite(out[..., 0])
    cols = np.flatnonzero(mov.any(axis=0))
    rows = {int(j): np.flatnonzero(mov[:, j]) for j in cols}
    fill = {j: out[r, j].copy() for j, r in rows.items()}      # only the movable samples
    fixed = ~np.asarray(movable, dtype=bool) & np.isfinite(out[..., 0])
    _, n1 = _solve(out, movable, skeleton, lengths, tolerance, fade_frames)
    if n1 == 0:
        return out, 0
    half = _SMOOTH.size // 2
    for j, r in rows.items():
        d = out[r, j] - fill[j]
        if not d.any():
            continue
        sm = _SMOOTH[half] * d
        wsum = np.full(r.size, _SMOOTH[half])
        for k in range(1, half + 1):
            for off in (-k, k):
                i = np.searchsorted(r, r + off)
                hit = (i < r.size) & (r[np.minimum(i, r.size - 1)] == r + off)
                sm[hit] += _SMOOTH[half + k] * d[i[hit]]
                wsum[hit] += _SMOOTH[half + k]
        # the frames the fade reaches keep the first pass's correction (it is already faded there)
        keep = _edge_distance(fixed, r, j) <= fade_frames
        sm = sm / wsum[:, None]
        sm[keep] = d[keep]
        out[r, j] = fill[j] + sm
    _solve(out, movable, skeleton, lengths, tolerance, fade_frames)
    n_moved = sum(int((out[r, j] != fill[j]).any(axis=1).sum()) for j, r in rows.items())
    return out, n_moved


def _solve_pass(
    out: NDArray[np.float64],
    movable: NDArray[np.bool_],
    skeleton: Skeleton,
    lf: NDArray[np.float64],
    tol: NDArray[np.float64] | None,
) -> list[tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], NDArray[np.float64],
             NDArray[np.float64]]]:
    """One pass of the chain solve (see :func:`_solve`): the moves, ``out`` unchanged.

    In every frame where a bone touching a movable sample lies outside its interval
    (``lengths ± tolerance``), the movable samples connected to it (through bones between movable
    samples) are moved together to the nearest point, weighted, where every bone touching them lies
    inside its interval; the fixed samples around them stay where they are.
    """
    n, nj = out.shape[:2]
    parents = np.asarray(skeleton.parents)
    fin: NDArray[np.bool_] = np.isfinite(out[..., 0])
    mov: NDArray[np.bool_] = np.asarray(movable, dtype=bool) & fin
    fixed: NDArray[np.bool_] = ~np.asarray(movable, dtype=bool) & fin
    bones = np.array([c for c in range(nj) if parents[c] >= 0], dtype=np.intp)
    # frames where some bone touching a movable sample is outside its interval
    bad = np.zeros(n, dtype=bool)
    for c in bones:
        p = parents[c]
        rows = np.flatnonzero((mov[:, c] | mov[:, p]) & fin[:, c] & fin[:, p] & np.isfinite(lf[:, c]))
        if rows.size == 0:
            continue
        ln = _lengths_at(out, rows, c, p)
        w = 0.0 if tol is None else tol[rows, c]
        off = np.abs(ln - lf[rows, c]) - w > _MET
        bad[rows[off]] = True
    frames = np.flatnonzero(bad)
    if frames.size == 0:
        return []
    m_ = mov[frames]
    f_ = fin[frames]
    l_ok = np.isfinite(lf[frames])
    # a bone is a constraint in a frame where both ends are known, its length too, and one end moves
    bone_on = np.zeros((frames.size, nj), dtype=bool)
    bone_on[:, bones] = (f_[:, bones] & f_[:, parents[bones]] & l_ok[:, bones]
                         & (m_[:, bones] | m_[:, parents[bones]]))
    # inverse weight of each movable sample: d**2 frames to the joint's nearest fixed sample
    inv = np.zeros((frames.size, nj))
    for j in range(nj):
        sel = np.flatnonzero(m_[:, j])
        if sel.size:
            d = _edge_distance(fixed, frames[sel], j)
            inv[sel, j] = np.minimum(d, 1e4) ** 2
    # frames that share the movable joints and the bones that bind them are solved together
    sig = np.concatenate([m_, bone_on], axis=1)
    keys, inverse = np.unique(np.packbits(sig, axis=1), axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(inverse, kind="stable")
    bounds = np.flatnonzero(np.diff(inverse[order])) + 1
    moves = []
    for grp in np.split(order, bounds):
        row0 = grp[0]
        S = np.flatnonzero(m_[row0])
        B = np.flatnonzero(bone_on[row0])
        if S.size == 0 or B.size == 0:
            continue
        fr = frames[grp]
        moves.append(_solve_group(out, fr, S, B, parents, lf, tol, inv[grp][:, S]))
    return moves


def _solve_group(
    out: NDArray[np.float64],
    fr: NDArray[np.intp],
    S: NDArray[np.intp],
    B: NDArray[np.intp],
    parents: NDArray[np.intp],
    lf: NDArray[np.float64],
    tol: NDArray[np.float64] | None,
    inv: NDArray[np.float64],
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], NDArray[np.float64],
             NDArray[np.float64]]:
    """:func:`_solve_pass` for frames ``fr`` that share movable joints ``S`` and constraint bones
    ``B`` (each bone named by its child joint); ``inv`` ``(len(fr), len(S))`` inverse weights.
    Returns ``fr``, ``S``, the move of each sample ``(len(fr), len(S), 3)``, its gate (1: the
    move keeps; 0: the fill keeps) and how broken its connected set is in the fill (0: its bones
    are at most one interval width outside their intervals, as a tracker's own lengths stray; 1:
    two widths or more; see :func:`_solve`)."""
    bc, bp = B, parents[B]
    pos_in_s = {int(j): i for i, j in enumerate(S)}
    # incidence: d length_k / d x_j = G[k, j] * u_k
    G = np.zeros((B.size, S.size))
    for k, (c, p) in enumerate(zip(bc, bp, strict=True)):
        if int(c) in pos_in_s:
            G[k, pos_in_s[int(c)]] = 1.0
        if int(p) in pos_in_s:
            G[k, pos_in_s[int(p)]] = -1.0
    # the joints the group's bones touch, fixed ones included, in a local numbering
    J = np.unique(np.concatenate([S, bc, bp]))
    S_l, bc_l, bp_l = np.searchsorted(J, S), np.searchsorted(J, bc), np.searchsorted(J, bp)
    Y = out[fr[:, None], J[None, :]]  # (g, len(J), 3)
    f0 = Y[:, S_l].copy()             # the fill
    D0 = Y[:, bc_l] - Y[:, bp_l]
    L0 = np.sqrt(np.einsum("gkd,gkd->gk", D0, D0))
    del D0
    goal0 = lf[fr[:, None], B[None, :]]
    width = np.zeros_like(goal0) if tol is None else tol[fr[:, None], B[None, :]]
    lo, hi = goal0 - width, goal0 + width
    scale = float(np.nanmean(goal0)) if np.isfinite(goal0).any() else 1.0
    scale = scale if scale > 0 else 1.0
    active = np.zeros(goal0.shape, dtype=bool)
    todo = np.arange(fr.size)
    eye = np.eye(B.size)
    wk = 1.0 / np.where(goal0 > 0, goal0, scale)    # violations weigh per metre of bone

    def lengths_of(Yt: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        D = Yt[:, bc_l] - Yt[:, bp_l]
        return D, np.sqrt(np.einsum("gkd,gkd->gk", D, D))

    def merit(L: NDArray[np.float64], rows: NDArray[np.intp]) -> NDArray[np.float64]:
        v = np.maximum(np.maximum(lo[rows] - L, L - hi[rows]), 0.0)
        return (v * v * wk[rows]).sum(axis=1)

    Yt = Y[todo]
    D, L = lengths_of(Yt)
    for _ in range(_GN_STEPS):
        lo_t, hi_t = lo[todo], hi[todo]
        outside = (L < lo_t - _MET) | (L > hi_t + _MET)
        keep = outside.any(axis=1)
        if not keep.any():
            break
        todo, Yt, D, L = todo[keep], Yt[keep], D[keep], L[keep]
        lo_t, hi_t = lo_t[keep], hi_t[keep]
        act = active[todo] | outside[keep]
        active[todo] = act
        goal = np.clip(L, lo_t, hi_t)
        with np.errstate(invalid="ignore", divide="ignore"):
            U = D / L[..., None]
        deg = ~(L > _EPS)
        if deg.any():
            U[deg] = 1.0 / np.sqrt(3.0)
        im = inv[todo]
        X = Yt[:, S_l]
        # normal equations of the weighted nearest point under the linearised lengths
        A = np.einsum("ks,gs,ls->gkl", G, im, G) * np.einsum("gkd,gld->gkl", U, U)
        diag = np.einsum("gkk->gk", A)
        A += (_COMPLIANCE * diag * (goal / scale))[..., None] * eye
        rhs = (L - goal) + np.einsum("gkd,gkd->gk", U, np.einsum("ks,gsd->gkd", G, f0[todo] - X))
        # bones inside their interval do not bind: their multiplier is 0
        off = ~act
        A = np.where(off[:, :, None] | off[:, None, :], 0.0, A)
        A[:, np.arange(B.size), np.arange(B.size)] += off
        rhs = np.where(act, rhs, 0.0)
        lam = np.linalg.solve(A, rhs[..., None])[..., 0]
        full = f0[todo] - im[..., None] * np.einsum("ks,gk,gkd->gsd", G, lam, U) - X
        # a step that does not reduce the violation is halved (targets that cannot all be met,
        # where the linearisation overshoots); a frame whose step cannot be improved stops
        m0 = merit(L, todo)
        t = np.ones(todo.size)
        done = np.zeros(todo.size, dtype=bool)
        newY, newD, newL = Yt.copy(), D.copy(), L.copy()
        for _h in range(8):
            rows = np.flatnonzero(~done)
            cand = Yt[rows].copy()
            cand[:, S_l] = X[rows] + t[rows, None, None] * full[rows]
            cD, cL = lengths_of(cand)
            better = merit(cL, todo[rows]) < m0[rows]
            ok = rows[better]
            newY[ok], newD[ok], newL[ok] = cand[better], cD[better], cL[better]
            done[ok] = True
            if done.all():
                break
            t[~done] *= 0.5
        Y[todo] = newY
        # frames that could not improve stop where they are
        moving = done
        todo, Yt, D, L = todo[moving], newY[moving], newD[moving], newL[moving]
        if todo.size == 0:
            break
    after = Y[:, S_l]
    # the lever of the move: how far a joint of each connected set went against how far its bones
    # were off in the fill; a set that would move much further than that (a nearly straight limb
    # between observed joints whose lengths drift) keeps the fill
    comp = _components(S, bc, bp)
    disp = np.linalg.norm(after - f0, axis=2)                        # (g, s)
    viol = np.maximum(np.maximum(lo - L0, L0 - hi), 0.0)              # (g, b)
    gate = np.ones_like(disp)
    broken = np.ones_like(disp)
    with np.errstate(invalid="ignore", divide="ignore"):
        # each bone's violation in widths of its interval (no interval: always broken)
        rel = np.where(hi - goal0 > 0, viol / (hi - goal0), np.inf)
    bone_comp = np.array([comp[pos_in_s[int(c)]] if int(c) in pos_in_s else comp[pos_in_s[int(p)]]
                          for c, p in zip(bc, bp, strict=True)])
    for k in np.unique(comp):
        js = comp == k
        v = viol[:, bone_comp == k].sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            lever = disp[:, js].max(axis=1) / v
        # (all or nothing: half a move toward such a pose meets no length either)
        g_k = np.where(disp[:, js].max(axis=1) > 0, (lever <= _LEVER).astype(np.float64), 1.0)
        gate[:, js] = g_k[:, None]
        r_k = np.nan_to_num(rel[:, bone_comp == k], nan=0.0).max(axis=1, initial=0.0)
        broken[:, js] = np.clip(r_k - 1.0, 0.0, 1.0)[:, None]
    return fr, S, after - f0, gate, broken


def _components(S: NDArray[np.intp], bc: NDArray[np.intp], bp: NDArray[np.intp]) -> NDArray[np.intp]:
    """Label of the connected set (through bones between two of them) of each joint of ``S``."""
    lab = {int(j): int(j) for j in S}

    def find(j: int) -> int:
        while lab[j] != j:
            j = lab[j]
        return j
    for c, p in zip(bc, bp, strict=True):
        if int(c) in lab and int(p) in lab:
            a, b = find(int(c)), find(int(p))
            if a != b:
                lab[max(a, b)] = min(a, b)
    return np.array([find(int(j)) for j in S], dtype=np.intp)


def _stat_rows(n: int) -> NDArray[np.intp]:
    """``(n_stretches, n_frames)`` frames the length statistics use: at most :data:`_STAT_CHUNKS`
    stretches of :data:`_STAT_FRAMES` frames spread over the take (all frames of a short one), so
    a long take costs no more than a few minutes of it."""
    if n <= _STAT_FRAMES:
        return np.arange(n)[None, :]
    k_ch = min(_STAT_CHUNKS, int(np.ceil(n / _STAT_FRAMES)))
    starts = np.round(np.linspace(0, n - _STAT_FRAMES, k_ch)).astype(np.intp)
    return starts[:, None] + np.arange(_STAT_FRAMES)[None, :]


def _lengths_at(pos: NDArray[np.float64], rows: NDArray[np.intp], child: NDArray[np.intp],
                parent: NDArray[np.intp]) -> NDArray[np.float64]:
    """``|pos[rows, child] - pos[rows, parent]|`` (broadcast index arrays)."""
    d = pos[rows, child] - pos[rows, parent]
    return np.sqrt(np.einsum("...k,...k->...", d, d))


def _timescales(series: NDArray[np.float64], mu: NDArray[np.float64],
                max_lag: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Per bone, the correlation time (frames) of its length around ``mu``: an exponential fit.

    ``series`` is ``(n_stretches, n_frames, n_bones)`` (NaN where unknown; pairs are taken within
    each stretch, see :func:`_stat_rows`). The autocorrelation at lags
    ``1 .. max_lag`` (FFT over the known frames, pairs of known frames only) is fitted by
    ``log rho = c - lag / tau`` over the lags before it first drops under 0.1; the intercept ``c``
    absorbs the tracker's frame-to-frame jitter, so the targets stay continuous at the edges.
    ``inf`` where the correlation does not decay (the targets then interpolate the edges) or where
    fewer than 20 frames are known; ``0`` where the length is uncorrelated from one frame to the
    next. Also returns, per bone, the variance of the length around ``mu`` and its structure
    function ``sf[lag] = mean (L[t + lag] - L[t])**2`` over pairs of known frames, lags
    ``0 .. max_lag`` (NaN where fewer than 10 pairs); 0 and NaN where fewer than 20 frames are
    known.
    """
    n, nb = series.shape[1:]
    taus = np.full(nb, np.inf)
    var = np.zeros(nb)
    lag_max = max(min(max_lag, n - 1), 0)
    sf = np.full((lag_max + 1, nb), np.nan)
    if n < 4 or nb == 0:
        return taus, var, sf
    # (stretch, bone, frame): the transforms run along contiguous memory
    x = np.ascontiguousarray(np.moveaxis(series, 2, 1)) - mu[None, :, None]
    w = np.isfinite(x)
    x = np.where(w, x, 0.0)
    size = 1 << int(np.ceil(np.log2(x.shape[2] + lag_max + 1)))
    fx = np.fft.rfft(x, size, axis=2)
    fw = np.fft.rfft(w.astype(np.float64), size, axis=2)
    fx2 = np.fft.rfft(x * x, size, axis=2)
    spec = np.stack([(fx * np.conj(fx)).sum(axis=0).real, (fw * np.conj(fw)).sum(axis=0).real])
    cov, cnt = np.fft.irfft(spec, size, axis=2)[:, :, :lag_max + 1].transpose(0, 2, 1)
    cnt = np.rint(cnt)
    # sum over known pairs of (x[t] - x[t+l])**2 = sum x[t]**2 w[t+l] + w[t] x[t+l]**2 - 2 x x;
    # the second sum is the first one at lag -l
    c = np.fft.irfft((np.conj(fx2) * fw).sum(axis=0), size, axis=1)
    lag_i = np.arange(lag_max + 1)
    sq = (c[:, lag_i] + c[:, (-lag_i) % size]).T - 2 * cov
    with np.errstate(invalid="ignore", divide="ignore"):
        sf = np.where(cnt >= 10, np.clip(sq, 0.0, None) / np.where(cnt >= 10, cnt, 1.0), np.nan)
    sf[0] = 0.0
    lags = np.arange(lag_max + 1, dtype=np.float64)
    for k in range(nb):
        if cnt[0, k] < 20:
            continue
        s2 = cov[0, k] / cnt[0, k]
        if not s2 > 0:
            continue
        var[k] = s2
        good = cnt[1:, k] >= 10
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = np.where(good, cov[1:, k] / np.where(good, cnt[1:, k], 1.0) / s2, np.nan)
        stop = np.flatnonzero(~(rho > 0.1))
        last = int(stop[0]) if stop.size else rho.size
        if last == 0:
            taus[k] = 0.0
            continue
        if last < 2:
            # one usable lag: rho(1) alone, read as exp(-1 / tau)
            taus[k] = 1.0 / max(-np.log(min(rho[0], 0.999)), 1e-9)
            continue
        slope = np.polyfit(lags[1:last + 1], np.log(rho[:last]), 1)[0]
        taus[k] = np.inf if slope >= 0 else max(-1.0 / slope, 0.5)
    return taus, var, sf


@dataclass(frozen=True)
class LengthStats:
    """What :func:`length_targets` measures on a take's observed bone lengths, once per take.

    ``bones`` the joints whose bone (to the parent) has statistics; per bone, ``taus`` the
    correlation time of its length (seconds, :func:`_timescales`), ``var`` its variance around
    the calibrated length and ``sf`` its structure function (lags in frames, ``(n_lags, n_bones)``);
    ``dt`` the frame interval (s). Made by :func:`length_stats`; pass it to :func:`length_targets`
    (or :func:`constrain_array`) to reuse it, e.g. for the pseudo-gap fills of the expected error,
    which see the same take.
    """

    bones: NDArray[np.intp]
    taus: NDArray[np.float64]
    var: NDArray[np.float64]
    sf: NDArray[np.float64]
    dt: float


def length_stats(
    positions: NDArray[np.float64],
    unknown: NDArray[np.bool_],
    skeleton: Skeleton,
    lengths: NDArray[np.float64],
    time: NDArray[np.float64] | None = None,
    /,
) -> LengthStats:
    """The bone-length statistics of :func:`length_targets`, measured where no end is ``unknown``.

    ``unknown`` marks the samples whose lengths must not count (the filled ones, and any kept
    tracker guess); NaN samples never count.
    """
    pos = np.asarray(positions, dtype=np.float64)
    n, nj = pos.shape[:2]
    cal = np.asarray(lengths, dtype=np.float64)
    parents = np.asarray(skeleton.parents)
    bones = np.array([c for c in range(nj) if parents[c] >= 0 and np.isfinite(cal[c])], dtype=np.intp)
    if n == 0 or bones.size == 0:
        return LengthStats(bones, np.full(bones.size, np.inf), np.zeros(bones.size),
                           np.full((1, bones.size), np.nan), 1.0)
    t = np.arange(n, dtype=np.float64) if time is None else np.asarray(time, dtype=np.float64)
    par = parents[bones]
    unk = np.asarray(unknown, dtype=bool)
    finite = np.isfinite(pos[..., 0])
    known = finite[:, bones] & finite[:, par] & ~unk[:, bones] & ~unk[:, par]
    sr = _stat_rows(n)
    flat = sr.reshape(-1)
    sub = pos if flat.size == n else pos[flat]
    dd = sub[:, bones] - sub[:, par]
    series = np.where(known[flat], np.sqrt(np.einsum("ijk,ijk->ij", dd, dd)),
                      np.nan).reshape(sr.shape[0], sr.shape[1], bones.size)
    dt = float(np.median(np.diff(t))) if n > 1 else 1.0
    taus, var, sf = _timescales(series, cal[bones], max_lag=min(n // 2, 150))
    return LengthStats(bones, taus * dt, var, sf, dt)


def length_targets(
    positions: NDArray[np.float64],
    movable: NDArray[np.bool_],
    skeleton: Skeleton,
    lengths: NDArray[np.float64],
    time: NDArray[np.float64] | None = None,
    /,
    *,
    stats: LengthStats | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per frame, the length each bone with a movable end should have: it follows the gap's edges.

    For each bone and each frame where one of its ends is ``movable`` (and both are known), the
    target is the simple-kriging estimate of the bone's length from the lengths observed at the
    last and the next frame where both ends are fixed (the span's edges), with the calibrated
    length ``lengths`` as the mean and an exponential correlation whose time scale is measured on
    the bone's own observed lengths (:func:`_timescales`): a short gap interpolates the two edge
    lengths, so a filled joint meets its observed neighbours without a step; in a gap long
    against that time scale the target relaxes toward the calibrated length. An edge with no
    fixed frame on that side is left out (one-sided decay toward the calibrated length).

    Parameters
    ----------
    positions, movable, skeleton
        As :func:`project_bone_lengths`.
    lengths
        ``(n_joints,)`` calibrated length of the bone ending at each joint (NaN = unknown).
    time
        ``(n_frames,)`` seconds (default: frame indices); distances to the edges are measured in
        time, so dropped frames count.
    stats
        The bone-length statistics (:func:`length_stats`); default: measured here on the samples
        that are not ``movable``. Pass them to measure once and reuse (the repair measures them on
        its real fill and reuses them for the expected error's pseudo-gap fills).

    The second array is the half-width of the plausible interval around the target: two root mean
    square changes of the bone's observed length over the distance to the nearer edge (its
    structure function, measured on the same motion; at most two standard deviations of the
    length).
    :func:`project_bone_lengths` leaves a filled bone whose length is inside the interval as the
    fill made it, so a good fill is not pulled onto one noisy edge sample (a nearly straight leg
    turns millimetres of length into centimetres of knee position).

    Returns
    -------
    (ndarray, ndarray)
        ``(n_frames, n_joints)`` target and half-width; the calibrated length (and 0) in frames
        where no end of the bone is movable, NaN where the calibrated length is NaN.
    """
    pos = np.asarray(positions, dtype=np.float64)
    n, nj = pos.shape[:2]
    cal = np.asarray(lengths, dtype=np.float64)
    out = np.broadcast_to(cal, (n, nj)).copy()
    band = np.zeros((n, nj))
    if n == 0:
        return out, band
    t = np.arange(n, dtype=np.float64) if time is None else np.asarray(time, dtype=np.float64)
    parents = np.asarray(skeleton.parents)
    bones = np.array([c for c in range(nj) if parents[c] >= 0 and np.isfinite(cal[c])], dtype=np.intp)
    if bones.size == 0:
        return out, band
    par = parents[bones]
    mov = np.asarray(movable, dtype=bool)
    finite = np.isfinite(pos[..., 0])
    both = finite[:, bones] & finite[:, par]
    affected = both & (mov[:, bones] | mov[:, par])
    if not affected.any():
        return out, band
    known = both & ~mov[:, bones] & ~mov[:, par]
    if stats is None:
        stats = length_stats(pos, mov, skeleton, cal, t)
    elif not np.array_equal(stats.bones, bones):
        raise ParameterError(
            "length_targets: stats were measured for other bones (another skeleton or other "
            "calibrated lengths); fix: make them with length_stats on this take and lengths")
    taus, var, sf, dt = stats.taus, stats.var, stats.sf, stats.dt
    idx = np.arange(n)[:, None]
    # per bone, the last and the next frame where both ends are fixed (the span's edges)
    # (one bone at a time: no (n_frames, n_bones) index arrays on a long take)
    rows, k = np.nonzero(affected)
    prev, nxt = np.empty(rows.size, dtype=idx.dtype), np.empty(rows.size, dtype=idx.dtype)
    for kk in np.unique(k):
        sel = np.flatnonzero(k == kk)
        prev[sel] = np.maximum.accumulate(np.where(known[:, kk], idx[:, 0], -1))[rows[sel]]
        nxt[sel] = np.minimum.accumulate(np.where(known[:, kk], idx[:, 0], n)[::-1])[::-1][rows[sel]]
    mu = cal[bones[k]]
    tau = taus[k]
    has_a, has_b = prev >= 0, nxt < n
    pa, nb_ = np.clip(prev, 0, n - 1), np.clip(nxt, 0, n - 1)
    la = np.where(has_a, _lengths_at(pos, pa, bones[k], par[k]), mu) - mu
    lb = np.where(has_b, _lengths_at(pos, nb_, bones[k], par[k]), mu) - mu
    ta = np.where(has_a, t[rows] - t[pa], np.inf)
    tb = np.where(has_b, t[nb_] - t[rows], np.inf)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        # exponential correlation over the distance to each edge (tau 0: none; inf: total)
        pos_tau = (tau > 0) & np.isfinite(tau)
        safe = np.where(pos_tau, tau, 1.0)
        ra = np.where(pos_tau, np.exp(-ta / safe), (ta == 0) | np.isinf(tau))
        rb = np.where(pos_tau, np.exp(-tb / safe), (tb == 0) | np.isinf(tau))
        rd = np.where(pos_tau, np.exp(-(ta + tb) / safe), np.isinf(tau))
        den = 1.0 - rd**2
        two = has_a & has_b & (den > 1e-12)
        wa = np.where(two, (ra - rd * rb) / np.where(two, den, 1.0), ra)
        wb = np.where(two, (rb - rd * ra) / np.where(two, den, 1.0), rb)
        # edges so close against tau (or no decay measured) that the kriging system is
        # singular: interpolate between the edges
        lin = has_a & has_b & ~(den > 1e-12)
        wa = np.where(lin, tb / (ta + tb), wa)
        wb = np.where(lin, ta / (ta + tb), wb)
    wa = np.where(has_a, wa, 0.0)
    wb = np.where(has_b, wb, 0.0)
    out[rows, bones[k]] = mu + wa * la + wb * lb
    # how far the length really strays over the distance to the nearer edge (measured on this
    # bone), at most its whole variance
    near = np.rint(np.minimum(ta, tb) / dt)
    lag = np.clip(np.where(np.isfinite(near), near, 0), 0, sf.shape[0] - 1).astype(int)
    got = sf[lag, k]
    spread = np.where((near < sf.shape[0]) & np.isfinite(got), got, var[k])
    band[rows, bones[k]] = _BAND_SIGMAS * np.sqrt(np.minimum(spread, var[k]))
    return out, band


def unfilled_lengths(motion: Motion) -> NDArray[np.float64]:
    """:func:`skelfix.calibrate.bone_lengths` over the observed samples skelfix did not write."""
    pos = motion.positions
    use = observed_mask(motion) & ~np.asarray(motion.filled)
    out = np.full(motion.n_joints, np.nan)
    # one bone at a time (no copy of the positions); the same values, in the same (n, 1) layout,
    # as calibrate.median_bone_lengths on a copy with the other samples set to NaN
    for c, p in enumerate(motion.skeleton.parents):
        if p < 0:
            continue
        col = np.linalg.norm(pos[:, c] - pos[:, p], axis=1)
        col[~(use[:, c] & use[:, p])] = np.nan
        if np.isfinite(col).any():
            out[c] = np.nanmedian(col[:, None], axis=0)[0]
    return out


def bone_lengths(
    motion: Motion,
    /,
    *,
    lengths: NDArray[np.float64] | None = None,
    only_filled: bool = True,
    targets: str = "edges",
    stats: LengthStats | None = None,
    in_place: bool = False,
) -> Motion:
    """Put the filled samples of ``motion`` at plausible bone lengths (see :func:`length_targets`).

    Parameters
    ----------
    motion
        Input (typically the output of :func:`skelfix.fill`); not modified.
    lengths
        ``(n_joints,)`` length (m) of the bone ending at each joint; default: the median over
        the observed samples skelfix did not write (as :func:`skelfix.calibrate.bone_lengths`).
    only_filled
        Only samples marked ``filled`` may move (default and recommended). False lets every sample
        move, observed ones included.
    targets
        ``"edges"`` (default): each filled span's bones follow the lengths observed at its edges,
        relaxing toward ``lengths`` only where the gap is long against the time over which the
        bone's observed length stays correlated (:func:`length_targets`), so the constraint adds
        no step where the span meets observed data. ``"calibrated"``: every filled sample is put
        at ``lengths`` (the stage before skelfix 0.x; steps at the edges where the tracker's
        lengths drift).
    stats
        Bone-length statistics of :func:`length_stats` to reuse (default: measured on ``motion``'s
        samples that are not filled).
    in_place
        Write the result into ``motion``'s own positions array instead of a copy (no second
        take-sized array on a long take). Only for a caller that made ``motion`` itself and holds
        the only reference to it, such as :func:`skelfix.repair` with the fill's fresh output:
        ``motion`` must not be used afterwards. Falls back to a copy when the array is a view.

    Returns
    -------
    Motion
        A new Motion; with ``only_filled=True`` every sample not marked filled is bit-identical.

    Notes
    -----
    The filled joints of each connected set are solved for together (a filled parent is not
    trusted over an observed child; see the module's description). NaN samples stay NaN.

    Examples
    --------
    >>> import numpy as np
    >>> from skelfix import Motion, Skeleton
    >>> sk = Skeleton.generic("arm", ["shoulder", "elbow"], [-1, 0])
    >>> pos = np.array([[[0, 0, 0], [0.3, 0, 0]], [[0, 0, 0], [0.5, 0, 0]]], float)
    >>> m = Motion(positions=pos, time=[0, 1 / 30], skeleton=sk, filled=[[0, 0], [0, 1]])
    >>> round(float(bone_lengths(m).positions[1, 1, 0]), 2)   # to within the stage's slack
    0.3
    """
    check_param("bone_lengths", "only_filled", only_filled, isinstance(only_filled, bool), "a bool")
    check_param("bone_lengths", "targets", targets, targets in TARGETS, f"one of {TARGETS}")
    if lengths is None:
        lengths = unfilled_lengths(motion)
    lengths = np.asarray(lengths, dtype=np.float64)
    check_param("bone_lengths", "lengths", lengths.shape, lengths.shape == (motion.n_joints,),
                f"an array of shape ({motion.n_joints},)")
    filled = np.asarray(motion.filled, dtype=bool)
    movable = filled if only_filled else np.ones(filled.shape, dtype=bool)
    check_param("bone_lengths", "in_place", in_place, isinstance(in_place, bool), "a bool")
    pos = motion.positions
    if in_place and pos.flags.owndata and pos.dtype == np.float64:
        pos.setflags(write=True)   # the caller's own array (see in_place)
    else:
        pos = np.array(pos, dtype=np.float64, copy=True)
    if targets == "edges":
        goal, band = length_targets(pos, movable, motion.skeleton, lengths, motion.time,
                                    stats=stats)
        out, moved = _solve_smooth(pos, movable, motion.skeleton, goal, band,
                                   _fade_frames(motion.time))
        del goal, band
    else:
        out, moved = _solve(pos, movable, motion.skeleton, lengths)
    out.setflags(write=False)  # ours alone: the new Motion shares it instead of copying
    return motion.replace(positions=out, op="constrain",
                          params={"constraint": "bone_lengths", "only_filled": only_filled,
                                  "targets": targets, "n_moved": moved})


def constrain_array(
    positions: NDArray[np.float64],
    movable: NDArray[np.bool_],
    skeleton: Skeleton,
    lengths: NDArray[np.float64],
    time: NDArray[np.float64] | None = None,
    /,
    *,
    targets: str = "edges",
    stats: LengthStats | None = None,
) -> NDArray[np.float64]:
    """Array form of :func:`bone_lengths` (what :func:`skelfix.repair` and the bench run).

    ``targets="edges"`` projects onto :func:`length_targets` (with ``stats`` when given),
    ``"calibrated"`` onto ``lengths``. Returns a new array; samples not ``movable`` are
    bit-identical.
    """
    check_param("constrain_array", "targets", targets, targets in TARGETS, f"one of {TARGETS}")
    if targets == "edges":
        goal, band = length_targets(positions, movable, skeleton, lengths, time, stats=stats)
        return _solve_smooth(np.array(positions, dtype=np.float64, copy=True), movable, skeleton,
                             goal, band, _fade_frames(time))[0]
    return project_bone_lengths(positions, movable, skeleton, lengths)
