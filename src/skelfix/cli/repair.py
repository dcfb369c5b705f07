"""Repair a recording: detect problems, mask them, fill the gaps, restore bone lengths, smooth, write.

Every body in the file is repaired. Observed samples that were not flagged are never changed.
Nothing the tracker measured is lost: a flagged sample that cannot be filled (a gap longer than
--max-gap-s, at the start or end of the take, or one the method could not estimate) keeps the
tracker's value, marked unrepaired in the output (skelfix JSON "unrepaired", CSV <joint>_status)
and listed in the report with its reason; --drop-unrepaired writes such samples as missing instead.
The output format follows the suffix of OUT (see 'skelfix convert --help'); OUT may not be the input file.
Every filled span in the report carries expected_error_mm: the mean 3-D error the same method made
on same-length stretches of observed data hidden beside that gap, one before and one after where
there is room (skip it with --no-expected-error; it costs one more fill of the pseudo-gaps).
--method auto blends dsra, pchip and kalman per gap by that error (a little more accurate on
Kinect limb chains, 3.3-3.5x slower than dsra; docs/benchmarks.md has the measured figures);
--method average
scores every registered method on those pseudo-gaps and blends them per gap (model averaging: the
most accurate fill, several times slower than dsra; see docs/paper_method.md).

Examples:
  skelfix repair squat.csv.gz -o squat_fixed.json --report squat_report.json
  skelfix repair take.json -o take.bvh --method dsra --max-gap-s 0.5 --smooth one_euro
  skelfix repair take.json -o fixed.json --reasons all
  skelfix repair take.json -o paper.json --param choose=paper     # the paper's Step 7 as written
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
from pathlib import Path
from typing import Any

from .._errors import ParameterError
from ..atomic import write_text
from ..flags import REASONS
from ._lists import comma_list
from ._max_gap import add_max_gap
from ._written import written

HELP = "detect, mask and fill lost joints, restore bone lengths, smooth; write the result"

#: above this many frames in total the CLI shows a progress bar (when stderr is a terminal)
PROGRESS_MIN_FRAMES = 5000


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", metavar="IN", help="recording to repair (not modified)")
    p.add_argument("-o", "--output", metavar="OUT", required=True,
                   help="where to write the repaired recording (format from the suffix)")
    p.add_argument("--method", default="dsra",
                   help="fill method: dsra (default), static, dynamic, linear, pchip, spline, "
                   "or any other registered method")
    add_max_gap(p)
    p.add_argument("--report", metavar="R.json|R.html", action="append", default=[],
                   help="write a report of what was flagged, filled and left alone: .json for "
                        "programs, .html for people (tables, a repair map and the longest "
                        "repaired gaps; figures need matplotlib); repeatable")
    p.add_argument("--smooth", metavar="NAME", default=None,
                   help="smooth the filled samples with this method (e.g. mean, holt, one_euro)")
    p.add_argument("--smooth-all", action="store_true",
                   help="let --smooth change observed samples too (default: filled samples only)")
    p.add_argument("--reasons", default=None, metavar="R1,R2|all",
                   type=comma_list(REASONS, extra=("all",)),
                   help="problems to mask: 'all' or a comma list of " + ",".join(REASONS) + " (default "
                        "missing,low_confidence for a tracker with confidence; missing,jump for a source "
                        "without, e.g. optical BVH/C3D/TRC); each body's line says what was checked")
    p.add_argument("--no-constrain", action="store_true",
                   help="do not restore calibrated bone lengths in filled frames")
    p.add_argument("--no-swap-back", action="store_true",
                   help="with left_right_swap among --reasons: mask and re-estimate swapped "
                        "left/right joints instead of exchanging them back (the default)")
    p.add_argument("--drop-unrepaired", action="store_true",
                   help="delete (write as missing) flagged samples that could not be filled; by "
                        "default they keep the tracker's value, marked unrepaired in the output "
                        "and the report (nothing the tracker measured is lost)")
    p.add_argument("--no-expected-error", action="store_true",
                   help="skip the per-gap expected error in the report (pseudo-gaps beside each "
                        "gap; about doubles the fill time)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a fill-method parameter (repeatable), e.g. --param weight_static=1.0")
    p.add_argument("--persons", action="store_true",
                   help="first turn the bodies into persons (skelfix tracks: re-entries and id changes "
                        "linked, id swaps and front/back flips undone, merged stretches masked); one "
                        "person per body in the output")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    from ._input import add_input_options

    add_input_options(p, body_help="repair and write only the body with this id")


def _params(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for it in items:
        if "=" not in it:
            raise ParameterError(f"--param {it!r} must look like NAME=VALUE, e.g. weight_static=1.0")
        k, v = it.split("=", 1)
        try:
            out[k.strip()] = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            out[k.strip()] = v
    return out


def run(args: argparse.Namespace) -> int:
    # the library loads when the subcommand runs (see cli/__init__.py)
    from .. import io as sio
    from ..pipeline import repair

    inp, outp = Path(args.input), Path(args.output)
    max_gap = args.max_gap_s
    reasons = None if args.reasons is None else ("all" if args.reasons == ["all"] else args.reasons)
    params = _params(args.param)
    for rp in args.report:
        if Path(rp).resolve() in (inp.resolve(), outp.resolve()):
            raise ParameterError(f"{rp}: the report would overwrite the "
                                 f"{'input' if Path(rp).resolve() == inp.resolve() else 'output'}; "
                                 "choose another --report path")
        if Path(rp).suffix.lower() not in (".json", ".html", ".htm"):
            raise ParameterError(f"{rp}: --report must end in .json or .html")
    from ._input import read_input

    bodies = read_input(args)
    tracks = None
    if args.persons:
        from ..tracks import build_persons

        bodies, tracks = build_persons(bodies)
    for m in bodies:
        dup = list(m.meta.get("duplicate_lines_dropped", ()) or m.meta.get("duplicate_frames_dropped", ()))
        if dup:
            shown = ", ".join(str(x) for x in dup[:5]) + (", ..." if len(dup) > 5 else "")
            print(f"skelfix repair: note: {inp}: {len(dup)} exact duplicate frame(s) dropped "
                  f"(same time stamp and values; line {shown})", file=sys.stderr)
    total = sum(m.n_frames for m in bodies)
    progress = None
    if total >= PROGRESS_MIN_FRAMES and sys.stderr.isatty() and not args.quiet:
        try:
            from rich.progress import Progress  # optional dependency: the progress extra

            progress = Progress(transient=True)
        except ImportError:
            progress = None
    repaired, reports = [], []
    task = None
    if progress is not None:
        progress.start()
        task = progress.add_task(f"repairing {inp.name}", total=len(bodies))
    try:
        for m in bodies:
            r, rep = repair(m, method=args.method, max_gap_s=max_gap, smooth=args.smooth,
                            reasons=reasons, constrain=not args.no_constrain,
                            smooth_only_filled=not args.smooth_all,
                            drop_unrepaired=args.drop_unrepaired, method_params=params,
                            expected_error=not args.no_expected_error,
                            swap_back=not args.no_swap_back)
            repaired.append(r)
            reports.append(rep)
            if progress is not None and task is not None:
                progress.advance(task)
    finally:
        if progress is not None:
            progress.stop()
    sio.write(repaired if len(repaired) > 1 else repaired[0], outp)
    files = written(repaired, outp)
    for rp in args.report:
        if Path(rp).suffix.lower() == ".json":
            doc: dict[str, Any] = {"input": str(inp), "output": str(outp),
                                   "bodies": [rep.to_dict() for rep in reports]}
            if tracks is not None:
                doc["tracks"] = tracks.to_dict()
            text = json.dumps(doc, indent=1, allow_nan=False)
        else:
            # the library loads when the subcommand runs (see cli/__init__.py)
            from ..views import report_html

            text = report_html(bodies, repaired, reports, source=inp.name, output=outp.name)
            if tracks is not None:  # the persons' timeline, before the end of the page
                from ..tracks.timeline import timeline_section

                head, end, tail = text.rpartition("</body>")
                text = head + timeline_section(tracks) + end + tail
        write_text(Path(rp), text)
    if not args.quiet:
        if tracks is not None:
            print(tracks.summary())
        for m, rep in zip(bodies, reports, strict=True):
            body = "" if len(reports) == 1 else f"body {rep.body_id}: "
            why = ""
            if args.reasons is None:
                why = (" (default for a tracker with confidence)" if m.confidence is not None
                       else " (default for a source without confidence)")
            print(f"{body}checked {','.join(rep.reasons)}{why}; {rep.summary()}")
        print("wrote " + ", ".join(map(str, files)) + "".join(f" and {rp}" for rp in args.report))
    return 0

