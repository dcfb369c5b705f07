"""Run the evaluation protocol (docs/benchmarks.md: the protocol, the commands, the latest figures)
on folders of recordings.

Every recording under each --data folder that skelfix can read is grouped by tracker (azure,
kinect_v2, kinect_v1, mocap = optical BVH mapped onto the Azure Kinect joints at 30 Hz). Gaps are
cut into observed data only (seeded), every chosen fill method fills the same gaps through
skelfix.fill, and the error on the deleted entries is reported: MED, median, 95th percentile and
max (mm), RMSE, bone-length error, velocity/acceleration jump at the gap edges, and time.

examples:
  skelfix bench --data recordings/ --quick
  skelfix bench --data a/ --data b/ --methods linear,spline,dsra --json out.json --markdown out.md
  skelfix bench --data a/ --save-masks masks.json        # later: --masks masks.json
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

HELP = "evaluate fill methods on simulated gaps in real recordings (see docs/benchmarks.md)"


def _csv(kind: type) -> Any:
    def parse(text: str) -> list[Any]:
        try:
            return [kind(v) for v in text.replace(" ", ",").split(",") if v]
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a comma-separated list, got {text!r}") from None
    return parse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", action="append", metavar="DIR", default=[],
                   help="folder (or file) of recordings; repeatable")
    p.add_argument("--methods", type=_csv(str), metavar="M,M",
                   help="fill methods (default: every registered method; --quick: linear,pchip,spline)")
    p.add_argument("--gaps", type=_csv(int), metavar="N,N",
                   help="gap lengths in frames at 30 Hz (default 3,6,15,30,60)")
    p.add_argument("--patterns", type=_csv(str), metavar="P,P",
                   help="joint, chain, side, real (default all)")
    p.add_argument("--modes", type=_csv(str), metavar="M,M",
                   help="two-sided, causal (default both when skelfix.stream is available)")
    p.add_argument("--causal-methods", type=_csv(str), metavar="M,M",
                   help="methods run in causal mode, or 'all' (default: dsra at look-ahead 0, where the "
                   "stream compensator only extrapolates; all methods at look-ahead > 0)")
    p.add_argument("--lookahead", type=int, default=0, metavar="K",
                   help="look-ahead frames of the stream compensator in causal mode (default 0)")
    p.add_argument("--causal-model", default=None, metavar="MODEL",
                   help="the stream compensator's extrapolation model in causal mode: pose (its "
                        "default), prior, mixed, bone or position")
    p.add_argument("--holdout-of", choices=["prior"], metavar="MODEL",
                   help="score only subjects MODEL ('prior') was never trained on")
    p.add_argument("--groups", type=_csv(str), metavar="G,G", help="only these groups")
    p.add_argument("--reps", type=int, help="gaps per sequence and setting (default 5; "
                   "the full protocol's 20 for a few methods)")
    p.add_argument("--sequences-per-group", type=int, metavar="N",
                   help="use N recordings of each group, spread over its files (default 4; 0 = all)")
    p.add_argument("--context-s", type=float, metavar="S",
                   help="seconds kept on each side of a gap in the filled window (default 2)")
    p.add_argument("--seed", type=int, default=0, help="placement seed (default 0)")
    p.add_argument("--constrain-targets", choices=("edges", "calibrated"), default="edges",
                   help="what the *_constrained columns project the fill onto: the lengths at the "
                   "gap's edges as skelfix repair does (default), or the calibrated lengths (the "
                   "earlier constraint stage, for comparison)")
    p.add_argument("--quick", action="store_true", help="small subset for CI (under a minute)")
    p.add_argument("--save-masks", metavar="FILE", help="write the gap cases to FILE")
    p.add_argument("--masks", metavar="FILE", help="score the gap cases saved in FILE (--gaps, "
                   "--patterns, --reps and --groups, when given, keep only those saved cases)")
    p.add_argument("--json", metavar="OUT", help="write the records and meta as JSON")
    p.add_argument("--markdown", metavar="OUT", help="write the tables as markdown")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _progress_bar(enabled: bool) -> tuple[Any, Any]:
    if not enabled or not sys.stderr.isatty():
        return None, None
    try:  # optional dependency: the progress extra
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn
    except ImportError:
        return None, None
    bar = Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                   TimeRemainingColumn(), transient=True)
    task = bar.add_task("bench", total=None)

    def update(done: int, total: int) -> None:
        bar.update(task, completed=done, total=total)

    return bar, update


def run(args: argparse.Namespace) -> int:
    # the library loads when the subcommand runs (see cli/__init__.py)
    from ..bench import run_benchmark, to_markdown, write_json, write_markdown

    if not args.data:
        print("skelfix bench: error: give at least one --data DIR with recordings", file=sys.stderr)
        return 2
    bar, update = _progress_bar(not args.no_progress)
    kwargs = dict(methods=args.methods, gap_frames=args.gaps, patterns=args.patterns,
                  modes=args.modes, reps=args.reps, seed=args.seed, masks=args.masks,
                  save_masks=args.save_masks, quick=args.quick, context_s=args.context_s,
                  sequences_per_group=args.sequences_per_group, groups=args.groups,
                  causal_methods=args.causal_methods, lookahead=args.lookahead,
                  causal_options=None if args.causal_model is None else {"model": args.causal_model},
                  holdout_of=args.holdout_of,
                  progress=update, constrain_targets=args.constrain_targets)
    if bar is not None:
        with bar:
            res = run_benchmark(args.data, **kwargs)
    else:
        res = run_benchmark(args.data, **kwargs)
    if args.json:
        write_json(res, args.json, meta=res.meta)
    if args.markdown:
        write_markdown(res, args.markdown, meta=res.meta)
    sys.stdout.write(to_markdown([r for r in res], res.meta))
    for s in res.meta.get("skipped_files", []):
        print(f"skipped {s['file']}: {s['reason']}", file=sys.stderr)
    if res.meta.get("modes_skipped"):
        print("note: causal mode skipped (skelfix.stream.run_causal is not available)",
              file=sys.stderr)
    return 0
