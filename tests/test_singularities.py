"""Singular loci where the closed-form determinants say, and distances to them."""

import math
import time

import numpy as np
import pytest

import workbench
from workbench.analysis.maps import SliceSpec, slice_axes
from workbench.analysis.singularities import (distance_map, distance_to_singularity, grid_loci,
                                              roots_on_segment, singularity_functions)

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

L = 0.31


@pytest.fixture(scope="module")
def ortho():
    return workbench.load_robot("orthoglide")


def _detA_orthoglide(P):
    """Independent closed form: rows of A are the unit leg directions, from eq. 3/6:
    (S_a, -y, -z)/L, (-x, S_b, -z)/L, (-x, -y, S_c)/L."""
    x, y, z = P.T
    Sa, Sb, Sc = (np.sqrt(L**2 - y**2 - z**2), np.sqrt(L**2 - z**2 - x**2),
                  np.sqrt(L**2 - x**2 - y**2))
    A = np.stack([np.stack([Sa, -y, -z], -1), np.stack([-x, Sb, -z], -1),
                  np.stack([-x, -y, Sc], -1)], -2) / L
    return np.linalg.det(A)


def test_orthoglide_diagonal_closed_form(ortho):
    t = np.linspace(-0.2, 0.2, 41)
    P = np.stack([t, t, t], -1)
    S = np.sqrt(L**2 - 2 * t**2)
    dA, dB, _ = singularity_functions(ortho, P)
    np.testing.assert_allclose(dA, (S + t) ** 2 * (S - 2 * t) / L**3, atol=1e-14)
    np.testing.assert_allclose(dB, (S / L) ** 3, rtol=1e-12)
    # roots along the diagonal: simple at t = L/sqrt(6), double (A of rank one) at -L/sqrt(3)
    a, b = -0.25, 0.25
    tr, double = roots_on_segment(ortho, [a] * 3, [b] * 3)
    tt = a + (b - a) * tr
    assert len(tt) == 2
    assert tt[1] == pytest.approx(L / math.sqrt(6), abs=1e-12) and not double[1]
    assert tt[0] == pytest.approx(-L / math.sqrt(3), abs=1e-7) and double[0]


def test_parallel_locus_on_a_slice_through_the_diagonal_root(ortho):
    t0 = L / math.sqrt(6)
    box = np.array([[-0.25, 0.25]] * 3)
    axes, _ = slice_axes(box, SliceSpec("z", t0), 101)
    pts, kinds = grid_loci(ortho, axes)
    par = pts[kinds == 0]
    assert len(par) > 20
    np.testing.assert_allclose(par[:, 2], t0, atol=0)
    # every refined point is on det A = 0 by the independent closed form ...
    assert np.max(np.abs(_detA_orthoglide(par))) < 1e-10
    # ... and the curve passes through the diagonal root
    assert np.min(np.linalg.norm(par - t0, axis=1)) < 0.5 * (box[0, 1] - box[0, 0]) / 100


def test_serial_loci_are_the_cylinders(ortho):
    box = np.array([[-0.4, 0.4]] * 3)
    axes, _ = slice_axes(box, SliceSpec("z", 0.03), 81)
    pts, kinds = grid_loci(ortho, axes)
    # leg a: S_a = 0 on y^2 + z^2 = L^2; leg b: z^2 + x^2 = L^2; leg c: x^2 + y^2 = L^2
    for k, (i, j) in ((1, (1, 2)), (2, (2, 0)), (3, (0, 1))):
        p = pts[kinds == k]
        assert len(p) > 4
        np.testing.assert_allclose(np.hypot(p[:, i], p[:, j]), L, atol=1e-10)


def test_prrr_elbow_locus():
    robot = workbench.load_robot("1prrr-2prpar")
    la = robot.legs[0]
    box = np.array([[-0.1, 0.1], [-0.75, 0.35], [-0.75, 0.35]])
    axes, _ = slice_axes(box, SliceSpec("x", 0.0), 111)
    pts, kinds = grid_loci(robot, axes)
    p = pts[kinds == 1]
    assert len(p) > 20
    # sin(phi3a) = 0: the 2R chain stretched, |(y, z) - (y0a, z0a)| = l3a + l4a, or folded,
    # |l3a - l4a| (= 0 here: the grid node on the leg's axis is a folded singular point)
    y0, z0 = (la.o - la.c) @ la.f, (la.o - la.c) @ la.g       # the axis offset (y0a, z0a)
    r = np.hypot(p[:, 1] - y0, p[:, 2] - z0)
    stretched = np.abs(r - (la.l3 + la.l4)) < 1e-10
    folded = np.abs(r - abs(la.l3 - la.l4)) < 1e-8
    assert np.all(stretched | folded) and stretched.sum() > 20


def test_distance_to_singularity(ortho):
    t = time.perf_counter()
    d, nearest, kind = distance_to_singularity(ortho, [0.0, 0.0, 0.0])
    assert time.perf_counter() - t < 2.0       # interactive (about 0.05 s on an idle machine)
    # from the isotropic point, the nearest singular point is the diagonal root (L/sqrt(6))(1,1,1)
    assert kind == 0
    assert d == pytest.approx(L / math.sqrt(2), rel=1e-4)
    np.testing.assert_allclose(nearest, L / math.sqrt(6), atol=2e-3)
    # independent: KD-tree over the refined singular points of a 3D grid
    n = 61
    axes = [np.linspace(-0.4, 0.4, n)] * 3
    pts, kinds = grid_loci(ortho, axes)
    P = np.array([[0.0, 0.0, 0.0], [0.25, 0.0, 0.0], [0.05, -0.08, 0.1]])
    dk, _ = distance_map(P, pts, kinds)
    dr, _, _ = distance_to_singularity(ortho, P)
    h = 0.8 / (n - 1)
    assert np.all(dr <= dk * (1 + 1e-5))      # the ray search finds as close a point
    assert np.all(dk - dr < h)                # the grid points are at most a step from the locus
    # (0.25, 0, 0): the cylinders of legs b and c (x^2 + z^2 = L^2) are 0.06 away
    assert dr[1] == pytest.approx(0.06, abs=1e-7)
