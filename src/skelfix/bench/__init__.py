"""The evaluation protocol of ``BENCHMARK.md``: simulated gaps, every fill method, scores.

>>> from skelfix.bench import run_benchmark          # doctest: +SKIP
>>> records = run_benchmark(["recordings/"], quick=True)  # doctest: +SKIP
>>> records[0]["med_mm"]                              # doctest: +SKIP

Modules: :mod:`~skelfix.bench.data` (finding, reading, grouping, BVH mapping, resampling),
:mod:`~skelfix.bench.gaps` (gap simulation, mask files), :mod:`~skelfix.bench.metrics` (scoring),
:mod:`~skelfix.bench.run` (the loop), :mod:`~skelfix.bench.report` (JSON, markdown).
"""

from __future__ import annotations

from .data import Sequence, from_motion, load
from .gaps import GAP_FRAMES, MODES, PATTERNS, GapCase, load_cases, save_cases, simulate_cases
from .metrics import aggregate, score_gap
from .report import to_markdown, write_json, write_markdown
from .run import QUICK, BenchmarkResult, run_benchmark

__all__ = ["run_benchmark", "BenchmarkResult", "QUICK", "Sequence", "load", "from_motion", "GapCase",
           "simulate_cases", "save_cases", "load_cases", "score_gap", "aggregate",
           "to_markdown", "write_json", "write_markdown", "GAP_FRAMES", "PATTERNS", "MODES"]
