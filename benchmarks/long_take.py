"""Time and peak memory of the ``skelfix repair`` command on long takes (1, 10, 60 minutes).

A real Azure Kinect recording is tiled to each length (as ``benchmarks/repair_speed.py`` does: its
real LOW/NONE confidence runs become the gaps), written as an Azure Kinect CSV, then repaired by the
command line in a fresh process, once without and once with ``--report``. For each run the script
prints the wall-clock time, the CPU time and the peak resident memory of the child process
(``getrusage(RUSAGE_CHILDREN)``), the size of the positions array and the peak as a multiple of it,
and the bytes per frame of the input, the repaired JSON and the report.

Run::

    python benchmarks/long_take.py PATH/TO/squatting.csv.gz --minutes 1 10 60 [--workdir DIR]
        [--outputs json,csv,bvh,c3d] [--reports none,json,html] [--before OTHER_CHECKOUT/src]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from repair_speed import tiled  # the same tiling as the in-process speed benchmark

import skelfix


def run_child(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float, float]:
    """Wall seconds, CPU seconds and peak RSS (MB) of one child process."""
    code = (
        "import resource, subprocess, sys, time\n"
        "t0 = time.perf_counter()\n"
        "rc = subprocess.run(sys.argv[1:]).returncode\n"
        "wall = time.perf_counter() - t0\n"
        "ru = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
        "print(f'{rc} {wall} {ru.ru_utime + ru.ru_stime} {ru.ru_maxrss / 1024}')\n"
    )
    out = subprocess.run([sys.executable, "-c", code, *cmd], capture_output=True, text=True, check=True,
                         env=env)
    rc, wall, cpu, rss = out.stdout.split()[-4:]
    if int(rc) != 0:
        raise SystemExit(f"{' '.join(cmd)} failed with exit status {rc}")
    return float(wall), float(cpu), float(rss)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("recording")
    ap.add_argument("--minutes", type=float, nargs="+", default=[1.0, 10.0, 60.0])
    ap.add_argument("--workdir", default=None, help="where to write the takes (default: a temporary folder)")
    ap.add_argument("--outputs", default="json",
                    help="comma list of output suffixes to write the repaired take as (json, csv, bvh, c3d, trc)")
    ap.add_argument("--reports", default="none,json",
                    help="comma list of report kinds per output: none, json, html")
    ap.add_argument("--before", default=None, metavar="SRC",
                    help="also run every command with PYTHONPATH=SRC (another checkout's src/, the "
                         "'before' code), interleaved with the current one, and print both")
    args = ap.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="skelfix-long-"))
    work.mkdir(parents=True, exist_ok=True)
    exe = [sys.executable, "-m", "skelfix"]
    codes = [("now", os.environ.get("PYTHONPATH"))]
    if args.before:
        codes.insert(0, ("before", args.before))
    print(f"{'code':>6} {'minutes':>7} {'frames':>7} {'out':>4} {'report':>6} {'wall s':>7} {'cpu s':>7} "
          f"{'peak MB':>8} {'pos MB':>7} {'peak/pos':>8} {'in B/fr':>8} {'out B/fr':>8} {'rep B/fr':>8}")
    for minutes in args.minutes:
        m = tiled(args.recording, minutes)
        src = work / f"take_{minutes:g}min.csv"
        if not src.exists():
            skelfix.write(m, src, format="azure_csv")
        pos_mb = m.positions.nbytes / 2**20
        for suffix in args.outputs.split(","):
            for kind in args.reports.split(","):
                for label, pp in codes:
                    out = work / f"take_{minutes:g}min_repaired_{label}.{suffix}"
                    rep = work / f"take_{minutes:g}min_report_{label}.{kind}"
                    for f in (out, rep):
                        if f.exists():
                            os.unlink(f)
                    cmd = [*exe, "repair", str(src), "-o", str(out), "--quiet"]
                    if kind != "none":
                        cmd += ["--report", str(rep)]
                    env = dict(os.environ)
                    if pp:
                        env["PYTHONPATH"] = pp
                    else:
                        env.pop("PYTHONPATH", None)
                    wall, cpu, rss = run_child(cmd, env)
                    rep_bpf = rep.stat().st_size / m.n_frames if kind != "none" else 0.0
                    print(f"{label:>6} {minutes:7g} {m.n_frames:7d} {suffix:>4} {kind:>6} {wall:7.2f} {cpu:7.2f} "
                          f"{rss:8.1f} {pos_mb:7.1f} {rss / pos_mb:8.2f} {src.stat().st_size / m.n_frames:8.0f} "
                          f"{out.stat().st_size / m.n_frames:8.0f} {rep_bpf:8.0f}", flush=True)


if __name__ == "__main__":
    main()
