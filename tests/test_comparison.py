"""Coupled and decoupled actuators from the structure of J_h^-1, and the claims' preconditions."""

from __future__ import annotations

import numpy as np
import pytest

import workbench
from workbench.analysis.comparison import actuator_structure, compare, sample_poses
from workbench.analysis.dynamics import run_dynamics
from workbench.analysis.trajectory import TrajectorySettings, run_trajectory

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics


def test_structure_needs_more_than_the_isotropic_point():
    og = workbench.load_robot("orthoglide")
    # at the isotropic point J_h^-1 is the identity (every off-diagonal entry vanishes) ...
    at_home = actuator_structure(og, np.zeros((1, 3)))
    assert all(not s["coupled"] for s in at_home.values())
    # ... but q_i = x_i + sqrt(l4^2 - x_j^2 - x_k^2) + l7 depends on all three coordinates
    P = sample_poses(og)
    assert len(P) > 50 and og.within_limits(P)["all"].all()
    assert all(s["coupled"] and s["axes"] == ["x", "y", "z"]
               for s in actuator_structure(og, P).values())
    pr = workbench.load_robot("1prrr-2prpar")
    st = actuator_structure(pr, sample_poses(pr))
    assert st["q1"] == {"coupled": False, "axes": ["x"], "axis": "x"}   # q1 = x + l7a (eq. 2)
    _, Jinv, ok = pr.solve_ik(sample_poses(pr))
    # exact: the decoupled leg's row is its rail axis (1, 0, 0), copied, not computed
    np.testing.assert_array_equal(Jinv[ok][:, 0, 1:], 0.0)
    np.testing.assert_allclose(Jinv[ok][:, 0, 0], 1.0, rtol=0, atol=0)


@pytest.fixture(scope="module")
def runs():
    out = {}
    for key, name, ov in (("og", "orthoglide", None),
                          ("long", "orthoglide", {"name": "Orthoglide long",
                                                  "geometry": {"l4a": 0.35, "l4b": 0.35,
                                                               "l4c": 0.35},
                                                  "actuators": {f"q{i}": [0.22, 0.5]
                                                                for i in (1, 2, 3)}}),
                          ("pr", "1prrr-2prpar", None)):
        r = workbench.load_robot(name, overrides=ov) if ov else workbench.load_robot(name)
        tr = run_trajectory(r, TrajectorySettings(duration=0.3, time_step=0.01))
        out[key] = (r, {"trajectory": tr, "dynamics": run_dynamics(r, tr)})
    return out


def test_claims_need_a_coupled_and_a_decoupled_robot(runs):
    keys = ("og", "long")
    c = compare({k: runs[k][1] for k in keys}, {k: runs[k][0] for k in keys},
                {k: runs[k][0].name for k in keys})
    for claim in c["claims"].values():
        assert claim["verdict"] == "not evaluated"
        assert "no robot with a decoupled motion" in claim["reason"]
    c = compare({"pr": runs["pr"][1]}, {"pr": runs["pr"][0]}, {"pr": "1PRRR+2PRPaR"})
    assert all(cl["verdict"] == "not evaluated" and "all coupled" in cl["reason"]
               for cl in c["claims"].values())


def test_best_per_actuator_and_named_totals(runs):
    keys = ("og", "long", "pr")
    c = compare({k: runs[k][1] for k in keys}, {k: runs[k][0] for k in keys},
                {k: runs[k][0].name for k in keys})
    assert c["classes"] == {"og": "coupled", "long": "coupled", "pr": "decoupled"}
    for row in c["rows"]:
        vals = row["values"]
        if row["better"] == "lower":
            assert row["best"] == min(vals, key=vals.get)
        else:
            assert row["best"] is None          # net work ranks nothing
    for t in c["totals"]:
        assert t["label"].endswith(", total over the actuators")
        for k in keys:
            per = [r["values"][k] for r in c["rows"] if r["quantity"] == t["quantity"]]
            assert t["values"][k] == pytest.approx(sum(per), rel=1e-15)
    with pytest.raises(ValueError, match="unique"):
        compare({k: runs[k][1] for k in keys}, {k: runs[k][0] for k in keys},
                {"og": "A", "long": "A", "pr": "B"})
