"""Peak memory of one writer above its input, on long takes (issue 12: every output format in
proportion).

The take is the recording tiled to each length (``repair_speed.tiled``, as ``long_take.py``), built
in a fresh process; then the process's peak resident memory is reset (Linux: ``/proc/self/clear_refs``)
and ``skelfix.write`` writes it in each format; the script prints the resident memory before the
write, the peak during it (``VmHWM``) and the difference, against the size of the positions array.
Native allocations (ezc3d's) are counted, as resident memory.

Run::

    python benchmarks/writer_memory.py PATH/TO/squatting.csv.gz --minutes 10 60 \\
        [--formats bvh,c3d,csv,json] [--before OTHER_CHECKOUT/src] [--workdir DIR]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import gc, sys, time
sys.path.insert(0, sys.argv[4])
from repair_speed import tiled
import skelfix
from skelfix.io._common import release_freed_heap

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024
    raise SystemExit(f"no {key} in /proc/self/status")

m = tiled(sys.argv[1], float(sys.argv[2]))
gc.collect()
release_freed_heap()
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")
base = status("VmRSS")
c0 = time.process_time()
skelfix.write(m, sys.argv[3])
cpu = time.process_time() - c0
print(f"{base:.1f} {status('VmHWM'):.1f} {m.positions.nbytes / 2**20:.1f} {cpu:.2f}")
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("recording")
    ap.add_argument("--minutes", type=float, nargs="+", default=[10.0, 60.0])
    ap.add_argument("--formats", default="bvh,c3d,csv,json")
    ap.add_argument("--before", default=None, metavar="SRC",
                    help="also run every write with PYTHONPATH=SRC (another checkout's src/), first")
    ap.add_argument("--workdir", default=None)
    args = ap.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="skelfix-writers-"))
    work.mkdir(parents=True, exist_ok=True)
    here = str(Path(__file__).resolve().parent)
    codes = [("now", os.environ.get("PYTHONPATH"))]
    if args.before:
        codes.insert(0, ("before", args.before))
    print(f"{'code':>6} {'minutes':>7} {'format':>6} {'rss MB':>7} {'peak MB':>8} {'added MB':>8} "
          f"{'pos MB':>7} {'added/pos':>9} {'cpu s':>6}")
    for minutes in args.minutes:
        for fmt in args.formats.split(","):
            for label, pp in codes:
                env = dict(os.environ)
                if pp:
                    env["PYTHONPATH"] = pp
                else:
                    env.pop("PYTHONPATH", None)
                out = work / f"take_{minutes:g}min_{label}.{fmt}"
                if out.exists():
                    out.unlink()
                res = subprocess.run([sys.executable, "-c", CHILD, args.recording, str(minutes), str(out), here],
                                     capture_output=True, text=True, env=env)
                if res.returncode != 0:
                    raise SystemExit(res.stderr[-2000:])
                base, peak, pos, cpu = map(float, res.stdout.split()[-4:])
                print(f"{label:>6} {minutes:7g} {fmt:>6} {base:7.1f} {peak:8.1f} {peak - base:8.1f} {pos:7.1f} "
                      f"{(peak - base) / pos:9.2f} {cpu:6.2f}", flush=True)


if __name__ == "__main__":
    main()
