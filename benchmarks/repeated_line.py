"""Reading time and peak memory of big single-repeated-line files (issue 12's "slow huge files").

One real frame line of each format is repeated until the file reaches ``--mb`` megabytes (the
header, where the format has one, is kept), then ``skelfix.read`` runs in a fresh process; the script
prints the wall and CPU time, the peak resident memory and how the read ended. Azure Kinect and
Kinect v2 rows get increasing time stamps (with one stamp repeated, the duplicate rule would reduce
the file to one frame); Kinect v1 and KERAAL files have no time stamps.

Run::

    python benchmarks/repeated_line.py --data ../shared/data --mb 200 [--workdir DIR]
        [--formats kinect_v1_csv,keraal] [--before OTHER_CHECKOUT/src]
"""

from __future__ import annotations

import argparse
import gzip
import os
import subprocess
import sys
import tempfile
from pathlib import Path

FILES = {
    "azure_csv": ("azure_kinect", "sevivi", "squatting.csv.gz"),
    "kinect_v2_csv": ("kinect_v2", "labanotation", "joints.csv"),
    "kinect_v1_csv": ("kinect_v1", "precog", "Seq3_4.csv"),
    "keraal": ("kinect_v2", "keraal", "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"),
}

CHILD = (
    "import resource, sys, time\n"
    "t0 = time.perf_counter(); c0 = time.process_time()\n"
    "import skelfix\n"
    "try:\n"
    "    m = skelfix.read(sys.argv[1]); how = f'{m.n_frames} frames'\n"
    "except skelfix.SkelfixError as e:\n"
    "    how = 'error: ' + str(e)[:120]\n"
    "print(f'{time.perf_counter() - t0:.2f} {time.process_time() - c0:.2f} '\n"
    "      f'{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} {how}')\n"
)


def build(fmt: str, src: Path, dst: Path, mb: float) -> None:
    raw = src.read_bytes()
    if raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    lines = raw.splitlines(keepends=True)
    header = lines[:1] if fmt in ("azure_csv", "kinect_v1_csv") else []
    row = lines[len(header)]
    n = int(mb * 1e6 / len(row))
    with open(dst, "wb") as f:
        f.writelines(header)
        if fmt in ("azure_csv", "kinect_v2_csv"):
            sep = b";" if fmt == "azure_csv" else b","
            rest = row.split(sep, 1)[1]
            step = 33333 if fmt == "azure_csv" else 333333
            for k in range(n):
                f.write(str(k * step).encode() + sep + rest)
        else:
            for _ in range(n):
                f.write(row)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--mb", type=float, default=200.0)
    ap.add_argument("--workdir", default=None)
    ap.add_argument("--formats", default=",".join(FILES), help="comma list of " + ", ".join(FILES))
    ap.add_argument("--before", default=None, metavar="SRC",
                    help="also read every file with PYTHONPATH=SRC (another checkout's src/), first")
    args = ap.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="skelfix-big-"))
    work.mkdir(parents=True, exist_ok=True)
    codes = [("now", os.environ.get("PYTHONPATH"))]
    if args.before:
        codes.insert(0, ("before", args.before))
    print(f"{'code':>6} {'format':<14} {'MB':>6} {'wall s':>7} {'cpu s':>7} {'peak MB':>8}  result")
    for fmt in args.formats.split(","):
        src = Path(args.data).joinpath(*FILES[fmt])
        dst = work / f"big_{fmt}{'.txt' if fmt == 'keraal' else '.csv'}"
        if not dst.exists():
            build(fmt, src, dst, args.mb)
        for label, pp in codes:
            env = dict(os.environ)
            if pp:
                env["PYTHONPATH"] = pp
            else:
                env.pop("PYTHONPATH", None)
            out = subprocess.run([sys.executable, "-c", CHILD, str(dst)], capture_output=True, text=True, env=env)
            wall, cpu, rss, how = (out.stdout.strip().split(" ", 3) + ["", "", "", out.stderr[-200:]])[:4]
            print(f"{label:>6} {fmt:<14} {dst.stat().st_size / 1e6:6.0f} {wall:>7} {cpu:>7} {rss:>8}  {how}",
                  flush=True)


if __name__ == "__main__":
    main()
