"""Issue 12: the Kinect v1 (PRECOG) and KERAAL readers parse a block of lines at a time from the
file's bytes (no text of the whole file, no list of all its lines); what they read must be what
the line-based path reads, with many small blocks, blank lines, CRLF, and the same one-line errors.

Memory is measured by ``benchmarks/repeated_line.py`` (docs/benchmarks.md), not asserted here.
"""

from __future__ import annotations

import numpy as np
import pytest

import skelfix
from conftest import shared
from skelfix.io import _common, keraal, kinect_v1_csv

V1 = ("kinect_v1", "precog", "Seq1_1.csv")
KERAAL = ("kinect_v2", "keraal", "G3-Kinect-RTK-P1T1-Unknown-C-0.txt")
VICON = ("kinect_v2", "keraal", "G3-Vicon-CTK-P1T1-Unknown-C-0.txt")


def _variants(tmp_path, src, kind):
    lines = src.read_text().splitlines()
    out = {}

    def put(name, ls, nl="\n"):
        p = tmp_path / f"{name}{src.suffix}"
        p.write_bytes((nl.join(ls) + nl).encode())
        out[name] = p

    put("plain", lines)
    put("crlf", lines, "\r\n")
    put("blank", [*lines[:40], "", "   ", *lines[40:], "", ""])
    bad = list(lines)
    bad[-4] = bad[-4][: len(bad[-4]) // 2]                        # a line cut short, late in the file
    put("cut", bad)
    bad = list(lines)
    bad[-6] = "inf" + bad[-6][len(bad[-6].split()[0]):]           # an infinite value, late
    put("inf", bad)
    if kind == "v1":
        put("nolabel", [lines[0], *(ln.rsplit(";", 1)[0] for ln in lines[1:])])
    return out


def _read(p):
    try:
        m = skelfix.read(p)
    except skelfix.SkelfixError as e:
        return ("error", str(e))
    return (m.positions, m.time, {k: v for k, v in m.meta.items() if k != "source"})


def _failed(r):
    return isinstance(r[0], str)


def _same(a, b):
    if _failed(a) or _failed(b):
        return a == b
    return (np.array_equal(a[0], b[0], equal_nan=True) and np.array_equal(a[1], b[1])
            and a[2] == b[2])


@pytest.mark.parametrize("which, kind", [(V1, "v1"), (KERAAL, "keraal"), (VICON, "keraal")])
def test_block_reading_is_the_line_reading(tmp_path, monkeypatch, which, kind):
    files = _variants(tmp_path, shared(*which), kind)
    blocks = {}
    monkeypatch.setattr(_common, "TEXT_BLOCK", 2000)               # many blocks per file
    for name, p in files.items():
        blocks[name] = _read(p)
    # the line-based path only: no block cuts
    monkeypatch.setattr(kinect_v1_csv, "text_blocks", lambda raw: None)
    monkeypatch.setattr(keraal, "text_blocks", lambda raw: None)
    for name, p in files.items():
        assert _same(blocks[name], _read(p)), name
    assert not _failed(blocks["plain"]) and not _failed(blocks["blank"])
    assert _failed(blocks["cut"]) and "line" in blocks["cut"][1]
    assert _failed(blocks["inf"]) and f"line {len(files['plain'].read_text().splitlines()) - 5}" in blocks["inf"][1]


def test_the_block_path_is_taken():
    p = shared(*KERAAL)
    raw = _common.read_bytes(p)
    assert keraal._table_blocks(p, raw) is not None
    p = shared(*V1)
    raw = _common.read_bytes(p)
    cuts = _common.text_blocks(raw, block=5000)
    assert cuts is not None and len(cuts) > 3
    assert kinect_v1_csv._fast_blocks(raw, cuts, _common.block_lines(raw, cuts[0]), 20) is not None
    # not ASCII, or a line past the bound: the caller reads the lines (and names the problem)
    assert _common.text_blocks("é\n".encode()) is None
    assert _common.text_blocks(b"1 2 3\n" + b"4" * 5000 + b"\n", max_line=1000, block=100) is None
