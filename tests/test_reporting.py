"""Reports: HTML sections and numbers, escaping, PDF pages and text, determinism.

The results directory used here is built by :func:`make_results_dir` from the core kinematics
(IGM, J_h^-1, condition numbers, a quintic trajectory). The driving forces are
**synthetic, tests-only**: a lumped-mass virtual-work estimate F_q = J_h^T m (a + g e_z) in place
of the closed-form dynamics, and the "Pinocchio"/"PyBullet" histories are that estimate with a
seeded perturbation. They exercise the report, not the physics. When ``run_study`` is available
the last tests also render a report of a real small study.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from workbench.reporting import SECTIONS, fmt, load_results, render_report
# imported here, not first inside a capsys test: its progress printer binds sys.stderr as a
# default argument at import time, and capsys' stream is closed after that test
import workbench.studies.commands  # noqa: E402,F401  isort: skip
from workbench.reporting.pdf import pdf_engine_problem

ROOT = Path(__file__).resolve().parents[1]
G = 9.81


def _quintic(p0, p1, T, n):
    t = np.linspace(0.0, T, n)
    s = t / T
    h = 10 * s**3 - 15 * s**4 + 6 * s**5
    hd = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
    hdd = (60 * s - 180 * s**2 + 120 * s**3) / T**2
    d = np.asarray(p1) - np.asarray(p0)
    return t, p0 + h[:, None] * d, hd[:, None] * d, hdd[:, None] * d


def make_results_dir(path: Path, names: dict | None = None, sections=None, seed: int = 0) -> Path:
    """Write results.json + arrays.npz in the study-results layout (tests-only data).

    Parameters
    ----------
    path : Path
        Folder to create.
    names : dict, optional
        Display name per robot key (to test escaping).
    sections : list of str, optional
        ``study.report.sections``.
    """
    from workbench import load_robot
    from workbench.analysis.maps import MapsSettings, run_maps
    from workbench.analysis.workspace import WorkspaceSettings, run_workspace
    from workbench.studies.runner import jsonable

    rng = np.random.default_rng(seed)
    path.mkdir(parents=True, exist_ok=True)
    study = {
        "schema_version": 1, "kind": "study", "name": "paper-comparison",
        "description": "Reproduction of the paper's comparison (tests-only fixture data)",
        "robots": [{"key": "orthoglide", "file": "orthoglide"},
                   {"key": "prrr", "file": "1prrr-2prpar"}],
        "analyses": {"workspace": {"enabled": True}, "maps": {"enabled": True},
                     "trajectory": {"enabled": True}, "dynamics": {"enabled": True},
                     "pinocchio": {"enabled": True}, "pybullet": {"enabled": True}},
        "report": {"title": "Orthoglide versus 1PRRR+2PRPaR",
                   "sections": list(sections or SECTIONS), "author": "Test <author> & co",
                   "formats": ["html", "pdf"]},
    }
    arrays = {}
    robots = []
    checks = []
    for key, file in (("orthoglide", "orthoglide"), ("prrr", "1prrr-2prpar")):
        robot = load_robot(file)
        name = (names or {}).get(key, robot.name)
        # workspace and maps: the real analyses on coarse grids, saved as the runner saves them
        ws_res = run_workspace(robot, WorkspaceSettings(step=0.04, bisection_steps=6))
        ws = jsonable(ws_res.scalars())
        arrays.update({f"{key}/workspace/{k}": v for k, v in ws_res.arrays().items()})
        maps_res = run_maps(robot, MapsSettings(resolution=21, grid_resolution=11))
        maps = jsonable(maps_res.scalars())
        arrays.update({f"{key}/maps/{k}": v for k, v in maps_res.arrays().items()})
        geometry = {"mesh_volume": ws["volume"] * 1.001, "voxel_volume": ws["volume_voxels"],
                    "refined_volume": ws["volume"], "mesh_vs_refined": 0.001,
                    "mesh_vs_voxels": ws["volume"] * 1.001 / ws["volume_voxels"] - 1,
                    "vertices": 100, "triangles": 196, "watertight": True,
                    "files": {"mesh_ply": f"{key}-workspace.ply",
                              "mesh_stl": f"{key}-workspace.stl"}}
        # trajectory
        t, P, v, a = _quintic([-0.05, -0.04, -0.03], [0.06, 0.05, 0.04], 1.0, 101)
        q, Jinv, okq = robot.solve_ik(P)
        qdot = np.einsum("nij,nj->ni", Jinv, v)
        arrays.update({f"{key}/trajectory/t": t, f"{key}/trajectory/P": P,
                       f"{key}/trajectory/q": q, f"{key}/trajectory/qdot": qdot})
        traj = {"duration_s": 1.0, "max_actuator_speed_m_s": float(np.abs(qdot).max())}
        # synthetic dynamics (tests only): F = J_h^T m (a + g e_z)
        m = robot.description.total_moving_mass
        f = m * (a + np.array([0.0, 0.0, G]))
        J = np.linalg.inv(Jinv)
        F = np.einsum("nji,nj->ni", J, f)
        arrays[f"{key}/dynamics/t"] = t
        arrays[f"{key}/dynamics/F"] = F
        dyn = {"peak_force_N": [float(x) for x in np.abs(F).max(0)],
               "rms_force_N": [float(x) for x in np.sqrt((F ** 2).mean(0))],
               "energy_J": float(np.trapezoid(np.abs(F * qdot).sum(1), t))}
        Fp = F * (1 + 1e-9 * rng.standard_normal(F.shape))
        Fb = F + 0.01 * rng.standard_normal(F.shape)
        arrays[f"{key}/pinocchio/t"] = t
        arrays[f"{key}/pinocchio/F"] = Fp
        if key == "orthoglide":  # a camera image, as the PyBullet check saves one
            img = np.zeros((24, 32, 3), np.uint8)
            img[..., 0] = np.linspace(0, 255, 32, dtype=np.uint8)
            arrays[f"{key}/pybullet/render_image"] = img
        arrays[f"{key}/pybullet/t"] = t
        arrays[f"{key}/pybullet/F"] = Fb
        pin = {"max_abs_error_N": float(np.abs(Fp - F).max())}
        pyb = {"max_abs_error_N": float(np.abs(Fb - F).max()),
               "simulated_time": 1.0,
               "tracking": {"startup_window": 0.005, "startup_steps": 5,
                            "inside_startup": {"rms": [0.0123, 0.0234, 0.0345],
                                               "max": [0.0456, 0.0567, 0.0678],
                                               "rms_fraction": 0.00135, "max_fraction": 0.00246},
                            "after_startup": {"rms": [1.23e-4, 2.34e-4, 3.45e-4],
                                              "max": [4.56e-4, 5.67e-4, 6.78e-4],
                                              "rms_fraction": 1.35e-5, "max_fraction": 2.46e-5}},
               "checks": [{"check": "a check already in the checks table", "value": 1.0,
                           "tolerance": 2.0, "passed": True}]}
        checks += [{"robot": name, "check": "closed form vs Pinocchio, max |ΔF| (N)",
                    "value": pin["max_abs_error_N"], "tolerance": 1e-6,
                    "passed": pin["max_abs_error_N"] < 1e-6},
                   {"robot": name, "check": "closed form vs PyBullet, max |ΔF| (N)",
                    "value": pyb["max_abs_error_N"], "tolerance": 0.1,
                    "passed": pyb["max_abs_error_N"] < 0.1}]
        robots.append({"key": key, "name": name, "kind": robot.kind,
                       "description": robot.description.to_dict() | {"name": name},
                       "analyses": {"workspace": ws, "geometry": geometry, "maps": maps,
                                    "trajectory": traj,
                                    "dynamics": dyn, "pinocchio": pin, "pybullet": pyb}})
    peak = {r["key"]: max(r["analyses"]["dynamics"]["peak_force_N"]) for r in robots}
    results = {
        "schema_version": 1, "study": study,
        "provenance": {"study_file": "studies/paper-comparison.toml",
                       "study_sha256": "0" * 64, "date": "2026-12-13T02:00:00Z",
                       "versions": {"workbench": "0.1.0", "numpy": np.__version__},
                       "git_revision": "test"},
        "robots": robots,
        "comparison": {"claims": [
            {"id": "coupling", "claim": "Coupled motions need larger actuator displacements.",
             "ours": "q2, q3 of both robots and q1 of the Orthoglide move more than the platform",
             "agrees": True},
            {"id": "forces", "claim": "The 1PRRR+2PRPaR needs larger driving forces.",
             "ours": {"peak_force_orthoglide_N": peak["orthoglide"],
                      "peak_force_prrr_N": peak["prrr"]},
             "agrees": bool(peak["prrr"] > peak["orthoglide"])}]},
        "verification": {"passed": all(c["passed"] for c in checks), "checks": checks},
    }
    (path / "results.json").write_text(json.dumps(results, indent=2, ensure_ascii=False),
                                       encoding="utf-8")
    np.savez_compressed(path / "arrays.npz", **arrays)
    return path


@pytest.fixture(scope="module")
def results_dir(tmp_path_factory):
    return make_results_dir(tmp_path_factory.mktemp("paper") / "paper-comparison")


@pytest.fixture(scope="module")
def rendered(results_dir):
    paths = render_report(results_dir, formats=("html", "pdf"))
    return results_dir, paths


def _text_of_html(s: str) -> str:
    s = re.sub(r"<svg.*?</svg>", " ", s, flags=re.S)
    s = re.sub(r"<style.*?</style>", " ", s, flags=re.S)
    return html.unescape(re.sub(r"<[^>]+>", " ", s))


def test_every_section_and_the_numbers(rendered):
    d, paths = rendered
    page = paths["html"].read_text(encoding="utf-8")
    results, _ = load_results(d)
    text = _text_of_html(page)
    for sid, title in SECTIONS.items():
        assert f'id="{sid}"' in page, sid
        assert title in text, title
    for r in results["robots"]:
        assert r["name"] in text
        a = r["analyses"]
        for v in (a["workspace"]["volume"], a["workspace"]["cube"]["side"],
                  a["maps"]["gci_mean"], a["maps"]["fraction_psi"],
                  a["geometry"]["mesh_volume"], a["geometry"]["mesh_vs_voxels"],
                  a["pinocchio"]["max_abs_error_N"], *a["dynamics"]["peak_force_N"]):
            assert fmt(v) in text, (r["key"], v)
        for f in a["geometry"]["files"].values():
            assert f in text
        # the PyBullet start-up window is shown next to the numbers after it
        for part in ("inside_startup", "after_startup"):
            e = a["pybullet"]["tracking"][part]
            for v in (*e["rms"], *e["max"], e["rms_fraction"], e["max_fraction"]):
                assert fmt(v) in text, (r["key"], part, v)
        total = sum(b["mass"] for b in r["description"]["bodies"].values())
        assert fmt(total) in text
    assert "start-up window, 0–5 ms" in text and "after start-up, 5–1000 ms" in text
    # long tables trimmed: per-slice map statistics and PyBullet checks stay in results.json
    assert "reachable fraction" not in text and "checks[0]" not in text
    assert "slices" in results["robots"][0]["analyses"]["maps"]
    for c in results["verification"]["checks"]:
        assert fmt(c["value"]) in text
    assert results["provenance"]["study_sha256"] in text
    assert "Coupled motions need larger actuator displacements." in text
    # self-contained: no external resource
    assert not re.search(r'(src|href)="(https?:)?//', page)
    assert "<script" not in page
    assert not re.search(r"#x[0-9A-Fa-f]+;", text)  # no half-escaped entity in the equations
    # figures: inline SVG with axis units, both robots' colours
    assert page.count("<svg") >= 8
    # the workspace in 3D and sections; maps with singular loci; psi, distance, transmission
    for fid in ("ws-3d", "ws-sections", "map-ic-0", "map-ic-2", "map-psi-min", "map-psi-max",
                "map-distance", "map-transmission"):
        assert f'id="fig-{fid}"' in page, fid
    assert "1/κ(J_h)" in page and "z (mm)" in page
    assert "time t (s)" in page or "time (s)" in page
    # robot pictures: the saved camera image for one, a line drawing for the other
    assert "Orthoglide: PyBullet rendering at the home pose." in text
    assert 'id="fig-robot-1"' in page and "data:image/png;base64," in page


def test_section_selection(tmp_path):
    d = make_results_dir(tmp_path / "r", sections=["summary", "dynamics"])
    page = render_report(d, formats=("html",))["html"].read_text(encoding="utf-8")
    assert 'id="summary"' in page and 'id="dynamics"' in page
    assert 'id="workspace"' not in page and 'id="provenance"' not in page
    assert not (d / "report.pdf").exists()


def test_user_strings_are_escaped(tmp_path):
    evil = "<script>alert(1)</script>"
    d = make_results_dir(tmp_path / "evil", names={"prrr": evil, "orthoglide": "Cost $5 & $_6"})
    page = render_report(d, formats=("html",))["html"].read_text(encoding="utf-8")
    assert evil not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "Test &lt;author&gt; &amp; co" in page
    assert "<script" not in page  # not in figures (SVG text is escaped) either
    assert 'class="warning"' not in page  # "$" in a name did not break a figure (mathtext)
    assert "Cost $5 &amp; $_6" in page


def test_rerender_is_byte_identical(rendered, tmp_path):
    d, paths = rendered
    first = paths["html"].read_bytes()
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("results.json", "arrays.npz"):
        shutil.copy(d / name, copy / name)
    again = render_report(copy, formats=("html",))["html"].read_bytes()
    assert again == first


def test_report_command(rendered, capsys):
    from workbench.cli import main

    d, _ = rendered
    before = (d / "report.html").read_bytes()
    # --static: the same bytes as render_report (the command is interactive by default)
    assert main(["report", str(d), "--format", "html", "--static"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[-1] == str(d / "report.html")
    assert (d / "report.html").read_bytes() == before
    assert main(["report", str(d / "nope")]) == 2
    assert main(["report", str(d), "--format", "docx"]) == 2


def test_bad_results_are_one_line_errors(tmp_path, capsys):
    from workbench.cli import main

    (tmp_path / "results.json").write_text("{not json", encoding="utf-8")
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "results.json" in err[0] and "not valid JSON" in err[0]
    (tmp_path / "results.json").write_text('{"schema_version": 99}', encoding="utf-8")
    assert main(["report", str(tmp_path)]) == 2
    assert "schema_version" in capsys.readouterr().err


@pytest.mark.skipif(pdf_engine_problem() is not None, reason="QtWebEngine missing")
def test_pdf_pages_and_text(rendered):
    d, paths = rendered
    assert "pdf" in paths, paths.messages
    pdf = paths["pdf"]
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True)
    pages = int(re.search(r"Pages:\s+(\d+)", info.stdout).group(1))
    assert 9 <= pages <= 30, pages
    text = subprocess.run(["pdftotext", "-layout", str(pdf), "-"], capture_output=True,
                          text=True, check=True).stdout
    for title in SECTIONS.values():
        assert title in text, title
    results, _ = load_results(d)
    for r in results["robots"]:
        assert fmt(r["analyses"]["workspace"]["volume"]) in text
        for v in r["analyses"]["dynamics"]["peak_force_N"]:
            assert fmt(v) in text
    assert f"page 1 of {pages}" in text and f"page {pages} of {pages}" in text
    # the table of contents links survive as named destinations
    from pypdf import PdfReader

    dests = PdfReader(str(pdf)).named_destinations
    assert {"summary", "dynamics", "provenance"} <= {k.lstrip("/") for k in dests}
    assert not list(d.glob("*.part"))
    # the contents list the page each section starts on
    from workbench.reporting.pdf import anchor_pages

    pages_of = anchor_pages(pdf)
    first = subprocess.run(["pdftotext", "-f", "1", "-l", "2", "-layout", str(pdf), "-"],
                           capture_output=True, text=True, check=True).stdout
    for i, (sid, title) in enumerate(SECTIONS.items(), start=1):
        m = re.search(rf"{i}\. {re.escape(title)}\s+(\d+)", first)
        assert m, title
        assert int(m.group(1)) == pages_of[sid], (title, m.group(1), pages_of[sid])
        page_text = subprocess.run(["pdftotext", "-f", str(pages_of[sid]), "-l",
                                    str(pages_of[sid]), str(pdf), "-"], capture_output=True,
                                   text=True, check=True).stdout
        assert f"{i}. {title}" in page_text


def test_pdf_missing_engine_still_writes_html(rendered, tmp_path, monkeypatch):
    import workbench.reporting.pdf as pdfmod

    d, _ = rendered
    copy = tmp_path / "nopdf"
    copy.mkdir()
    for name in ("results.json", "arrays.npz"):
        shutil.copy(d / name, copy / name)
    monkeypatch.setattr(pdfmod, "pdf_engine_problem",
                        lambda: "PySide6.QtWebEngineCore is not installed")
    paths = render_report(copy)
    assert paths["html"].exists() and "pdf" not in paths
    assert "QtWebEngineCore is not installed" in paths.messages[0]


# --- a real (small) study through run_study ------------------------------------------------
SMALL_STUDY = """
schema_version = 1
kind = "study"
name = "report-small"
description = "small study for the report tests"

[[robots]]
key = "orthoglide"
robot = "orthoglide"

[[robots]]
key = "prrr"
robot = "1prrr-2prpar"

[analyses.workspace]
step = 0.04

[analyses.trajectory]
law = "quintic"
waypoints = [[-0.06, -0.05, -0.04], [0.06, 0.05, 0.04]]
duration = 0.6
time_step = 0.01

[analyses.dynamics]
gravity = 9.81

[analyses.pinocchio]
enabled = false

[analyses.pybullet]
enabled = false

[report]
title = "Small <study> & report"
formats = ["html"]
"""


@pytest.fixture(scope="module")
def small_study_run(tmp_path_factory):
    runner = pytest.importorskip("workbench.studies.runner")
    base = tmp_path_factory.mktemp("study")
    path = base / "small.toml"
    path.write_text(SMALL_STUDY, encoding="utf-8")
    res = runner.run_study(path, base / "out", formats=("html",))
    return res


@pytest.mark.slow
def test_run_study_report_rerenders_byte_identical(small_study_run, tmp_path):
    out = small_study_run.out_dir
    written = (out / "report.html").read_bytes()
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("results.json", "arrays.npz"):
        shutil.copy(out / name, copy / name)
    again = render_report(copy, formats=("html",))["html"].read_bytes()
    assert again == written
    page = written.decode("utf-8")
    assert "Small &lt;study&gt; &amp; report" in page
    results, _ = load_results(out)
    text = _text_of_html(page)
    for r in results["robots"]:
        ws = r["analyses"]["workspace"]
        assert fmt(ws["volume"]) in text and fmt(ws["cube"]["side"]) in text
        for q, v in r["analyses"]["dynamics"]["peak_force"].items():
            assert fmt(v) in text, (r["key"], q)
    for sid in ("summary", "robots", "kinematics", "workspace", "trajectory", "dynamics",
                "provenance"):
        assert f'id="{sid}"' in page
    # no Pinocchio/PyBullet ran: the verification section is left out unless checks exist
    if not results["verification"].get("checks"):
        assert 'id="verification"' not in page


def test_report_command_never_loads_qt(rendered):
    """The PDF is printed in a child process: the CLI process itself stays Qt-free."""
    import sys

    d, _ = rendered
    code = ("import sys; from workbench.cli import main; rc = main(['report', sys.argv[1]]); "
            "bad = [m for m in sys.modules if m.startswith(('PySide6', 'pyqtgraph'))]; "
            "print('QT', bad); sys.exit(rc)")
    proc = subprocess.run([sys.executable, "-c", code, str(d)], capture_output=True, text=True,
                          timeout=180, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[-1] == "QT []"
    # the command's own last line is the report path
    assert lines[-2] == str(d / ("report.pdf" if pdf_engine_problem() is None else "report.html"))
