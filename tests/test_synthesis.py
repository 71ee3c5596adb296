"""Dimensional synthesis from a prescribed cube: closed form, numerical path, CLI, round trip.

Independent references: the hand values of Chablat & Wenger's design (L = 310.6 mm, strokes
257 mm for a 200 mm cube and psi in [0.5, 2]); the transmission factors the robot model itself
computes at the cube's critical corners; the numerical path (workspace cube search + homothety)
against the closed form; `workbench run` (the workspace analysis' own cube search) on the robot
file written by `workbench synthesize`.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workbench.design.synthesis import (check_cube, cube_holds, orthoglide_closed_form,
                                        orthoglide_diagonal_bounds, synthesize,
                                        transmission_factors)
from workbench.robots import load_robot

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
CLI = [sys.executable, "-m", "workbench"]


def test_closed_form_matches_the_hand_values():
    a1, a2 = orthoglide_diagonal_bounds(0.5, 2.0)
    assert a1 == pytest.approx(1 / math.sqrt(6), rel=1e-15)
    assert a2 == pytest.approx(1 / math.sqrt(18), rel=1e-15)
    L, c, (qlo, qhi) = orthoglide_closed_form(0.2, 0.5, 2.0)
    assert L == pytest.approx(0.2 / (1 / math.sqrt(6) + 1 / math.sqrt(18)), rel=1e-15)
    assert abs(L - 0.3106) < 1e-4
    # strokes by hand: q_min = -L/sqrt6 + sqrt(L^2 - 2 L^2/6) = L/sqrt6, q_max = L/sqrt18 + L
    assert qlo == pytest.approx(L / math.sqrt(6), rel=1e-14)
    assert qhi == pytest.approx(L / math.sqrt(18) + L, rel=1e-14)
    assert abs((qhi - qlo) - 0.2570) < 3e-4
    assert c == pytest.approx(np.full(3, 0.5 * L * (1 / math.sqrt(18) - 1 / math.sqrt(6))))


@pytest.mark.parametrize("psi", [(0.5, 2.0), (0.6, 1.5), (0.4, 3.0)])
def test_critical_corners_sit_on_the_psi_bounds(psi):
    """The robot model's own J_h at the two diagonal corners reaches the bounds exactly, and a
    fine grid of the cube stays inside them (the diagonal is where they bind)."""
    L, c, _ = orthoglide_closed_form(0.2, *psi)
    r = load_robot("orthoglide", {"geometry": {f"l4{k}": L for k in "abc"},
                                  "actuators": {q: [-1.0, 2.0] for q in ("q1", "q2", "q3")}})
    t1, t2 = c[0] - 0.1, c[0] + 0.1
    lo, hi, ok = transmission_factors(r, np.array([[t1] * 3, [t2] * 3]))
    assert ok.all()
    a1, a2 = orthoglide_diagonal_bounds(*psi)
    r1 = min((1 / psi[0] - 1) / 2, 1 - 1 / psi[1])
    # at the negative corner the binding factor is psi_min or psi_max (whichever comes first)
    assert (abs(lo[0] - psi[0]) < 1e-12) or (abs(hi[0] - psi[1]) < 1e-12)
    assert (abs(hi[1] - psi[1]) < 1e-12) or (abs(lo[1] - psi[0]) < 1e-12)
    assert r1 > 0 and a1 > 0 and a2 > 0
    v = check_cube(r, c, 0.2, psi, grid=31, faces=61, strokes=False)
    assert v["passed"], v


def test_cli_synthesize_orthoglide(tmp_path):
    """`workbench synthesize orthoglide --cube 0.2 --psi 0.5 2`: L = 310.6 +- 0.1 mm, strokes
    257.0 +- 0.3 mm, and the fine-grid verification passes (its time:
    tests/benchmarks/bench_synthesis.py)."""
    out = tmp_path / "synth.toml"
    p = subprocess.run(CLI + ["synthesize", "orthoglide", "--cube", "0.2", "--psi", "0.5", "2",
                              "-o", str(out)], capture_output=True, text=True, env=ENV,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert set(d) >= {"geometry", "strokes", "cube", "psi_range"}
    for k in "abc":
        assert abs(d["geometry"][f"l4{k}"] * 1e3 - 310.6) <= 0.1
    for q in ("q1", "q2", "q3"):
        lo, hi = d["strokes"][q]
        assert abs((hi - lo) * 1e3 - 257.0) <= 0.3
    assert d["cube"]["side"] == 0.2 and d["psi_range"] == [0.5, 2.0]
    assert d["verification"]["passed"] and d["verification"]["failed"] == 0
    assert d["verification"]["points"] > 100_000
    assert out.is_file()


def test_written_robot_reproduces_the_cube_through_workbench_run(tmp_path):
    """`workbench run` of a study on the written file: the workspace analysis' own largest psi
    cube is the prescribed one (side within 0.5 %, centre within 2 mm)."""
    robot = tmp_path / "synth.toml"
    p = subprocess.run(CLI + ["synthesize", "orthoglide", "--cube", "0.2", "--psi", "0.5", "2",
                              "-o", str(robot)], capture_output=True, text=True, env=ENV,
                       timeout=60)
    assert p.returncode == 0, p.stderr
    c = np.array(json.loads(p.stdout)["cube"]["centre"])
    study = tmp_path / "s.toml"
    study.write_text('schema_version = 1\nname = "synth"\n[[robots]]\nkey = "s"\n'
                     'robot = "synth.toml"\n[analyses.workspace]\nstep = 0.01\n'
                     'psi_min = 0.5\npsi_max = 2.0\n')
    p = subprocess.run(CLI + ["run", str(study), "-o", str(tmp_path / "out"), "--format", "none",
                              "-q"], capture_output=True, text=True, env=ENV, timeout=300)
    assert p.returncode == 0, p.stderr
    ws = json.loads((tmp_path / "out" / "results.json").read_text())["robots"][0]["analyses"][
        "workspace"]
    assert ws["cube"]["side"] == pytest.approx(0.2, rel=5e-3)
    assert ws["cube"]["side"] <= 0.2 * (1 + 1e-3)   # the strokes end exactly at the cube
    assert np.abs(np.array(ws["cube"]["centre"]) - c).max() < 2e-3


def test_numerical_path_agrees_with_the_closed_form():
    num = synthesize("orthoglide", 0.2, (0.5, 2.0), method="numerical", verify_grid=25)
    L, c, (qlo, qhi) = orthoglide_closed_form(0.2, 0.5, 2.0)
    # the numerical path is a homothety of the whole robot file: the leg length is the one
    # that matters here (l7 only shifts q)
    assert num.geometry["l4a"] == pytest.approx(L, abs=2e-4)
    assert np.abs(num.cube_centre - c).max() < 2e-3
    assert num.verification["passed"], num.verification
    s = num.strokes["q1"]
    assert (s[1] - s[0]) == pytest.approx(qhi - qlo, abs=5e-4)


def _shrunk(res, factor):
    from workbench.design.synthesis import _scaled_description
    from workbench.robots import build_robot

    return build_robot(_scaled_description(res.description, build_robot, factor, release=True))


def test_numerical_synthesis_of_the_1prrr_2prpar_is_minimal():
    """Every bundled architecture (no closed form here): the cube fits, and 2 % shorter legs
    (the same homothety) no longer hold it within the psi bounds."""
    res = synthesize("1prrr-2prpar", 0.15, (0.5, 2.0), verify_grid=25)
    assert res.method.startswith("numerical")
    assert res.verification["passed"], res.verification
    small = _shrunk(res, 0.98)
    v = check_cube(small, res.cube_centre * 0.98, 0.15, (0.5, 2.0), grid=25, faces=69,
                   strokes=False)
    assert not v["passed"]


def test_curved_psi_boundary_scale_is_grown_until_the_lattice_holds_and_minimal():
    """The 3PRRR (elbow limits bound its cube, psi = 1 everywhere): the workspace analysis'
    cube scaled to 150 mm misses the verification lattice at a few corners; the scale grows
    until the lattice holds, and a 0.01 % smaller homothety (same relative centre) fails it."""
    res = synthesize("3prrr", 0.15, (0.5, 2.0), verify_grid=25)
    assert res.verification["passed"], res.verification
    f = 2 * 25 + 19
    small = _shrunk(res, 0.9999)
    assert not check_cube(small, res.cube_centre * 0.9999, 0.15, (0.5, 2.0), grid=25,
                          faces=f, strokes=False)["passed"]


def test_prescribed_centre_is_honoured_and_minimal():
    res = synthesize("orthoglide", 0.1, (0.5, 2.0), centre=[0.0, 0.0, 0.0], verify_grid=21)
    assert res.method.startswith("numerical")
    assert list(res.cube_centre) == [0.0, 0.0, 0.0]
    assert res.verification["passed"], res.verification
    # about the fixed centre, the scale is minimal to the bisection's resolution
    r = _shrunk(res, 0.995)
    assert not check_cube(r, [0, 0, 0], 0.1, (0.5, 2.0), grid=21, faces=61,
                          strokes=False)["passed"]


@pytest.mark.parametrize("args, expect", [
    (["--cube", "0.2", "--psi", "1.5", "2"], "--psi: expected 0 < psi_min < 1 < psi_max"),
    (["--cube", "-0.2", "--psi", "0.5", "2"], "--cube: expected a positive cube side"),
    (["--cube", "0.2", "--psi", "0.5", "2", "--centre", "0", "0", "0", "--method",
      "closed-form"], "--method: the closed form is for the Orthoglide"),
])
def test_bad_input_is_one_line_and_exit_2(args, expect):
    p = subprocess.run(CLI + ["synthesize", "orthoglide"] + args, capture_output=True, text=True,
                       env=ENV, timeout=60)
    assert p.returncode == 2
    assert expect in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert "Traceback" not in p.stderr


# --- as a study analysis ([analyses.synthesis]) ---------------------------------------------
BUNDLED = ("orthoglide", "1prrr-2prpar", "2prrr-1prpar", "3prrr", "linear-delta")


def _study_text(robots, table: str, extra: str = "") -> str:
    rob = "".join(f'[[robots]]\nkey = "{r}"\nrobot = "{r}"\n' for r in robots)
    return f'schema_version = 1\nname = "synth"\n{rob}[analyses.synthesis]\n{table}\n{extra}'


@pytest.fixture(scope="module")
def example_run(tmp_path_factory):
    """The bundled example, run once with its HTML report."""
    from workbench.studies.runner import run_study

    out = tmp_path_factory.mktemp("synth") / "out"
    res = run_study(ROOT / "studies" / "synthesis-orthoglide.toml", out, formats=("html",))
    return res, out


def test_study_analysis_is_the_cli_and_the_closed_form(example_run, tmp_path):
    """The example study's results.json holds `workbench synthesize`'s numbers (to 1e-12) and
    the hand values: L = 310.6 +- 0.1 mm, strokes 257.0 +- 0.3 mm, cube verified."""
    res, out = example_run
    p = subprocess.run(CLI + ["synthesize", "orthoglide", "--cube", "0.2", "--psi", "0.5", "2"],
                       capture_output=True, text=True, env=ENV, timeout=60)
    assert p.returncode == 0, p.stderr
    cli = json.loads(p.stdout)
    doc = json.loads((out / "results.json").read_text())
    sy = doc["robots"][0]["analyses"]["synthesis"]
    assert set(sy["geometry"]) == set(cli["geometry"])
    for k, v in cli["geometry"].items():
        assert abs(sy["geometry"][k] - v) <= 1e-12, k
    for q, (lo, hi) in cli["strokes"].items():
        assert abs(sy["strokes"][q][0] - lo) <= 1e-12 and abs(sy["strokes"][q][1] - hi) <= 1e-12
        assert abs(sy["stroke_length"][q] - cli["stroke_lengths"][q]) <= 1e-12
    assert np.abs(np.array(sy["cube"]["centre"]) - cli["cube"]["centre"]).max() <= 1e-12
    assert sy["verification"] == cli["verification"] and sy["method"] == cli["method"]
    assert sy["closed_form"] is True
    # the closed form by hand
    for k in "abc":
        assert abs(sy["geometry"][f"l4{k}"] * 1e3 - 310.6) <= 0.1
    for q in ("q1", "q2", "q3"):
        assert abs(sy["stroke_length"][q] * 1e3 - 257.0) <= 0.3
    L = 0.2 / (1 / math.sqrt(6) + 1 / math.sqrt(18))
    assert sy["longest_leg"] == pytest.approx(L, rel=1e-14)
    assert sy["verification"]["passed"] and sy["verification"]["failed"] == 0
    # the declarations: units and better-direction, and the check passes
    decl = doc["robots"][0]["declared"]["synthesis"]["scalars"]
    assert decl["longest_leg"]["unit"] == "m" and decl["longest_leg"]["better"] == "lower"
    assert decl["stroke_length"]["unit"] == "m" and decl["stroke_length"]["components"] == [
        "q1", "q2", "q3"]
    assert decl["stroke_length"]["value"] == [sy["stroke_length"][q] for q in ("q1", "q2", "q3")]
    # the optimum touches the bounds: the psi found ranks nothing
    assert decl["psi_found.min"]["better"] is None and decl["psi_found.min"]["unit"] == "1"
    assert decl["geometry.l4a"]["value"] == sy["geometry"]["l4a"]
    checks = [c for c in doc["verification"]["checks"] if c["analysis"] == "synthesis"]
    assert len(checks) == 1 and checks[0]["passed"] and checks[0]["value"] == 0
    # the current robot file (310 mm legs) misses the psi bounds somewhere in that cube
    assert sy["geometry_current"]["l4a"] == 0.31 and not sy["current"]["passed"]
    assert sy["current"]["psi_min_found"] < 0.5
    # the workspace analysis of the same run: the robot file's own largest psi cube is just
    # under 200 mm (its legs are 0.6 mm shorter than the synthesis asks)
    ws = doc["robots"][0]["analyses"]["workspace"]
    assert 0.19 < ws["cube"]["side"] < 0.2


def test_study_analysis_equals_the_design_api_for_every_bundled_robot(tmp_path):
    """Every bundled robot through a study: the same numbers as `synthesize()` (to 1e-12),
    the current geometry and strokes those of the robot file, arrays as declared."""
    from workbench.robots import load_description
    from workbench.studies.runner import load_arrays, run_study

    s = tmp_path / "s.toml"
    s.write_text(_study_text(BUNDLED, "cube_side = 0.15\nverify_grid = 15\n"))
    res = run_study(s, tmp_path / "out", formats=())
    arrays = load_arrays(tmp_path / "out")
    for r in res.robots:
        sy = r.analyses["synthesis"].details
        ref = synthesize(r.key, 0.15, (0.5, 2.0), verify_grid=15)
        for k, v in ref.geometry.items():
            assert abs(sy["geometry"][k] - float(v)) <= 1e-12, (r.key, k)
        S = np.array([ref.strokes[q] for q in ("q1", "q2", "q3")])
        assert np.abs(arrays[f"{r.key}/synthesis/strokes"] - S).max() <= 1e-12, r.key
        assert np.abs(np.array(sy["cube"]["centre"]) - ref.cube_centre).max() <= 1e-12
        assert sy["verification"] == ref.verification, r.key
        d = load_description(r.key)
        assert sy["geometry_current"] == {k: float(v) for k, v in d.geometry.items()}
        assert arrays[f"{r.key}/synthesis/strokes_current"].tolist() == [
            list(d.strokes[q]) for q in ("q1", "q2", "q3")]
        box = arrays[f"{r.key}/synthesis/cube_box"]
        assert np.allclose(box[:, 1] - box[:, 0], 0.15, rtol=0, atol=1e-15)
        # the check of the synthesised cube is the fine-grid verification
        check = [c for c in res.checks if c["robot"] == r.key and c["analysis"] == "synthesis"]
        assert check[0]["passed"] == ref.verification["passed"]


def test_study_overrides_are_the_starting_point(tmp_path):
    """A robot with overrides is synthesised from its overridden description: the numerical
    path is a homothety, so longer legs give the same synthesised robot up to the proportions
    the override changed (here: all l4 doubled -> every length in proportion to the new file)."""
    from workbench.robots import load_description
    from workbench.studies.runner import run_study

    ov = {"geometry": {"l4a": 0.4, "l4b": 0.4, "l4c": 0.4}}
    s = tmp_path / "s.toml"
    s.write_text('schema_version = 1\n[[robots]]\nkey = "ld"\nrobot = "linear-delta"\n'
                 '[robots.overrides.geometry]\nl4a = 0.4\nl4b = 0.4\nl4c = 0.4\n'
                 '[analyses.synthesis]\ncube_side = 0.1\nverify_grid = 15\n')
    res = run_study(s, tmp_path / "out", formats=())
    sy = res.robots[0].analyses["synthesis"].details
    ref = synthesize(load_description("linear-delta", ov), 0.1, (0.5, 2.0), verify_grid=15)
    assert sy["geometry_current"]["l4a"] == 0.4
    for k, v in ref.geometry.items():
        assert abs(sy["geometry"][k] - float(v)) <= 1e-12, k


def test_report_section_values_units_and_escaping(example_run, tmp_path):
    """The report's synthesis section: the prescription, the per-robot table with the
    synthesised and current values (m), the verification; a robot name with markup is
    escaped."""
    import html as _html
    import re

    from workbench.reporting import fmt, render_report
    from workbench.studies.results import StudyResult
    from workbench.studies.runner import run_study

    res, out = example_run
    text = (out / "report.html").read_text()
    sec = re.search(r'<section id="synthesis">(.*?)</section>', text, re.S)
    assert sec, "no synthesis section"
    body = _html.unescape(re.sub(r"<[^>]+>", " ", sec.group(1)))
    words = " ".join(body.split()).replace(" ,", ",")   # numbers sit in no-break spans
    sy = res.robots[0].analyses["synthesis"].details
    assert "Dimensional synthesis" in words and "Prescription" in words
    assert "cube side m 0.2" in words
    assert "transmission factor bounds [ψ_min, ψ_max] – 0.5, 2" in words
    L = fmt(sy["geometry"]["l4a"])
    assert L == "0.3106"
    assert f"l4a m 0.31 {L} {fmt(sy['geometry']['l4a'] / 0.31)}" in words
    st = fmt(sy["stroke_length"]["q1"])
    assert st == "0.257"
    assert f"stroke q1 m 0.268 {st} {fmt(sy['stroke_length']['q1'] / 0.268)}" in words
    lo, hi = sy["strokes"]["q1"]
    assert f"range of q1 [min, max] m 0.171, 0.439 {fmt(lo)}, {fmt(hi)}" in words
    assert f"longest leg reach (its reach lengths summed) m 0.31 {L}" in words
    assert f"sum of the strokes m 0.804 {fmt(sy['stroke_total'])}" in words
    assert f"cube points outside the bounds points {sy['current']['failed']} of " \
           f"{sy['current']['points']} 0 of {sy['verification']['points']}" in words
    assert "synthesised robot holds the cube" in words
    assert "current robot does not hold it" in words
    # the table of contents lists it
    assert '<a href="#synthesis">' in text
    # a user string with markup: escaped everywhere
    s = tmp_path / "s.toml"
    s.write_text('schema_version = 1\n[[robots]]\nkey = "og"\nrobot = "orthoglide"\n'
                 '[robots.overrides]\nname = "<script>alert(1)</script> & Co"\n'
                 '[[robots]]\nkey = "ld"\nrobot = "linear-delta"\n'
                 '[analyses.synthesis]\nverify_grid = 11\n'
                 '[report]\ntitle = "<b>synth</b>"\n')
    r2 = run_study(s, tmp_path / "o2", formats=("html",))
    t2 = (tmp_path / "o2" / "report.html").read_text()
    sec2 = re.search(r'<section id="synthesis">(.*?)</section>', t2, re.S).group(1)
    assert "&lt;script&gt;alert(1)&lt;/script&gt; &amp; Co" in sec2
    # two robots: the declared scalars side by side, with their units and the better one marked
    w2 = " ".join(_html.unescape(re.sub(r"<[^>]+>", " ", sec2)).split())
    og, ld = (r.analyses["synthesis"].details for r in r2.robots)
    assert "Synthesised robots side by side" in w2
    assert (f"synthesised longest leg reach (its reach lengths summed) m {fmt(og['longest_leg'])} "
            f"{fmt(ld['longest_leg'])}") in w2
    assert f"synthesised actuator stroke · q1 m {fmt(og['stroke_length']['q1'])}" in w2
    assert og["longest_leg"] < ld["longest_leg"]     # the Orthoglide's legs are shorter: ◀
    row = re.search(r"<tr><td>synthesised longest leg.*?</tr>", sec2).group(0)
    assert re.findall(r'<td class="([^"]*)"', row) == ["num best", "num"]
    assert "<script>alert" not in t2 and "<b>synth</b>" not in t2
    assert 'id="interactive"' in t2          # the run's page is the interactive one
    # re-rendering from the saved results gives the same bytes
    render_report(StudyResult.load(tmp_path / "o2"), ["html"])
    assert (tmp_path / "o2" / "report.html").read_text() == t2


def test_interactive_report_has_the_section(example_run):
    from workbench.reporting import render_html
    from workbench.studies.results import StudyResult

    res, out = example_run
    h = render_html(StudyResult.load(out), interactive=True)
    assert '<section id="synthesis">' in h and "0.3106" in h


@pytest.mark.parametrize("table, key, expect", [
    ("psi_min = 1.5", "analyses.synthesis.psi_min", "expected a number (dimensionless) > 0.0 "
                                                    "and < 1.0, got 1.5"),
    ("psi_max = 0.9", "analyses.synthesis.psi_max", "expected a number (dimensionless) > 1.0"),
    ("cube_side = -0.2", "analyses.synthesis.cube_side", "expected a positive length in metres"),
    ("verify_grid = 5000", "analyses.synthesis.verify_grid", "expected an integer >= 5 and "
                                                             "<= 201, got 5000"),
    ("centre = [0.0, 0.0]", "analyses.synthesis.centre", "expected a list of 3 values"),
    ('method = "fast"', "analyses.synthesis.method", "expected one of 'auto'"),
    ('method = "closed-form"\ncentre = [0.0, 0.0, 0.0]', "analyses.synthesis.method",
     "the closed form is for a free cube centre"),
    ("cube = 0.2", "analyses.synthesis.cube", "unknown key (expected one of: centre, cube_side"),
])
def test_bad_setting_is_one_line_with_file_and_key_and_exit_2(tmp_path, table, key, expect):
    s = tmp_path / "bad.toml"
    s.write_text(_study_text(["orthoglide"], table))
    p = subprocess.run(CLI + ["run", str(s), "-o", str(tmp_path / "out"), "--format", "none"],
                       capture_output=True, text=True, env=ENV, timeout=60, cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert lines[0].startswith(f"bad.toml: {key}: "), lines[0]
    assert expect in lines[0], lines[0]
    assert not (tmp_path / "out").exists()


def test_closed_form_for_another_architecture_is_exit_2_naming_the_key(tmp_path):
    """Asking for the closed form of a robot that has none: found when the run starts on that
    robot; one line naming the study file, the key and the robot, exit 2, nothing written."""
    s = tmp_path / "bad.toml"
    s.write_text(_study_text(["orthoglide", "3prrr"], 'method = "closed-form"\nverify_grid = 11'))
    p = subprocess.run(CLI + ["run", str(s), "-o", str(tmp_path / "out"), "--format", "none",
                              "-q"],
                       capture_output=True, text=True, env=ENV, timeout=120, cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert lines[0].startswith("bad.toml: analyses.synthesis.method: the closed form is for "
                               "the Orthoglide"), lines[0]
    assert 'set method = "numerical" or "auto" (robot \'3prrr\')' in lines[0]
    assert not (tmp_path / "out").exists()


def test_budget_counts_the_checks_and_the_search():
    """The estimate: two fine-grid checks (synthesised and current robot) of
    n^3 + 6 (2 n + 19)^2 points, plus the numerical path's search grid; the documented maximum
    verify_grid stays within the default limits, and a tight time limit names verify_grid."""
    from workbench.design import synthesis_analysis
    from workbench.errors import InputErrors
    from workbench.studies import budget
    from workbench.studies.study import parse_study
    import tomllib

    def study(table):
        return tomllib.loads(_study_text(["orthoglide", "1prrr-2prpar"], table))

    st = parse_study(study("verify_grid = 201"))
    from workbench.robots import build_robot
    robots = [(r.key, build_robot(r.description)) for r in st.robots]
    items = budget.estimate(st.analyses, robots)
    checks = [i for i in items if i.key == "analyses.synthesis.verify_grid"]
    n = 201 ** 3 + 6 * 421 ** 2
    # both robots: synthesised and current robot (sequential: the memory of one, the time of
    # two); the numerical path's scale search (counted for the Orthoglide too: "auto" falls
    # back to it when the closed form's cube fails its check)
    assert [i.count for i in checks] == [n] * 4
    per = synthesis_analysis.COST_PER_CHECK_POINT
    assert sorted(i.seconds for i in checks) == pytest.approx(
        [2 * n * per.seconds] * 2 + [synthesis_analysis.SCALE_CHECKS * n * per.seconds] * 2,
        rel=1e-12)
    assert all(i.peak == n * per.peak for i in checks)
    search = [i for i in items if i.key == "analyses.synthesis.method"]
    assert len(search) == 2 and all(i.count > 1e4 for i in search)
    mem, tim = budget.totals(items)
    assert mem < 0.75 * 16e9 and tim < budget.DEFAULT_MAX_TIME
    with pytest.raises(InputErrors) as e:
        parse_study(study("verify_grid = 201"), source="s.toml", max_time=10.0)
    assert e.value.errors[0].key == "analyses.synthesis.verify_grid"
    assert "cube check points, up to 20 times (the scale search)" in e.value.errors[0].message


@pytest.mark.parametrize("robot", ["1prrr-2prpar", "3prrr"])
def test_the_staged_cube_check_decides_as_the_full_one(robot):
    """``cube_holds`` (faces first, stopping at a failure) against ``check_cube`` on the same
    lattice, over sides from well inside to well outside the workspace, with and without the
    strokes, at a grid with and without face samples."""
    r = load_robot(robot)
    c = np.array([0.01, -0.02, 0.015])
    seen = set()
    for side in np.linspace(0.02, 0.4, 39):
        for strokes in (False, True):
            for grid, faces in ((9, 0), (15, 31)):
                full = check_cube(r, c, side, (0.5, 2.0), grid=grid, faces=faces,
                                  strokes=strokes)["passed"]
                assert cube_holds(r, c, side, (0.5, 2.0), grid=grid, faces=faces,
                                  strokes=strokes) == full
                seen.add(full)
    assert seen == {True, False}          # both answers occur in the sweep
