"""Layering: the import contract holds, a headless study run loads no Qt, and only
workbench/verify imports the simulators.

The contract is pyproject.toml's ``[tool.importlinter]`` (``robots < analysis < verify |
reporting < studies < design < gui | cli`` on a base of small modules, and no cycle between the
modules of any package), checked by running ``lint-imports`` as CI does; a second check finds
every import cycle between any two modules of the whole graph (grimp's, the graph
import-linter reads), and is shown to find one when an import is added.

A small study (both robots, every analysis, HTML report) runs through the real command line in
a subprocess. An import hook records, for the first import of ``pinocchio`` and ``pybullet``,
the file of the module that imported them; at the end the subprocess reports ``sys.modules``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = textwrap.dedent("""
    import json, sys
    WATCH = ("pinocchio", "pybullet")
    importers = {}

    class Probe:
        def find_spec(self, name, path=None, target=None):
            if name in WATCH:
                f = sys._getframe(1)
                while f is not None and (f.f_code.co_filename.startswith("<frozen")
                                         or "importlib" in f.f_code.co_filename):
                    f = f.f_back
                importers.setdefault(name, []).append(f.f_code.co_filename if f else None)
            return None

    sys.meta_path.insert(0, Probe())
    from workbench.cli import main
    rc = main(["run", sys.argv[1], "-o", sys.argv[2], "--format", "html", "--quiet"])
    with open(sys.argv[3], "w") as fh:
        json.dump({"rc": rc, "modules": sorted(sys.modules), "importers": importers}, fh)
""")

STUDY = """schema_version = 1
name = "layering"

[[robots]]
key = "og"
robot = "orthoglide"

[[robots]]
key = "pr"
robot = "1prrr-2prpar"

[analyses.workspace]
step = 0.03
bisection_steps = 4

[analyses.trajectory]
duration = 0.2

[analyses.dynamics]

[analyses.pinocchio]
stride = 20

[analyses.pybullet]

[report]
formats = ["html"]
"""


def test_import_contract_holds():
    """``lint-imports`` (import-linter) keeps both contracts of pyproject.toml."""
    exe = Path(sys.executable).with_name("lint-imports")
    p = subprocess.run([str(exe), "--no-cache"], cwd=ROOT, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stdout[-6000:] + p.stderr[-2000:]
    assert "Contracts: 2 kept, 0 broken." in p.stdout, p.stdout[-3000:]


def import_cycles(graph) -> list[list[str]]:
    """Every set of modules that import one another in a circle (the strongly connected
    components of more than one module, Tarjan), sorted."""
    import sys as _sys

    adj = {m: sorted(graph.find_modules_directly_imported_by(m)) for m in sorted(graph.modules)}
    index, low, stack, on, out = {}, {}, [], set(), []
    _sys.setrecursionlimit(max(10000, _sys.getrecursionlimit()))

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in adj[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for m in adj:
        if m not in index:
            visit(m)
    return sorted(out)


def test_no_import_cycle_between_any_two_modules():
    """No module of workbench imports, even lazily or through others, a module that imports it
    back; the check finds the circle an added import makes."""
    import grimp

    graph = grimp.build_graph("workbench", cache_dir=None)
    assert len(graph.modules) > 50
    assert import_cycles(graph) == []
    graph.add_import(importer="workbench.errors", imported="workbench.studies.study")
    cycles = import_cycles(graph)
    assert cycles and all("workbench.errors" in c and "workbench.studies.study" in c
                          for c in cycles), cycles


def test_headless_run_loads_no_qt_and_simulators_only_from_verify(tmp_path):
    study = tmp_path / "layering.toml"
    study.write_text(STUDY.replace("[report]", "[analyses.maps]\n\n[report]"))
    probe = tmp_path / "probe.py"
    probe.write_text(PROBE)
    report = tmp_path / "report.json"
    p = subprocess.run([sys.executable, str(probe), str(study), str(tmp_path / "out"), str(report)], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                       # one process: the probe sees only this process's imports (a study
                       # with several robots otherwise runs them in forked children)
                       env={**os.environ, "PYTHONPATH": str(ROOT),
                            "WORKBENCH_STUDY_WORKERS": "1", "WORKBENCH_REPORT_WORKERS": "1"})
    assert p.returncode == 0, p.stderr
    doc = json.loads(report.read_text())
    assert doc["rc"] in (0, 1), p.stderr  # 1: a tolerance failed on this coarse run; still layered
    mods = doc["modules"]
    qt = [m for m in mods if m.split(".")[0] in ("PySide6", "pyqtgraph", "PyQt5", "PyQt6",
                                                 "shiboken6")]
    assert qt == []
    verify_dir = str(ROOT / "workbench" / "verify")
    for name in ("pinocchio", "pybullet"):
        assert name in doc["importers"], f"{name} was never imported: the probe did not work"
        for importer in doc["importers"].get(name, []):
            assert importer and importer.startswith(verify_dir), (name, importer)
    assert (tmp_path / "out" / "report.html").is_file()
