"""BVH forward kinematics: constant bone lengths, agreement with bvhio, analytic cases, units."""

from __future__ import annotations

import numpy as np
import pytest

import skelfix
from conftest import SHARED_DATA, shared
from skelfix.io.bvh import UNIT_SCALE, read_bvh

BVH_FILES = sorted(p.name for p in (SHARED_DATA / "mocap_bvh" / "cmu").glob("*.bvh")) or ["absent.bvh"]


@pytest.mark.parametrize("name", BVH_FILES)
def test_bone_lengths_constant_over_time(name):
    m = read_bvh(shared("mocap_bvh", "cmu", name), end_sites=True)
    worst = 0.0
    for p, c in m.skeleton.bones:
        length = np.linalg.norm(m.positions[:, c] - m.positions[:, p], axis=-1)
        if length[0] > 1e-9:
            worst = max(worst, float(np.max(np.abs(length - length[0])) / length[0]))
        else:  # zero-offset joints (e.g. CMU LHipJoint) stay on their parent
            assert np.max(length) < 1e-9
    assert worst < 1e-9


# units from PROVENANCE: (a) CMU units, pirouette/80_* centimetres, *_scaled metres
@pytest.mark.parametrize(("name", "unit"), [
    ("94_01.bvh", "cmu"), ("05_20-mb.bvh", "cmu"), ("pirouette.bvh", "cm"), ("80_52.bvh", "cm"),
    ("80_64.bvh", "cm"), ("60_01_scaled.bvh", "m"), ("61_10_scaled.bvh", "m"),
])
def test_units_decided_from_bone_lengths(name, unit):
    m = read_bvh(shared("mocap_bvh", "cmu", name))
    assert m.meta["units"] == unit
    # an adult's thigh is 0.25-0.5 m whatever the file's unit
    sk = m.skeleton
    thigh = next(j for j in ("LeftKnee", "LeftLeg", "lShin") if j in sk.joints)
    c = sk.index(thigh)
    length = np.linalg.norm(m.positions[0, c] - m.positions[0, sk.parents[c]])
    assert 0.25 < length < 0.5


def _bvhio_world(path, joints):
    bvhio = pytest.importorskip("bvhio")
    root = bvhio.readAsHierarchy(str(path))
    layout = root.layout()
    names = [j.Name for j, _, _ in layout]
    n = len(root.Keyframes)
    out = np.zeros((n, len(joints), 3))
    idx = [names.index(j) for j in joints]
    for f in range(n):
        root.loadPose(f)
        for k, i in enumerate(idx):
            p = layout[i][0].PositionWorld
            out[f, k] = (p.x, p.y, p.z)
    return out


@pytest.mark.parametrize(("name", "order"), [("pirouette.bvh", "ZXY"), ("05_20-mb.bvh", "ZYX")])
def test_positions_agree_with_bvhio(name, order):
    path = shared("mocap_bvh", "cmu", name)
    m = read_bvh(path)
    assert "".join(c[0] for c in m.meta["bvh_channels"][1]) == order
    ref = _bvhio_world(path, m.joints) * UNIT_SCALE[m.meta["units"]]
    diff = np.abs(ref - m.positions)
    # bvhio computes in float32 (glm): agreement to about 1e-6 of the body size
    assert diff.max() < 5e-6
    print(f"\n{name}: max |skelfix - bvhio| = {diff.max():.3g} m over {m.n_frames} frames x {m.n_joints} joints")


_BVH = """HIERARCHY
ROOT Hips
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition {rot}
  JOINT Arm
  {{
    OFFSET 100 0 0
    CHANNELS 3 {rot}
    End Site
    {{
      OFFSET 0 50 0
    }}
  }}
}}
MOTION
Frames: {n}
Frame Time: 0.04
{rows}
"""


def _write(tmp_path, rot, rows, name="t.bvh"):
    p = tmp_path / name
    p.write_text(_BVH.format(rot=rot, n=len(rows), rows="\n".join(rows)))
    return p


@pytest.mark.parametrize(("rot", "angles", "arm"), [
    # root rotation 90 deg about one axis moves the child offset (1 m along x) by hand-derived amounts
    ("Zrotation Yrotation Xrotation", "90 0 0", (0.0, 1.0, 0.0)),
    ("Zrotation Yrotation Xrotation", "0 90 0", (0.0, 0.0, -1.0)),
    ("Xrotation Yrotation Zrotation", "0 0 90", (0.0, 1.0, 0.0)),
    ("Yrotation Xrotation Zrotation", "90 0 0", (0.0, 0.0, -1.0)),
    # intrinsic composition R = Rz(90) Rx(90): x-axis -> y; the end site (0, 0.5, 0) -> Rz Rx y = Rz z = z
    ("Zrotation Xrotation Yrotation", "90 90 0", (0.0, 1.0, 0.0)),
])
def test_forward_kinematics_analytic(tmp_path, rot, angles, arm):
    p = _write(tmp_path, rot, [f"0 0 0 {angles} 0 0 0"])
    m = read_bvh(p, units="cm")
    np.testing.assert_allclose(m.positions[0, 1], arm, atol=1e-12)


def test_composition_order_matters_and_end_sites(tmp_path):
    p = _write(tmp_path, "Zrotation Xrotation Yrotation", ["0 0 0 90 90 0 0 0 0"])
    m = read_bvh(p, units="cm", end_sites=True)
    assert m.joints == ("Hips", "Arm", "Arm_End")
    # Rz(90) Rx(90) applied to (0, 0.5, 0): Rx takes y to z, Rz leaves z
    np.testing.assert_allclose(m.positions[0, 2] - m.positions[0, 1], (0, 0, 0.5), atol=1e-12)
    assert read_bvh(p, units="cm").n_joints == 2  # End Sites are not joints by default


_OFFSET_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 5 6 7
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Arm
  {
    OFFSET 100 0 0
    CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 50 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
10 20 30 0 0 0 1 2 3 0 0 0
10 20 30 90 0 0 1 2 3 0 0 0
"""


def test_position_channels_replace_offsets_like_bvhio(tmp_path):
    p = tmp_path / "off.bvh"
    p.write_text(_OFFSET_BVH)
    m = read_bvh(p, units="cm")
    # by hand: root at its channels (not offset + channels); the child at root + R (1, 2, 3)
    np.testing.assert_allclose(m.positions[:, 0] * 100, [[10, 20, 30], [10, 20, 30]], atol=1e-12)
    np.testing.assert_allclose(m.positions[:, 1] * 100, [[11, 22, 33], [8, 21, 33]], atol=1e-12)
    ref = _bvhio_world(p, m.joints) / 100
    np.testing.assert_allclose(m.positions, ref, atol=1e-6)


def test_root_translation_and_rate(tmp_path):
    p = _write(tmp_path, "Zrotation Yrotation Xrotation", ["10 20 30 0 0 0 0 0 0", "11 20 30 0 0 0 0 0 0"])
    m = read_bvh(p, units="cm")
    np.testing.assert_allclose(m.positions[:, 0], [[0.1, 0.2, 0.3], [0.11, 0.2, 0.3]], atol=1e-12)
    assert (m.fps, m.meta["frame_time_s"]) == (25.0, 0.04)
    np.testing.assert_allclose(m.time, [0, 0.04])


@pytest.mark.parametrize(("scale", "unit"), [(0.01, "m"), (0.3, "cmu"), (1.0, "cm"), (10.0, "mm")])
def test_unit_thresholds(tmp_path, scale, unit):
    # a 'body' whose rest pose spans 100 * scale units: 1, 30, 100, 1000
    text = _BVH.replace("OFFSET 100 0 0", f"OFFSET {100 * scale} 0 0")
    text = text.replace("OFFSET 0 50 0", f"OFFSET 0 {50 * scale} 0")
    p = tmp_path / "u.bvh"
    p.write_text(text.format(rot="Zrotation Yrotation Xrotation", n=1, rows="0 0 0 0 0 0 0 0 0"))
    assert read_bvh(p).meta["units"] == unit


def test_bvh_writer_is_delegated():
    from skelfix.io import formats

    spec = formats()["bvh"]
    assert spec.writer is not None and spec.writer.__module__ == "skelfix.io.bvh"


def test_bvh_rest_offsets_kept():
    m = skelfix.read(shared("mocap_bvh", "cmu", "94_01.bvh"))
    off = np.array(m.meta["bvh_offsets_m"])
    assert off.shape == (31, 3)
    sk = m.skeleton
    c = sk.index("LeftKnee")
    # the rest offset length equals the bone length in every frame
    length = np.linalg.norm(m.positions[:, c] - m.positions[:, sk.parents[c]], axis=-1)
    np.testing.assert_allclose(length, np.linalg.norm(off[c]), rtol=1e-12)
