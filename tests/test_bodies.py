"""Link bodies follow the geometry: a length override changes mass, centre of mass and inertia as
a hand computation of the new bar says, and the dynamics with them."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import workbench
from workbench.analysis.dynamics import inverse_dynamics_cartesian
from workbench.errors import InputErrors
from workbench.robots.description import (BUNDLED_DIR, parse_robot, read_toml,
                                          section_inertia)

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

RHO, R = 0.15 / 0.31, 0.01   # the bundled bars: kg/m, solid rod radius (robots/orthoglide.toml)


def _bar_by_hand(L):
    """Uniform solid rod of length L along local x: mass, com, principal moments about the com."""
    m = RHO * L
    return m, np.array([L / 2, 0.0, 0.0]), np.array([m * R * R / 2, m * (3 * R * R + L * L) / 12,
                                                     m * (3 * R * R + L * L) / 12])


def test_length_override_moves_com_and_changes_mass_and_inertia():
    # (q1 at the home pose grows with the leg: its stroke is moved with it)
    robot = workbench.load_robot("orthoglide", overrides={"geometry": {"l4a": 0.40},
                                                          "actuators": {"q1": [0.26, 0.53]}})
    m, com, I = _bar_by_hand(0.40)
    for name in ("bar1_a", "bar2_a"):
        b = robot.bodies[name]
        assert b.mass == pytest.approx(0.15 * 0.40 / 0.31, rel=1e-14)
        np.testing.assert_allclose(b.com, [0.20, 0.0, 0.0], rtol=0, atol=1e-15)
        np.testing.assert_allclose(b.inertia, np.diag(I), rtol=1e-13, atol=0)
        assert b.mass == pytest.approx(m, rel=1e-14)
    # the other legs keep the prototype's bar
    m31, com31, I31 = _bar_by_hand(0.31)
    assert robot.bodies["bar1_b"].mass == pytest.approx(m31, rel=1e-14)
    np.testing.assert_allclose(robot.bodies["bar1_b"].com, com31, atol=1e-15)


def _explicit(data, name, mass, com, I):
    data["bodies"][name] = {"mass": float(mass), "com": [float(c) for c in com],
                            "inertia": [float(I[0]), float(I[1]), float(I[2]), 0.0, 0.0, 0.0]}


def test_length_override_dynamics_equal_hand_computed_bars():
    """F of the overridden robot = F of the same robot with the hand-computed bars written out
    explicitly, and differs clearly from F with the prototype's bars left in place."""
    L = 0.40
    strokes = {f"q{k}": [0.1, 0.6] for k in (1, 2, 3)}
    over = {"geometry": {"l4a": L}, "actuators": strokes}
    robot = workbench.load_robot("orthoglide", overrides=over)
    data = read_toml(BUNDLED_DIR / "orthoglide.toml")
    data["geometry"]["l4a"] = L
    data["actuators"] = strokes
    hand, stale = copy.deepcopy(data), copy.deepcopy(data)
    m, com, I = _bar_by_hand(L)
    m0, com0, I0 = _bar_by_hand(0.31)
    for name in ("bar1_a", "bar2_a"):
        _explicit(hand, name, m, com, I)
        _explicit(stale, name, m0, com0, I0)
    r_hand = workbench.robots.build_robot(parse_robot(hand))
    r_stale = workbench.robots.build_robot(parse_robot(stale))
    rng = np.random.default_rng(11)
    P = rng.uniform(-0.06, 0.06, (40, 3))
    v = rng.normal(0, 0.5, (40, 3))
    a = rng.normal(0, 5.0, (40, 3))
    F, _, ok = inverse_dynamics_cartesian(robot, P, v, a)
    Fh, _, okh = inverse_dynamics_cartesian(r_hand, P, v, a)
    Fs, _, _ = inverse_dynamics_cartesian(r_stale, P, v, a)
    assert ok.all() and okh.all()
    np.testing.assert_allclose(F, Fh, rtol=1e-12, atol=1e-12 * np.abs(Fh).max())
    # the stale bar (com 0.155 m, m 0.31^2/12) is off by far more than rounding
    assert np.abs(F - Fs).max() > 1e-3 * np.abs(F).max()


def test_explicit_com_off_the_link_is_refused():
    data = read_toml(BUNDLED_DIR / "orthoglide.toml")
    data["geometry"]["l4b"] = 0.12
    _explicit(data, "bar1_b", 0.15, [0.155, 0.0, 0.0], [7.5e-6, 1.2e-3, 1.2e-3])
    with pytest.raises(InputErrors) as exc:
        parse_robot(data, source="x.toml")
    msg = str(exc.value.errors[0].one_line())
    assert "bodies.bar1_b.com" in msg and "off its link" in msg and "l4b = 0.12" in msg
    data["geometry"]["l4b"] = 0.31
    data["bodies"]["bar1_b"]["com"] = [0.1, 0.002, 0.0]            # off the axis
    with pytest.raises(InputErrors, match="off its link"):
        parse_robot(data, source="x.toml")


@pytest.mark.parametrize("table, message", [
    ({"mass": 0.1, "linear_density": 0.5, "section": "rod", "radius": 0.01}, "exactly one of mass"),
    ({"mass": 0.1, "section": "rod"}, "radius"),
    ({"mass": 0.1, "section": "hexagon"}, "expected one of slender, rod, tube, box"),
    ({"mass": 0.1, "section": "rod", "radius": 0.01, "com_fraction": 0.3}, "mid-length"),
    ({"mass": 0.1, "section": "tube", "radius": 0.01, "inner_radius": 0.02}, "inner_radius < radius"),
    ({"mass": 0.1, "inertia": [1e-3, 1e-3, 1e-3, 0, 0, 0], "com_fraction": 1.5}, "[0, 1]"),
    ({"mass": 0.1}, "exactly one of section"),
])
def test_bad_link_bodies_get_one_line_errors(table, message):
    data = read_toml(BUNDLED_DIR / "orthoglide.toml")
    data["bodies"]["bar2_c"] = table
    with pytest.raises(InputErrors) as exc:
        parse_robot(data, source="x.toml")
    lines = [e.one_line() for e in exc.value.errors]
    assert any("bodies.bar2_c" in ln and message in ln for ln in lines), lines


def test_section_inertia_against_hand_values_and_integration():
    m, L = 0.3, 0.5
    np.testing.assert_allclose(np.diag(section_inertia(m, L, 0, "slender", {})),
                               [0.0, m * L * L / 12, m * L * L / 12], rtol=1e-15)
    ro, ri = 0.02, 0.015
    np.testing.assert_allclose(np.diag(section_inertia(m, L, 2, "tube",
                                                       {"radius": ro, "inner_radius": ri})),
                               [m * (3 * (ro * ro + ri * ri) + L * L) / 12] * 2
                               + [m * (ro * ro + ri * ri) / 2], rtol=1e-14)
    # box along y, width along z, height along x: midpoint-rule integration over the volume
    b, h = 0.04, 0.02
    I = section_inertia(m, L, 1, "box", {"width": b, "height": h})
    n = 60
    g = (np.arange(n) + 0.5) / n - 0.5
    X, Y, Z = np.meshgrid(h * g, L * g, b * g, indexing="ij")
    dm = m / X.size
    ref = dm * np.array([np.sum(Y * Y + Z * Z), np.sum(X * X + Z * Z), np.sum(X * X + Y * Y)])
    np.testing.assert_allclose(np.diag(I), ref, rtol=2e-3)
    assert np.count_nonzero(I - np.diag(np.diag(I))) == 0


def test_prrr_links_follow_l3a_and_l4a():
    robot = workbench.load_robot("1prrr-2prpar", overrides={"geometry": {"l3a": 0.30}})
    b = robot.bodies["link3_a"]
    m = 0.8 * 0.30
    assert b.mass == pytest.approx(m, rel=1e-14)
    np.testing.assert_allclose(b.com, [0.0, 0.15, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.diag(b.inertia), [m * (3e-4 + 0.09) / 12, m * 1e-4 / 2,
                                                    m * (3e-4 + 0.09) / 12], rtol=1e-13)
    assert robot.bodies["link4_a"].mass == pytest.approx(0.2, rel=1e-14)
