"""The benchmark: scorer correctness, gap placement, mask files, data grouping, the CLI."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pytest

from conftest import shared
from skelfix import Motion, ParameterError, skeletons
from skelfix.bench import from_motion, load_cases, run_benchmark, save_cases, score_gap, simulate_cases
from skelfix.bench.data import map_bvh, resample
from skelfix.bench.gaps import candidate_sets, real_templates
from skelfix.cli import main
from skelfix.filling import FillMethod

AZ = skeletons.get("azure_kinect")


def _synthetic(n: int = 300, seed: int = 0, lost_share: float = 0.0) -> Motion:
    """A body swaying smoothly, with some low-confidence samples."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30.0
    base = rng.normal(0, 0.3, (AZ.n_joints, 3))
    pos = base[None] + 0.05 * np.sin(2 * np.pi * 0.7 * t[:, None, None] + rng.uniform(0, 6, (1, AZ.n_joints, 3)))
    conf = np.ones((n, AZ.n_joints))
    if lost_share:
        for _ in range(int(lost_share * n)):
            j, a = rng.integers(AZ.n_joints), rng.integers(n - 8)
            conf[a:a + rng.integers(2, 8), j] = 0.5
    return Motion(positions=pos, time=t, skeleton=AZ, confidence=conf, meta={"fps": 30.0})


@dataclass(frozen=True, kw_only=True, eq=False)
class Oracle(FillMethod):
    """Returns the truth plus a constant offset (looked up by time stamp)."""

    name = "oracle"
    truth: np.ndarray = field(repr=False)
    truth_time: np.ndarray = field(repr=False)
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def fill_array(self, positions, time, /, *, fillable, skeleton):
        idx = np.searchsorted(self.truth_time, time)
        est = self.truth[idx] + np.asarray(self.offset_m)
        return np.where(fillable[..., None], est, positions)


@pytest.mark.parametrize(("offset", "expected_mm"), [
    ((0.0, 0.0, 0.0), 0.0),
    ((0.01, 0.0, 0.0), 10.0),
    ((0.003, 0.004, 0.0), 5.0),
    ((0.0, -0.02, 0.0), 20.0),
])
def test_scorer_oracle_and_constant_offset(offset, expected_mm):
    m = _synthetic()
    seq = from_motion(m, id="synthetic")
    meth = Oracle(truth=np.array(m.positions), truth_time=np.array(m.time), offset_m=offset)
    res = run_benchmark(sequences=[seq], methods=[meth], gap_frames=(6, 30),
                        patterns=("joint", "chain", "side"), modes=("two-sided",), reps=4, seed=3)
    assert len(res) == 6
    for r in res:
        assert r["n_gaps"] == 4
        assert r["filled_share"] == 1.0
        for key in ("med_mm", "median_mm", "p95_mm", "max_mm", "rmse_mm"):
            assert r[key] == pytest.approx(expected_mm, abs=1e-9), key


def test_score_gap_table():
    truth = np.zeros((5, 2, 3))
    filled = truth.copy()
    deleted = np.zeros((5, 2), bool)
    deleted[1:3, 1] = True
    filled[1, 1] = (0.003, 0.004, 0)   # 5 mm
    filled[2, 1] = (0.0, 0.0, 0.015)   # 15 mm
    s = score_gap(filled, truth, deleted, np.arange(5) / 30, parents=(-1, 0))
    assert (s.n_entries, s.n_filled) == (2, 2)
    assert s.med_mm == pytest.approx(10.0)
    assert s.max_mm == pytest.approx(15.0)
    assert s.sq_sum_mm2 == pytest.approx(25 + 225)


def test_unfilled_entries_are_not_scored_but_counted():
    truth = np.zeros((5, 1, 3))
    filled = truth.copy()
    deleted = np.zeros((5, 1), bool)
    deleted[1:3] = True
    filled[2] = np.nan
    s = score_gap(filled, truth, deleted, np.arange(5) / 30, parents=(-1,))
    assert (s.n_entries, s.n_filled, s.med_mm) == (2, 1, 0.0)


def _cases(seed: int, motion: Motion, patterns=("joint", "chain", "side", "real")):
    seq = from_motion(motion, id="s")
    tpl = real_templates({"s": (seq.observed, seq.truth.skeleton)})
    return seq, simulate_cases([("s", seq.observed, seq.truth.skeleton, 30.0)], gap_frames=(3, 15, 30),
                               patterns=patterns, reps=5, seed=seed, templates=tpl)


def test_masks_only_touch_observed_samples_with_context():
    m = _synthetic(n=400, lost_share=0.5)
    seq, cases = _cases(1, m)
    assert {c.pattern for c in cases} == {"joint", "chain", "side", "real"}
    for c in cases:
        assert c.mask.any()
        cols = np.flatnonzero(c.mask.any(axis=0))
        # deleted entries and 10 frames each side observed, not in the first / last second
        assert seq.observed[c.start - 10:c.stop + 10][:, cols].all()
        assert c.start >= 30 and c.stop <= m.n_frames - 30
        if c.pattern != "real":
            assert c.length == {3: 3, 15: 15, 30: 30}[c.gap_frames]


def test_same_seed_same_masks_other_seed_other_masks():
    m = _synthetic(n=400, lost_share=0.5)
    _, a = _cases(7, m)
    _, b = _cases(7, m)
    _, c = _cases(8, m)
    key = [(x.pattern, x.gap_frames, x.start, x.mask.tobytes()) for x in a]
    assert key == [(x.pattern, x.gap_frames, x.start, x.mask.tobytes()) for x in b]
    assert key != [(x.pattern, x.gap_frames, x.start, x.mask.tobytes()) for x in c]


def test_masks_roundtrip_and_rerun_scores_identical(tmp_path):
    m = _synthetic(n=400, lost_share=0.3)
    seq = from_motion(m, id="s")
    f = tmp_path / "masks.json"
    r1 = run_benchmark(sequences=[seq], methods=["linear", "spline"], gap_frames=(6,),
                       patterns=("joint", "side", "real"), modes=("two-sided",), reps=3, seed=5,
                       save_masks=f)
    back = load_cases(f, joints={"s": list(seq.truth.joints)})
    assert [(c.start, c.mask.tobytes()) for c in back] == [(c.start, c.mask.tobytes()) for c in r1.cases]
    r2 = run_benchmark(sequences=[seq], methods=["linear", "spline"], masks=f, modes=("two-sided",))
    assert [r["med_mm"] for r in r1] == [r["med_mm"] for r in r2]


def test_saved_masks_filtered_by_the_settings_given(tmp_path):
    m = _synthetic(n=400, lost_share=0.3)
    seq = from_motion(m, id="s")
    f = tmp_path / "masks.json"
    r1 = run_benchmark(sequences=[seq], methods=["linear"], gap_frames=(3, 6),
                       patterns=("joint", "side"), modes=("two-sided",), reps=3, seed=5, save_masks=f)
    r2 = run_benchmark(sequences=[seq], methods=["linear"], masks=f, modes=("two-sided",),
                       gap_frames=(6,), patterns=("side",), reps=2)
    kept = [(c.start, c.mask.tobytes()) for c in r1.cases
            if c.gap_frames == 6 and c.pattern == "side" and c.rep < 2]
    assert kept and [(c.start, c.mask.tobytes()) for c in r2.cases] == kept
    assert {(r["pattern"], r["gap_frames"]) for r in r2} == {("side", 6)}
    with pytest.raises(ParameterError, match="no saved case"):
        run_benchmark(sequences=[seq], methods=["linear"], masks=f, modes=("two-sided",),
                      gap_frames=(60,))


@pytest.mark.parametrize(("content", "match"), [
    ("{", "not valid JSON"),
    ('{"format": "other"}', "not a skelfix bench mask file"),
    ('{"format": "skelfix-bench-masks", "cases": [{"sequence": "nope"}]}', "not in the data given"),
])
def test_bad_mask_file(tmp_path, content, match):
    f = tmp_path / "m.json"
    f.write_text(content)
    with pytest.raises(ValueError, match=match):
        load_cases(f, joints={"s": ["A"]})


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"patterns": ("elbows",)}, "'patterns' parameter of bench"),
    ({"modes": ("offline",)}, "'modes' parameter of bench"),
    ({"methods": ("nosuch",)}, "'methods' parameter of bench"),
    ({"context_s": -1.0}, "'context_s' parameter of bench"),
])
def test_bad_parameters(kwargs, match):
    seq = from_motion(_synthetic(), id="s")
    with pytest.raises(ParameterError, match=match):
        run_benchmark(sequences=[seq], **kwargs)


@pytest.mark.parametrize(("pattern", "expected"), [
    ("chain", {("ELBOW_LEFT", "WRIST_LEFT", "HAND_LEFT", "HANDTIP_LEFT", "THUMB_LEFT"),
               ("KNEE_RIGHT", "ANKLE_RIGHT", "FOOT_RIGHT"),
               ("WRIST_RIGHT", "HAND_RIGHT", "HANDTIP_RIGHT", "THUMB_RIGHT")}),
])
def test_chain_sets(pattern, expected):
    got = {tuple(AZ.joints[i] for i in s) for s in candidate_sets(AZ, pattern)}
    assert expected <= got
    assert len(got) == 6


def test_linear_beats_nothing_and_spline_is_exact_on_a_cubic():
    # a trajectory cubic in time: the spline reproduces it, linear does not
    n = 200
    t = np.arange(n) / 30.0
    pos = np.zeros((n, AZ.n_joints, 3)) + 0.1 * np.arange(AZ.n_joints)[None, :, None]
    pos += (0.2 * t**3 - 0.5 * t**2 + t)[:, None, None]
    seq = from_motion(Motion(positions=pos, time=t, skeleton=AZ), id="cubic")
    res = run_benchmark(sequences=[seq], methods=["linear", "spline"], gap_frames=(15,),
                        patterns=("joint",), modes=("two-sided",), reps=3)
    by = {r["method"]: r for r in res}
    assert by["spline"]["med_mm"] < 1e-6
    assert by["linear"]["med_mm"] > 1.0


def test_resample_takes_every_fourth_frame_of_120_hz():
    t = np.arange(40) / 120.0
    pos = np.repeat(t[:, None, None], 3, axis=2).repeat(AZ.n_joints, axis=1)
    m = Motion(positions=pos, time=t, skeleton=AZ, meta={"fps": 120.0})
    r = resample(m)
    assert r.n_frames == 10 and r.fps == 30.0
    np.testing.assert_array_equal(r.time, t[::4])


def test_bvh_maps_onto_azure_joints():
    import skelfix

    m = skelfix.read(shared("mocap_bvh", "cmu", "05_20-mb.bvh"))
    mm = map_bvh(m)
    assert mm.skeleton.name == "azure_kinect_subset"
    assert {"PELVIS", "KNEE_LEFT", "WRIST_RIGHT", "HEAD"} <= set(mm.joints)
    knee = m.joints.index("LeftLeg")
    np.testing.assert_array_equal(mm.positions[:, mm.joints.index("KNEE_LEFT")], m.positions[:, knee])
    sk = mm.skeleton
    assert sk.joints[sk.parents[sk.index("KNEE_LEFT")]] == "HIP_LEFT"


def test_cli_quick_on_shared_data(tmp_path, capsys, shared_data):
    out_json, out_md = tmp_path / "b.json", tmp_path / "b.md"
    rc = main(["bench", "--data", str(shared_data / "azure_kinect"), "--data",
               str(shared_data / "mocap_bvh"), "--quick", "--modes", "two-sided",
               "--json", str(out_json), "--markdown", str(out_md)])
    assert rc == 0
    doc = json.loads(out_json.read_text())
    need = {"method", "group", "pattern", "gap_frames", "mode", "n_gaps", "med_mm", "median_mm", "p95_mm",
            "rmse_mm", "bone_err_mm", "seconds_per_gap"}
    assert doc["records"] and all(need <= set(r) for r in doc["records"])
    assert {r["group"] for r in doc["records"]} == {"azure", "mocap"}
    assert {r["method"] for r in doc["records"]} == {"linear", "pchip", "spline"}
    assert {"seed", "machine", "data", "skelfix_version"} <= set(doc["meta"])
    assert "**" in out_md.read_text()
    assert "### azure, two-sided" in capsys.readouterr().out


def test_cli_without_data_is_usage_error(capsys):
    assert main(["bench"]) == 2
    assert "--data" in capsys.readouterr().err


def test_cli_missing_folder_is_one_line_error(tmp_path, capsys):
    assert main(["bench", "--data", str(tmp_path / "nope"), "--quick"]) == 1
    err = capsys.readouterr().err
    assert "no such folder" in err and err.count("\n") == 1


def test_save_cases_requires_known_sequences(tmp_path):
    seq, cases = _cases(0, _synthetic(n=300), patterns=("joint",))
    f = save_cases(cases, tmp_path / "m.json", joints={"s": list(seq.truth.joints)})
    with pytest.raises(ValueError, match="not in the data given"):
        load_cases(f, joints={"other": list(seq.truth.joints)})


def test_markdown_bolds_the_best_fully_filled_method_and_gives_ratios():
    from skelfix.bench import to_markdown

    base = {"group": "azure", "mode": "two-sided", "pattern": "joint", "gap_frames": 6, "n_gaps": 3,
            "filled_share": 1.0, "p95_mm": 1.0, "bone_err_mm": 1.0, "seconds_per_gap": 0.001}
    recs = [{**base, "method": "linear", "med_mm": 20.0}, {**base, "method": "spline", "med_mm": 10.0},
            {**base, "method": "dsra", "med_mm": 5.0},
            {**base, "method": "static", "med_mm": 1.0, "filled_share": 0.5}]
    md = to_markdown(recs)
    row = next(line for line in md.splitlines() if line.startswith("| joint | 6 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # columns: pattern, gap, n, then baselines first (linear, spline), then ours (dsra, static)
    assert cells[3:] == ["20.0 (2.00×)", "10.0 (1.00×)", "**5.0 (0.50×)**", "1.0 (50% filled)"]


@pytest.mark.parametrize(("lookahead", "causal_methods", "expected"), [
    (0, None, {"linear"}),
    (0, ("spline",), {"spline"}),
    (0, "all", {"linear", "spline"}),
    (2, None, {"linear", "spline"}),
])
def test_causal_mode_runs_the_stream_compensator(lookahead, causal_methods, expected):
    seq = from_motion(_synthetic(), id="s")
    res = run_benchmark(sequences=[seq], methods=["linear", "spline"], gap_frames=(6,), patterns=("joint",),
                        modes=("two-sided", "causal"), reps=2, causal_methods=causal_methods,
                        lookahead=lookahead)
    assert {r["method"] for r in res if r["mode"] == "causal"} == expected
    assert {r["method"] for r in res if r["mode"] == "two-sided"} == {"linear", "spline"}
    assert all(r["filled_share"] is not None and r["error"] is None for r in res)
    assert res.meta["settings"]["lookahead"] == lookahead


def test_constrained_columns_score_the_repair_constraint_stage():
    # a rigid planar chain turning about its fixed root: linear fill cuts chords (bones too short);
    # the constraint stage puts a deleted interior joint back on the intersection of its two
    # bone spheres, which in the plane of motion is the truth, and a leaf at its exact length
    from skelfix import Skeleton

    sk = Skeleton.generic("planar", ["root", "a", "b", "c", "d"], [-1, 0, 1, 2, 3])
    n = 240
    t = np.arange(n) / 30.0
    ang = 1.5 * t
    rest = np.array([[0, 0], [0.30, 0.0], [0.55, 0.10], [0.75, 0.05], [0.90, 0.12]])
    c, s_ = np.cos(ang)[:, None], np.sin(ang)[:, None]
    pos = np.zeros((n, 5, 3))
    pos[..., 0] = c * rest[None, :, 0] - s_ * rest[None, :, 1]
    pos[..., 1] = s_ * rest[None, :, 0] + c * rest[None, :, 1]
    seq = from_motion(Motion(positions=pos, time=t, skeleton=sk), id="planar")
    res = run_benchmark(sequences=[seq], methods=["linear"], gap_frames=(15,), patterns=("joint",),
                        modes=("two-sided", "causal"), reps=6)
    two = next(r for r in res if r["mode"] == "two-sided")
    assert two["bone_err_mm"] > 10.0                      # chords: far off the bone lengths
    # lengths after the constraint: to within the stage's slack (0.75 mm) beside the interval
    assert two["bone_err_constrained_mm"] < 0.8
    assert two["med_constrained_mm"] < 0.5 * two["med_mm"]
    # the chords kink the motion at the edges; back on the arcs the kink is mostly gone
    assert two["vel_jump_constrained_mm_s"] < 0.5 * two["vel_jump_mm_s"]
    causal = next(r for r in res if r["mode"] == "causal")
    assert causal["bone_err_constrained_mm"] is None and causal["med_constrained_mm"] is None
    assert causal["vel_jump_constrained_mm_s"] is None


def test_constrained_columns_follow_drifting_tracker_lengths():
    # the same chain whose bones breathe by +-1.5 cm over 4 s (a tracker's pose-dependent drift):
    # the constraint must not pull the filled joints onto the median length
    from skelfix import Skeleton

    sk = Skeleton.generic("planar", ["root", "a", "b", "c", "d"], [-1, 0, 1, 2, 3])
    n = 240
    t = np.arange(n) / 30.0
    ang = 1.5 * t
    scale = 1.0 + 0.05 * np.sin(2 * np.pi * t / 4.0)
    rest = np.array([[0, 0], [0.30, 0.0], [0.55, 0.10], [0.75, 0.05], [0.90, 0.12]])
    c, s_ = np.cos(ang)[:, None], np.sin(ang)[:, None]
    pos = np.zeros((n, 5, 3))
    pos[..., 0] = scale[:, None] * (c * rest[None, :, 0] - s_ * rest[None, :, 1])
    pos[..., 1] = scale[:, None] * (s_ * rest[None, :, 0] + c * rest[None, :, 1])
    seq = from_motion(Motion(positions=pos, time=t, skeleton=sk), id="breathing")
    res = run_benchmark(sequences=[seq], methods=["pchip"], gap_frames=(6,), patterns=("joint",),
                        reps=8)
    two = res[0]
    assert two["bone_err_constrained_mm"] < 1.0        # inside the stage's plausible interval
    assert two["med_constrained_mm"] <= two["med_mm"] + 0.1
    assert two["vel_jump_constrained_mm_s"] <= two["vel_jump_mm_s"] + 1.0
