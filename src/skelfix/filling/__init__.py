"""Gap filling: the registry of fill methods and the :func:`fill` driver.

Methods are registered parameter classes (see :class:`~skelfix.filling._base.FillMethod`). The CLI,
the benchmark and the contract tests all iterate over :func:`methods`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import gap_rule
from .._errors import check_param
from .._registry import Registry
from ..motion import Motion
from ._base import FillMethod, Gap, gaps
from ._curves import c1_edges as c1_edges_fix

__all__ = ["fill", "fillable_mask", "methods", "get_method", "register", "FillMethod", "Gap", "gaps"]

# method modules, imported on first use; a module registers its class(es) with @register
_MODULES = (
    "linear",
    "spline",      # pchip, spline
    "pattern",     # pattern (donor), rigid
    "pca",
    "kalman",
    "static",
    "dynamic",
    "dsra",
    "auto",
    "prior",       # learned pose prior (weights in skelfix/data/prior_weights.npz)
    "lds",         # low-rank time-delay (Hankel) completion, EM on the observed entries
    "hankel",      # time-delay embedded low-rank completion (missing-data M-SSA) around the gaps
    "average",     # model averaging over the others
    "peers",       # adapters to installed peer packages (gapfill); register only when importable
)
_REGISTRY: Registry[FillMethod] = Registry(__name__, _MODULES, base=FillMethod, caller="fill",
                                           kind="Fill method")


def register(cls: type[FillMethod]) -> type[FillMethod]:
    """Class decorator adding a fill method to the registry under ``cls.name``."""
    return _REGISTRY.register(cls)


def methods() -> dict[str, type[FillMethod]]:
    """Registered fill methods by name."""
    return _REGISTRY.all()


def get_method(method: str | FillMethod, /, **params: Any) -> FillMethod:
    """An instance of the method called ``method`` with ``params`` (or ``method`` itself)."""
    return _REGISTRY.get(method, **params)


def fillable_mask(
    positions: NDArray[np.float64],
    time: NDArray[np.float64],
    /,
    *,
    max_gap_s: float | None,
) -> NDArray[np.bool_]:
    """``(n_frames, n_joints)`` True for missing samples the driver lets a method write.

    The gap rule of :mod:`skelfix.gap_rule` applied to the NaN samples of ``positions``: a run of
    missing frames of one joint is fillable when it has an observed sample on both sides (no
    extrapolation off the ends of the recording) and, when ``max_gap_s`` is not None, its
    duration is at most ``max_gap_s``. The duration of a gap is the time between the observed
    samples that bound it minus one nominal frame period, so a gap of k frames at 30 Hz lasts
    k/30 s and frames the tracker dropped count too.
    """
    return gap_rule.fillable_mask(np.isnan(positions[..., 0]), time, max_gap_s=max_gap_s)


def fill(
    motion: Motion,
    /,
    *,
    method: str | FillMethod = "linear",
    max_gap_s: float | None = 1.0,
    source: Motion | None = None,
    c1_edges: bool = False,
    **params: Any,
) -> Motion:
    """Fill the missing samples (NaN) of ``motion``.

    Parameters
    ----------
    motion
        Input; not modified. Mask suspect samples first (:func:`skelfix.detect.mask`).
    method
        A registered method name (see :func:`methods`) or a :class:`FillMethod` instance.
    max_gap_s
        Longest gap (seconds, > 0) to fill; longer gaps stay missing. ``None`` (no limit) fills
        every gap that has observed data on both sides (:mod:`skelfix.gap_rule`).
    source
        The motion ``motion`` was made from by setting samples to NaN (:func:`skelfix.detect.mask`),
        for a caller that made ``motion`` for this call alone: the method then works in
        ``motion``'s own positions array, which is overwritten (no copy of a long take), and the
        samples it may not write are taken from ``source`` (NaN where ``motion`` has NaN). The
        result is the same.
    c1_edges
        After the method, remove the velocity step where each filled span meets the observed data
        (:func:`skelfix.filling._curves.c1_edges`: an offset that is zero at the edge frame and
        fades out over at most 0.15 s / half the span, correcting only the part of the mismatch
        above the observed data's velocity scatter). Off by default: it lowers PCA's and the
        Kalman smoother's error but not dsra's (``docs/benchmarks.md``, "Issue 10: C1 edges in
        the fill (edge-c1)").
    **params
        The method's parameters.

    Returns
    -------
    Motion
        A new Motion whose ``filled`` mask marks exactly the samples written; observed samples are
        bit-identical to the input.

    Notes
    -----
    Gaps at the start or end of the recording (no observed sample on one side) are never filled.
    A method may leave a fillable sample NaN when it cannot estimate it; it is then not marked filled.
    """
    max_gap_s = gap_rule.check_max_gap_s("fill", max_gap_s)
    check_param("fill", "c1_edges", c1_edges, isinstance(c1_edges, bool), "True or False")
    m = get_method(method, **params)
    pos = motion.positions
    fillable = fillable_mask(pos, motion.time, max_gap_s=max_gap_s)
    if not fillable.any():
        out = pos
        wrote = np.zeros_like(fillable)
    else:
        consume = (source is not None and pos.flags.owndata and pos.dtype == np.float64
                   and not np.shares_memory(pos, source.positions))
        present = ~np.isnan(pos[..., 0]) if consume else None
        if consume:
            scratch = pos
            scratch.setflags(write=True)   # the caller's own copy (see source)
        else:
            scratch = np.array(pos, copy=True)
        est = np.asarray(m.fill_array(scratch, motion.time, fillable=fillable, skeleton=motion.skeleton),
                         dtype=np.float64)
        del scratch
        if est.shape != pos.shape:
            raise RuntimeError(f"fill method {m.name!r} returned shape {est.shape}, expected {pos.shape}")
        wrote = fillable & np.isfinite(est).all(axis=2)
        if not est.flags.writeable or not est.flags.owndata:
            est = est.copy()
        if present is not None and source is not None:
            np.copyto(est, source.positions, where=(~wrote & present)[..., None])
            est[~wrote & ~present] = np.nan
        else:
            np.copyto(est, pos, where=~wrote[..., None])  # in place: no third take-sized array
        if c1_edges and wrote.any():   # after the copy: the edges' observed frames are the data's
            observed = ~np.isnan(pos[..., 0]) if present is None else present
            c1_edges_fix(est, observed, wrote, np.asarray(motion.time, dtype=np.float64))
        est.setflags(write=False)  # ours alone: the new Motion shares it instead of copying
        out = est
    return motion.replace(
        positions=out,
        filled=motion.filled | wrote,
        op="fill",
        params={"method": m.name, "max_gap_s": max_gap_s, **m.get_params(),
                **({"c1_edges": True} if c1_edges else {}),
                "n_filled": int(wrote.sum())},
    )
