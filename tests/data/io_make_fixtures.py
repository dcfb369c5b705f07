"""How the ``io_*`` fixtures in this folder were made (run from the repository root).

They are CONVERSIONS of real recordings from the shared data folder, not invented numbers:

* ``io_azure_two_bodies.json``: Azure Kinect offline_processor JSON written by skelfix from
  sevivi ``squatting.csv.gz`` frames 0-29 (body 1) and ``walking.csv.gz`` frames 0-29 (body 2,
  re-timed onto the squatting time stamps so both bodies share frames, as a two-person capture does);
  positions, confidence levels and the squatting time stamps are the recordings' own, orientations
  are those of PyMoCapViewer's ``azure_orientations.csv`` frames 0-29 for both bodies.
* ``io_ntu_wavehand.skeleton``: NTU RGB+D layout written by skelfix from LabanotationSuite Kinect v2
  ``Ges01_wavehand.csv`` frames 0-59 (positions and TrackingState are the recording's own).

    SKELFIX_SHARED_DATA=<shared data folder> python tests/data/io_make_fixtures.py
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import skelfix
from skelfix import take_frames
from skelfix.io.azure_csv import read_orientations
from skelfix.io.azure_json import write_azure_json
from skelfix.io.ntu import write_ntu

HERE = Path(__file__).resolve().parent


def main() -> int:
    data = Path(os.environ.get("SKELFIX_SHARED_DATA", HERE.parent.parent.parent / "shared" / "data"))
    sq = take_frames(skelfix.read(data / "azure_kinect/sevivi/squatting.csv.gz"), slice(0, 30))
    wk = take_frames(skelfix.read(data / "azure_kinect/sevivi/walking.csv.gz"), slice(0, 30))
    wk = wk.replace(time=sq.time, meta={**wk.meta, "body_id": 2})
    q = read_orientations(data / "azure_kinect/pymocapviewer/azure_orientations.csv")[:30]
    write_azure_json([sq, wk], HERE / "io_azure_two_bodies.json", orientations=[q, q])
    laban = take_frames(skelfix.read(data / "kinect_v2/labanotation/Ges01_wavehand.csv"), slice(0, 60))
    write_ntu(laban, HERE / "io_ntu_wavehand.skeleton")
    return 0


if __name__ == "__main__":
    sys.exit(main())
