"""Throughput of the closed-form inverse dynamics, and its ratio to the per-sample Pinocchio path.

Run on demand (not collected by pytest)::

    .venv/bin/python tests/benchmarks/bench_dynamics.py [--samples 200000] [--pin-samples 200]

Closed form (:mod:`workbench.analysis.dynamics`), vectorised in cache-sized chunks:

* ``full``: from the platform motion (P, v, a): the joint motion through ``robot.motion``
  (IGM, leg rates and accelerations), the Lagrange terms of every body and the batched 9 x 9
  solve for F and lambda; this is what Pinocchio's path computes too;
* ``joint space``: from (theta, thetadot, thetaddot) already known (the study's case: the
  trajectory analysis has them).

Pinocchio path: ``PinocchioModel(robot).inverse_dynamics(P, v, a)`` (workbench/verify), one sample at
a time: assembly, joint motion, RNEA and the constrained least-squares solve.
Floor (issue 4): 100,000 samples/s for the closed form.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import workbench  # noqa: E402
from workbench.analysis.dynamics import DEFAULT_CHUNK, inverse_dynamics  # noqa: E402
from workbench.analysis.trajectory import TrajectorySettings, plan  # noqa: E402

FLOOR = 1.0e5


def samples_along_paper_trajectory(n):
    """n samples (P, v, a) cycling over the paper-like quintic (1 ms steps)."""
    tr = plan(TrajectorySettings())
    idx = np.arange(n) % len(tr.t)
    return tr.x[idx], tr.v[idx], tr.a[idx]


def closed_form_full(robot, P, v, a, chunk=DEFAULT_CHUNK):
    n = len(P)
    F = np.empty((n, 3))
    for k in range(0, n, chunk):
        sl = slice(k, k + chunk)
        th, dth, ddth, ok = robot.motion(P[sl], v[sl], a[sl])
        F[sl] = inverse_dynamics(robot, th, dth, ddth, chunk=chunk)[0]
    return F


def best_of(fn, repeats):
    best = np.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200_000)
    ap.add_argument("--pin-samples", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    try:
        from workbench.verify.pinocchio_model import PinocchioModel
    except ImportError:                                    # pragma: no cover
        PinocchioModel = None
    floor_ok = True
    for name in ("orthoglide", "1prrr-2prpar"):
        robot = workbench.load_robot(name)
        P, v, a = samples_along_paper_trajectory(args.samples)
        th, dth, ddth, _ = robot.motion(P, v, a)
        t_full, F = best_of(lambda: closed_form_full(robot, P, v, a), args.repeats)
        t_joint, _ = best_of(lambda: inverse_dynamics(robot, th, dth, ddth), args.repeats)
        rate_full, rate_joint = args.samples / t_full, args.samples / t_joint
        floor_ok &= rate_full >= FLOOR
        print(f"{robot.name}: closed form {rate_full:,.0f} samples/s from (P, v, a), "
              f"{rate_joint:,.0f} samples/s from (theta, thetadot, thetaddot) "
              f"[floor {FLOOR:,.0f}: {'ok' if rate_full >= FLOOR else 'BELOW'}]")
        if PinocchioModel is None:
            print("  Pinocchio path: workbench.verify.pinocchio_model not available")
            continue
        m = min(args.pin_samples, args.samples)
        pm = PinocchioModel(robot)
        stride = max(1, 601 // m)
        sel = (np.arange(m) * stride) % 601
        t0 = time.perf_counter()
        F_pin, _ = pm.inverse_dynamics(P[sel], v[sel], a[sel])
        t_pin = time.perf_counter() - t0
        rate_pin = m / t_pin
        err = np.nanmax(np.abs(F_pin - F[sel])) / np.abs(F).max()
        print(f"  Pinocchio path: {rate_pin:,.0f} samples/s ({m} samples); "
              f"closed form / Pinocchio = {rate_full / rate_pin:,.0f}x; "
              f"max |F_closed - F_pin| / peak |F| = {err:.1e}")
    return 0 if floor_ok else 1


if __name__ == "__main__":
    sys.exit(main())
