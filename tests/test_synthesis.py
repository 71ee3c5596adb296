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
import time
from pathlib import Path

import numpy as np
import pytest

from workbench.design.synthesis import (check_cube, orthoglide_closed_form,
                                        orthoglide_diagonal_bounds, synthesize,
                                        transmission_factors)
from workbench.robots import load_robot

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
    257.0 +- 0.3 mm, under 2 s, and the fine-grid verification passes."""
    import resource

    out = tmp_path / "synth.toml"
    best_wall = best_cpu = float("inf")
    for _ in range(3):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        p = subprocess.run(CLI + ["synthesize", "orthoglide", "--cube", "0.2", "--psi", "0.5", "2",
                                  "-o", str(out)], capture_output=True, text=True, env=ENV,
                           timeout=60)
        wall = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
        best_wall, best_cpu = min(best_wall, wall), min(best_cpu, cpu)
        assert p.returncode == 0, p.stderr
        if best_wall < 2.0:
            break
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
    # the whole command (interpreter start, imports, synthesis, verification, writing): its CPU
    # time is under 2 s; its wall time too on a quiet machine (the development machine is shared
    # with other jobs, so wall time gets a looser bound here)
    assert best_cpu < 2.0, f"best of three: {best_cpu:.2f} s CPU"
    assert best_wall < 6.0, f"best of three: {best_wall:.2f} s wall"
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
