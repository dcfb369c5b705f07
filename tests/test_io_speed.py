"""Reading speed per format (pytest-benchmark; slow, run explicitly).

    .venv/bin/python -m pytest -m slow tests/test_io_speed.py --benchmark-columns=min,median,max
"""

from __future__ import annotations

import pytest

import skelfix
from conftest import shared

pytestmark = pytest.mark.slow

FILES = [
    (("azure_kinect", "pymocapviewer", "azure_positions.csv"), 1105),
    (("azure_kinect", "sevivi", "walking.csv.gz"), 686),
    (("kinect_v2", "labanotation", "joints.csv"), 371),
    (("kinect_v1", "precog", "Seq3_4.csv"), 245),
    (("kinect_v2", "keraal", "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"), 197),
    (("mocap_bvh", "cmu", "94_01.bvh"), 3602),
    (("c3d", "btk", "mocap36.c3d"), 1380),
    (("c3d", "btk", "Gait.c3d"), 487),
    (("c3d", "btk", "SprintMotion.trc"), 788),
]


@pytest.mark.parametrize(("parts", "n_frames"), FILES, ids=[f[0][-1] for f in FILES])
def test_read_speed(benchmark, parts, n_frames):
    path = shared(*parts)
    m = benchmark(skelfix.read, path)
    assert m.n_frames == n_frames


def test_skelfix_json_write_read_speed(benchmark, tmp_path):
    m = skelfix.read(shared("azure_kinect", "pymocapviewer", "azure_positions.csv"))
    out = tmp_path / "m.json"

    def round_trip():
        skelfix.write(m, out)
        return skelfix.read(out)

    r = benchmark(round_trip)
    assert r.positions.tobytes() == m.positions.tobytes()
