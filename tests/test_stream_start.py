"""Issue 10 (live-start): the pose model learned when a joint starts to be extrapolated.

``model="pose"`` learns, when a joint is lost, a ridge regression of its offset on the observed
joints of the buffered window (dual form: a Cholesky factor of the window's Gram matrix, shared
by every joint that starts in the same frame with the same anchor and training rows), and the
leave-one-out residuals of its training rows for the back-test (from the diagonal of the inverse
Gram matrix). Here each started joint's weights and residuals are recomputed the plain way, per
joint and from scratch: the weights by a fresh solve, the residuals by refitting the model
without each training row in turn.
"""

from __future__ import annotations

import numpy as np

from skelfix import skeletons
from skelfix.stream import Compensator
from skelfix.stream import _compensator as comp_mod

SK = skeletons.get("kinect_v2")
A = 80                                  # the frame the joints are lost
ARM = [5, 6, 7, 21, 22]                 # left elbow, wrist, hand, hand tip, thumb: anchor shoulder
LEG = [17, 18, 19]                      # right knee, ankle, foot: anchor right hip


def moving_body(seed: int = 3, n: int = 130, fps: float = 30.0) -> np.ndarray:
    """Every joint on its own slow smooth path with 2 mm noise; the arm and the leg lost from A
    for 30 frames; the left knee missing in a few frames of the window and lost from A too (its
    anchor and training rows differ from the leg's and the arm's), the left hand tip missing in
    two frames of the window (the arm's anchor, other training rows)."""
    rng = np.random.default_rng(seed)
    nj = SK.n_joints
    t = np.arange(n) / fps
    base = rng.normal(0.0, 0.3, (nj, 3)) + np.array([0.0, 1.0, 2.5])
    amp = rng.uniform(0.02, 0.15, (nj, 3))
    freq = rng.uniform(0.2, 1.2, (nj, 3))
    phase = rng.uniform(0.0, 2 * np.pi, (nj, 3))
    pos = base + amp * np.sin(2 * np.pi * freq * t[:, None, None] + phase)
    pos += rng.normal(0.0, 0.002, pos.shape)
    pos[A:A + 30, ARM + LEG] = np.nan
    pos[[40, 47, 55], 13] = np.nan
    pos[A:A + 30, 13] = np.nan
    pos[[35, 50], 21] = np.nan
    return pos


def _plain_model(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """Ridge weights of the centred ``y`` on the centred ``x``, solved afresh, and the ridge."""
    n = x.shape[0]
    xc = x - x.mean(axis=0)
    k = xc @ xc.T
    lam = comp_mod._POSE_RIDGE * float(np.trace(k)) / n + 1e-12
    alpha = np.linalg.solve(k + lam * np.eye(n), y - y.mean(axis=0))
    return xc.T @ alpha, lam


def _loo_residuals(x: np.ndarray, y: np.ndarray, lam: float) -> np.ndarray:
    """Each row's residual from the model refitted without it (same ridge, mean refitted)."""
    n = x.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        keep = np.arange(n) != i
        xm, ym = x[keep].mean(axis=0), y[keep].mean(axis=0)
        xc = x[keep] - xm
        alpha = np.linalg.solve(xc @ xc.T + lam * np.eye(n - 1), y[keep] - ym)
        out[i] = y[i] - (ym + (x[i] - xm) @ (xc.T @ alpha))
    return out


def test_started_pose_models_match_the_plain_per_joint_fit(monkeypatch):
    pos = moving_body()
    comp = Compensator(SK, lookahead=3, method="pchip", max_gap_s=None)
    checked: list[tuple[int, int]] = []
    keys: list[tuple[int, tuple[int, bytes]]] = []
    orig = Compensator._start_pose

    def spy(self, s, j, obs_e, e, last, x_last, r_last):
        n_before = sum(1 for k in self._pose_cache if isinstance(k, tuple) and len(k) == 2
                       and not isinstance(k[0], str))
        self._bt_res = None
        orig(self, s, j, obs_e, e, last, x_last, r_last)
        if not s.px_on[j]:
            return
        idx, ow, feat, feat_rows = self._pose_cache["feat"]
        rows = np.flatnonzero(ow[:, j] & feat_rows)
        a = int(s.px_anchor[j])
        assert np.array_equal(s.px_feat[j], feat)
        pw = s.pos[idx[rows]]
        x = (pw[:, feat] - pw[:, a:a + 1]).reshape(rows.size, -1)
        y = pw[:, j] - pw[:, a]
        w, lam = _plain_model(x, y)
        m3 = w.shape[0]
        np.testing.assert_allclose(s.px_w[j, :m3], w, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(s.px_xm[j, :m3], x.mean(axis=0), rtol=0, atol=1e-15)
        # the back-test's residuals: exactly leave-one-out where the leverage is not clipped
        ridx, res = self._bt_res
        assert ridx is idx
        loo = _loo_residuals(x, y, lam)
        np.testing.assert_allclose(res[rows], loo, rtol=1e-7, atol=1e-12)
        assert np.isnan(np.delete(res, rows, axis=0)).all()
        n_after = sum(1 for k in self._pose_cache if isinstance(k, tuple) and len(k) == 2
                      and not isinstance(k[0], str))
        keys.append((e, (a, rows.tobytes())))
        checked.append((e, j))
        assert n_after - n_before in (0, 1)

    monkeypatch.setattr(Compensator, "_start_pose", spy)
    for f in range(pos.shape[0]):
        comp.push(pos[f], t=f / 30.0)
    comp.flush()
    started = {j for _, j in checked}
    assert set(ARM + LEG + [13]) <= started
    # in the frame where the limbs were lost: joints sharing a factor (the arm's five, the
    # leg's three) and four different factors (arm, hand tip, leg, knee)
    first = [k for e, k in keys if e == A]
    assert len(first) == len(ARM + LEG) + 1
    assert len(set(first)) == 4


def _plain_backtest(x: np.ndarray, res: np.ndarray, tm: np.ndarray, nf: int,
                    damping_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The back-test's velocity and pose scales of one joint, per judged horizon, by loops:
    ``(H, 2)`` scales and ``(H,)`` whether the horizon had enough pairs."""
    n = x.shape[0]
    hs = comp_mod._BT_HS[comp_mod._BT_HS <= min(comp_mod._BT_H, n - 1)]
    out = np.zeros((hs.size, 2))
    good = np.zeros(hs.size, dtype=bool)
    for c, h in enumerate(hs.tolist()):
        sums = np.zeros(4)                          # d.pv, pv.pv, d.pp, pp.pp
        cnt = 0
        for r in range(nf - 1, n - h):
            num, den = np.zeros(3), 0.0
            for lag in range(1, nf):
                tau = tm[r - lag] - tm[r]
                num = num + tau * (x[r - lag] - x[r])
                den += tau * tau
            tau = tm[r + h] - tm[r]
            pv = num / den * (damping_s * (1.0 - np.exp(-tau / damping_s)))
            d = x[r + h] - x[r]
            pp = d - (res[r + h] - res[r])
            if not (np.isfinite(pv).all() and np.isfinite(pp).all()):
                continue
            cnt += 1
            sums += [d @ pv, pv @ pv, d @ pp, pp @ pp]
        out[c] = np.clip([sums[0] / max(sums[1], 1e-12), sums[2] / max(sums[3], 1e-12)], 0.0, 1.0)
        good[c] = cnt >= comp_mod._BT_MIN
    return out, good


def test_back_test_scales_match_a_plain_loop(monkeypatch):
    pos = moving_body()
    comp = Compensator(SK, lookahead=3, method="pchip", max_gap_s=None)
    seen: list[int] = []
    orig = Compensator._backtest_now

    def spy(self, s, js, x, res, tm):
        orig(self, s, js, x, res, tm)
        for c, j in enumerate(js):
            if not s.bt_on[j]:
                continue
            sc, good = _plain_backtest(x[:, c], res[:, c], tm, self.fit_frames, self.damping_s)
            hs = comp_mod._BT_HS[: sc.shape[0]]
            # each horizon 1.._BT_H from the nearest judged one at or below it
            for h in range(1, comp_mod._BT_H + 1):
                i = int(np.searchsorted(hs, h, side="right")) - 1
                judged = [k for k in range(i + 1) if good[k]]
                want = sc[judged[-1] if judged else 0]
                np.testing.assert_allclose(s.bt_w[j, h, :2], want, rtol=1e-9, atol=1e-12)
            seen.append(j)

    monkeypatch.setattr(Compensator, "_backtest_now", spy)
    for f in range(pos.shape[0]):
        comp.push(pos[f], t=f / 30.0)
    comp.flush()
    assert set(ARM + LEG) <= set(seen)
