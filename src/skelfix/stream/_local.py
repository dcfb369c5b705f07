"""One row of the per-coordinate window fills (``linear``, ``pchip``), computed locally.

The live compensator needs, for the frame it emits, the value the registered fill method would
write there if run on the buffered window. For the per-coordinate interpolations that value
depends only on a few of the joint's own samples around the gap: the two that bound it (``linear``)
and, for ``pchip``, the derivatives at those two knots, which :class:`scipy.interpolate.PchipInterpolator`
takes from the neighbouring knot on each side (the weighted harmonic mean of the two slopes, or the
one-sided three-point formula at the first and last knot). :func:`fill_row` computes exactly that,
for every joint at once, instead of building an interpolator per joint over the whole window; the
tests check it against the registered methods run on the window (to 1e-9).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..gap_rule import frame_period

__all__ = ["LOCAL_METHODS", "fill_row"]

#: the registered methods whose window fill :func:`fill_row` computes
LOCAL_METHODS = frozenset({"linear", "pchip"})
_TOL = 1e-9   # the gap rule's tolerance (skelfix.gap_rule)
# up to this many joints the pchip row is computed in Python floats, joint by joint: the same
# formulas in the same order (equal results), at about half the time of the array code for the
# one to four joints of the usual live gap (each array operation has a fixed cost of microseconds)
_SCALAR_MAX = 4


def _edge(h0: NDArray[np.float64], h1: NDArray[np.float64], m0: NDArray[np.float64],
          m1: NDArray[np.float64]) -> NDArray[np.float64]:
    """scipy's one-sided three-point derivative at an end knot (``PchipInterpolator._edge_case``)."""
    d = ((2 * h0 + h1)[:, None] * m0 - h0[:, None] * m1) / (h0 + h1)[:, None]
    s0 = np.sign(m0)
    mask = np.sign(d) != s0
    mask2 = (s0 != np.sign(m1)) & (np.abs(d) > 3.0 * np.abs(m0))
    d = np.where(mask, 0.0, np.where(mask2, 3.0 * m0, d))
    return d


def _inner(hl: NDArray[np.float64], hr: NDArray[np.float64], ml: NDArray[np.float64],
           mr: NDArray[np.float64]) -> NDArray[np.float64]:
    """scipy's derivative at an interior knot: weighted harmonic mean of the slopes, 0 at an extremum."""
    w1 = (2 * hr + hl)[:, None]
    w2 = (hr + 2 * hl)[:, None]
    zero = (np.sign(mr) != np.sign(ml)) | (mr == 0) | (ml == 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        whmean = (w1 / ml + w2 / mr) / (w1 + w2)
        d = 1.0 / whmean
    return np.where(zero, 0.0, d)


def fill_row(kind: str, pos: NDArray[np.float64], obs: NDArray[np.bool_], time: NDArray[np.float64],
             k: int, joints: NDArray[np.int64], max_gap_s: float | None) -> NDArray[np.float64]:
    """Row ``k`` of the ``kind`` fill of the window, for ``joints`` (missing at ``k``).

    Parameters
    ----------
    kind
        ``"linear"`` or ``"pchip"``.
    pos, obs, time
        The window: ``(W, J, 3)`` positions (NaN where not observed), ``(W, J)`` observed mask,
        ``(W,)`` strictly increasing times.
    k
        The row wanted.
    joints
        Joints missing at row ``k`` with an observed sample before and after it in the window.
    max_gap_s
        The gap rule's limit (None: no limit).

    Returns
    -------
    ``(J, 3)``: the fill at row ``k`` for those of ``joints`` whose gap the rule lets a fill write,
    NaN elsewhere.
    """
    nj = pos.shape[1]
    out = np.full((nj, 3), np.nan)
    if joints.size == 0:
        return out
    o = obs[:, joints]                                   # (W, m)
    w = o.shape[0]
    ar = np.arange(w)[:, None]
    # the knots bounding the gap through k: the last observed row before k, the first after it
    a = np.where(o[:k], ar[:k], -1).max(axis=0)
    b = np.where(o[k + 1:], ar[k + 1:], w).min(axis=0)
    if max_gap_s is not None:
        ok = time[b] - time[a] - frame_period(time) <= max_gap_s + _TOL
        joints, a, b, o = joints[ok], a[ok], b[ok], o[:, ok]
        if joints.size == 0:
            return out
    if kind == "pchip" and joints.size <= _SCALAR_MAX:
        return _pchip_scalar(out, pos, o, time, k, joints, a, b)
    ta, tb = time[a], time[b]
    xa, xb = pos[a, joints], pos[b, joints]
    s = time[k] - ta
    h = tb - ta
    m = (xb - xa) / h[:, None]
    if kind == "linear":
        wk = (s / h)[:, None]
        out[joints] = (1 - wk) * xa + wk * xb
        return out
    # neighbouring knots: the observed row before a (-1: a is the first knot) and after b (w: last)
    a2 = np.where(o & (ar < a[None, :]), ar, -1).max(axis=0)
    b2 = np.where(o & (ar > b[None, :]), ar, w).min(axis=0)
    first, last = a2 < 0, b2 >= w
    ia2, ib2 = np.maximum(a2, 0), np.minimum(b2, w - 1)
    ta2, tb2 = time[ia2], time[ib2]
    xa2, xb2 = pos[ia2, joints], pos[ib2, joints]
    hl = np.where(first, 1.0, ta - ta2)
    hr = np.where(last, 1.0, tb2 - tb)
    ml = np.where(first[:, None], 0.0, (xa - xa2) / hl[:, None])
    mr = np.where(last[:, None], 0.0, (xb2 - xb) / hr[:, None])
    # derivative at a: interior knot, or the first knot (edge formula over (a, b), (b, b2))
    # (each formula evaluated only where some joint needs it)
    da = (_inner(hl, h, ml, m) if not first.any() else _edge(h, hr, m, mr) if first.all()
          else np.where(first[:, None], _edge(h, hr, m, mr), _inner(hl, h, ml, m)))
    db = (_inner(h, hr, m, mr) if not last.any() else _edge(h, hl, m, ml) if last.all()
          else np.where(last[:, None], _edge(h, hl, m, ml), _inner(h, hr, m, mr)))
    two = first & last                                   # two knots only: a straight line
    da = np.where(two[:, None], m, da)
    db = np.where(two[:, None], m, db)
    hh = h[:, None]
    t = (da + db - 2 * m) / hh
    c0, c1 = t / hh, (m - da) / hh - t
    ss = s[:, None]
    out[joints] = ((c0 * ss + c1) * ss + da) * ss + xa
    return out


def _sign(x: float) -> float:
    return 1.0 if x > 0 else -1.0 if x < 0 else 0.0


def _edge_s(h0: float, h1: float, m0: float, m1: float) -> float:
    """:func:`_edge` for one coordinate."""
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    s0 = _sign(m0)
    if _sign(d) != s0:
        return 0.0
    if s0 != _sign(m1) and abs(d) > 3.0 * abs(m0):
        return 3.0 * m0
    return d


def _inner_s(hl: float, hr: float, ml: float, mr: float) -> float:
    """:func:`_inner` for one coordinate."""
    if _sign(mr) != _sign(ml) or mr == 0 or ml == 0:
        return 0.0
    w1 = 2 * hr + hl
    w2 = hr + 2 * hl
    return 1.0 / ((w1 / ml + w2 / mr) / (w1 + w2))


def _pchip_scalar(out: NDArray[np.float64], pos: NDArray[np.float64], o: NDArray[np.bool_],
                  time: NDArray[np.float64], k: int, joints: NDArray[np.int64], a: NDArray[np.int64],
                  b: NDArray[np.int64]) -> NDArray[np.float64]:
    """The pchip row of :func:`fill_row` for a few joints, in Python floats."""
    tk = float(time[k])
    for c, (j, ia, ib) in enumerate(zip(joints.tolist(), a.tolist(), b.tolist(), strict=True)):
        col = o[:, c]
        before = np.flatnonzero(col[:ia])
        after = np.flatnonzero(col[ib + 1:])
        first, last = before.size == 0, after.size == 0
        ta, tb = float(time[ia]), float(time[ib])
        h = tb - ta
        sk = tk - ta
        xa, xb = pos[ia, j].tolist(), pos[ib, j].tolist()
        if not first:
            ia2 = int(before[-1])
            ta2 = float(time[ia2])
            hl = ta - ta2
            xa2 = pos[ia2, j].tolist()
        if not last:
            ib2 = ib + 1 + int(after[0])
            tb2 = float(time[ib2])
            hr = tb2 - tb
            xb2 = pos[ib2, j].tolist()
        row = []
        for q in range(3):
            m = (xb[q] - xa[q]) / h
            if first and last:
                da = db = m                             # two knots only: a straight line
            else:
                ml = 0.0 if first else (xa[q] - xa2[q]) / hl
                mr = 0.0 if last else (xb2[q] - xb[q]) / hr
                da = _edge_s(h, hr, m, mr) if first else _inner_s(hl, h, ml, m)
                db = _edge_s(h, hl, m, ml) if last else _inner_s(h, hr, m, mr)
            t = (da + db - 2 * m) / h
            c0, c1 = t / h, (m - da) / h - t
            row.append(((c0 * sk + c1) * sk + da) * sk + xa[q])
        out[j] = row
    return out
