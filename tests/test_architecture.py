"""The layering of docs/architecture.md, enforced from the imports of every module (parsed with ``ast``).

Levels, lowest first; a module imports only from its own unit or a lower level, with the extra rules below:

0. core: the types and the shared helpers every layer uses
1. ``io`` (readers and writers), and the stages ``detect``, ``filling``, ``constrain``, ``smoothing``
2. ``pipeline`` (the repair: runs the stages) and ``views`` (what people look at)
3. the drivers ``bench``, ``stream``, ``batch``
4. ``cli`` (parses and calls)

Extra rules: no stage imports another stage or ``io``; ``views`` and ``pipeline`` do not import each other;
no driver imports another driver.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import skelfix

PKG = Path(skelfix.__file__).resolve().parent
REPO = PKG.parent.parent

# ``report`` is the plain report type the views read; ``gap_rule`` the one rule of what a fill may write;
# ``resample`` and ``interop`` are reached from Motion's own methods (each bridge imports its library lazily)
CORE = {"__init__", "_errors", "_registry", "skeleton", "skeletons", "motion", "flags", "calibrate", "atomic",
        "axes", "joint_rotations", "report", "gap_rule", "resample", "interop"}
STAGES = {"detect", "filling", "constrain", "smoothing"}
DRIVERS = {"bench", "stream", "batch", "fusion"}
LEVEL = {**dict.fromkeys(CORE, 0), "io": 1, "tracks": 1, **dict.fromkeys(STAGES, 1), "pipeline": 2, "views": 2,
         "expected_error": 2, **dict.fromkeys(DRIVERS, 3), "cli": 4, "__main__": 4}
#: (importing module, imported module, name): allowed against the rules, with the reason
EXCEPTIONS: set[tuple[str, str, str]] = set()


def _unit(module: str) -> str:
    parts = module.split(".")
    return "__init__" if len(parts) == 1 or parts[1] == "__version__" else parts[1]


def imports(path: Path, root: Path = PKG.parent) -> list[tuple[str, str, str]]:
    """``(this module, imported module, imported name)`` for every skelfix import in ``path``, at any depth
    (``root``: the folder holding the ``skelfix`` package)."""
    rel = path.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    package = parts[:-1] if parts[-1] != "__init__" else parts[:-1]
    if parts[-1] == "__init__":
        parts = parts[:-1]
    here = ".".join(parts)
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("skelfix"):
                continue
            for a in node.names:
                if node.module is None:  # ``from . import x``: x is a module or a package attribute
                    out.append((here, f"{target}.{a.name}", a.name))
                else:
                    out.append((here, target, a.name))
        elif isinstance(node, ast.Import):
            out.extend((here, a.name, "") for a in node.names if a.name.startswith("skelfix"))
    return out


def violations(edges: list[tuple[str, str, str]]) -> list[str]:
    bad = []
    for src, dst, name in edges:
        a, b = _unit(src), _unit(dst)
        if a == b or (src, dst, name) in EXCEPTIONS:
            continue
        if src == "skelfix":  # the package root re-exports the public API (lazily; typed for checkers)
            continue
        why = None
        if a not in LEVEL or b not in LEVEL:
            why = "a unit the layering does not list (add it to docs/architecture.md and this test)"
        elif LEVEL[b] > LEVEL[a]:
            why = "imports a higher level"
        elif a in STAGES and (b in STAGES or b == "io"):
            why = "a stage imports another stage or io"
        elif {a, b} == {"views", "pipeline"}:
            why = "views and pipeline import each other"
        elif a in DRIVERS and b in DRIVERS:
            why = "a driver imports another driver"
        elif a == "io" and b in STAGES:
            why = "io imports a stage"
        if why:
            bad.append(f"{src} imports {dst}{'.' + name if name else ''}: {why}")
    return bad


def test_every_import_follows_the_layering():
    edges = [e for p in sorted(PKG.rglob("*.py")) for e in imports(p)]
    assert len(edges) > 200  # the parser sees the package's imports
    assert violations(edges) == []


def test_every_exception_is_still_needed(tmp_path, monkeypatch):
    edges = {e for p in sorted(PKG.rglob("*.py")) for e in imports(p)}
    # each listed exception is an import the package still makes, and one the rule refuses
    listed = set(EXCEPTIONS)
    assert listed <= edges
    monkeypatch.setattr(__import__(__name__), "EXCEPTIONS", set())
    assert all(violations([e]) for e in listed)
    # and the mechanism works: a deliberately bad import in a module of a temporary package is
    # found by the parser and refused, and passes only while it is listed as an exception
    bad = tmp_path / "skelfix" / "io" / "bad_layering.py"
    bad.parent.mkdir(parents=True)
    bad.write_text("def f():\n    from ..filling import fill\n    return fill\n", encoding="utf-8")
    edge = ("skelfix.io.bad_layering", "skelfix.filling", "fill")
    assert imports(bad, tmp_path) == [edge]
    assert violations([edge]) == ["skelfix.io.bad_layering imports skelfix.filling.fill: io imports a stage"]
    monkeypatch.setattr(__import__(__name__), "EXCEPTIONS", {edge})
    assert violations([edge]) == []


@pytest.mark.parametrize(("src", "dst", "name"), [
    ("skelfix.filling.dsra", "skelfix.detect", "find_problems"),  # stage -> stage
    ("skelfix.detect.anatomy", "skelfix.io", "read"),  # stage -> io
    ("skelfix.io.bvh", "skelfix.cli", "main"),  # io -> cli
    ("skelfix.io.gltf", "skelfix.views.viewer", "write_page"),  # io -> views
    ("skelfix.motion", "skelfix.filling", "fill"),  # core -> stage
    ("skelfix.bench.run", "skelfix.stream", "run_causal"),  # driver -> driver
    ("skelfix.batch", "skelfix.cli", "main"),  # driver -> cli
    ("skelfix.pipeline", "skelfix.views", "report_html"),  # pipeline -> views
    ("skelfix.views.plot", "skelfix.bench", "run"),  # views -> driver
    ("skelfix.io.trc", "skelfix.newthing", "x"),  # a unit nobody placed
])
def test_the_rule_catches_a_wrong_import(src, dst, name):
    assert len(violations([(src, dst, name)])) == 1


def test_relative_imports_are_resolved():
    edges = imports(PKG / "views" / "viewer" / "__init__.py")
    assert ("skelfix.views.viewer", "skelfix.axes", "to_export_frame") in edges
    assert ("skelfix.filling.dsra", "skelfix.filling._bones", "bone_fill") in imports(PKG / "filling" / "dsra.py")


def test_views_entry_points_are_the_view_modules_functions():
    import skelfix.views as views
    from skelfix.views import plot, render, report_page, viewer  # noqa: F401  (render: loaded like the rest)

    assert views.report_html is report_page.report_html and views.write_page is viewer.write_page
    assert views.plot_fig8 is plot.plot_fig8
    with pytest.raises(AttributeError):
        _ = views.not_a_view


def test_ci_runs_every_pre_commit_check():
    hooks = (REPO / ".pre-commit-config.yaml").read_text(encoding="utf-8")
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    entries = [ln.split("entry:", 1)[1].strip() for ln in hooks.splitlines() if ln.strip().startswith("entry:")]
    assert len(entries) >= 3 and {"ruff check src tests", "mypy"} <= set(entries)
    for e in entries:
        assert e in ci, f".ci/run does not run {e!r}"
