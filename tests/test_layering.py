"""Layering: a headless study run loads no Qt, and only workbench/verify imports the simulators.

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


def test_headless_run_loads_no_qt_and_simulators_only_from_verify(tmp_path):
    from workbench.studies.registry import ANALYSES

    study = tmp_path / "layering.toml"
    text = STUDY
    for kind in ("maps",):  # enable every analysis this installation has
        if ANALYSES[kind].available() is None:
            text = text.replace("[report]", f"[analyses.{kind}]\n\n[report]")
    study.write_text(text)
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
        kind = "pinocchio" if name == "pinocchio" else "pybullet"
        if ANALYSES[kind].available() is None:
            assert name in doc["importers"], f"{name} was never imported: the probe did not work"
        for importer in doc["importers"].get(name, []):
            assert importer and importer.startswith(verify_dir), (name, importer)
    assert (tmp_path / "out" / "report.html").is_file()
