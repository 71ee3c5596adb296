"""Throughput of the closed-form inverse dynamics, against its numpy reference and Pinocchio.

Run on demand (not collected by pytest)::

    .venv/bin/python tests/benchmarks/bench_dynamics.py [--samples 200000] [--pin-samples 200]

Public calls of :mod:`workbench.analysis.dynamics`, fused numba kernels
(:mod:`workbench.analysis.dynamics_kernels`), each timed against the plain numpy path in the
same run (``ratio``):

* ``(P, v, a)``: ``inverse_dynamics_cartesian(robot, P, v, a)``: the joint motion (IGM, leg
  rates and accelerations), the Lagrange terms of every body and the block elimination for F
  and lambda; this is what Pinocchio's path computes too; reference: ``robot.motion`` and the
  numpy blocks (``_inverse_dynamics_cartesian_numpy``);
* ``joint space``: ``inverse_dynamics(robot, theta, thetadot, thetaddot)``, what the study's
  dynamics analysis runs (``run_dynamics``: the trajectory analysis has the joint motion);
  reference: the same call under ``dynamics_kernels.disabled()``.

Rates are best-of-``--repeats`` wall clock; ``cpu`` is the process CPU time of that best run
(all threads; the machine may be shared: compare ratios, and see the load average printed).
Pinocchio path: ``PinocchioModel(robot).inverse_dynamics(P, v, a)`` (workbench/verify), one sample
at a time: assembly, joint motion, RNEA and the constrained least-squares solve.
Floor (speed issue): 2,000,000 samples/s from (P, v, a) for the closed form.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import workbench  # noqa: E402
from workbench.analysis import dynamics_kernels as dk  # noqa: E402
from workbench.analysis.dynamics import (  # noqa: E402
    _inverse_dynamics_cartesian_numpy, inverse_dynamics, inverse_dynamics_cartesian)
from workbench.analysis.trajectory import TrajectorySettings, plan  # noqa: E402

FLOOR = 2.0e6


def samples_along_paper_trajectory(n):
    """n samples (P, v, a) cycling over the paper-like quintic (1 ms steps)."""
    tr = plan(TrajectorySettings())
    idx = np.arange(n) % len(tr.t)
    return tr.x[idx], tr.v[idx], tr.a[idx]


def best_of(fn, repeats):
    """(best wall time, CPU time of that run, output)."""
    best = (np.inf, np.inf)
    out = None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, (time.perf_counter() - t0, time.process_time() - c0))
    return best[0], best[1], out


def _line(label, n, fast, ref):
    (tf, cf), (tr, cr) = fast, ref
    return (f"  {label}: {n / tf:,.0f} samples/s (cpu {cf / n * 1e6:.3f} us/sample), numpy "
            f"reference {n / tr:,.0f} samples/s (cpu {cr / n * 1e6:.3f} us/sample); "
            f"ratio {tr / tf:,.1f}x wall, {cr / cf:,.1f}x cpu")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200_000)
    ap.add_argument("--pin-samples", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    try:
        from workbench.verify.pinocchio_model import PinocchioModel
    except ImportError:                                    # pragma: no cover
        PinocchioModel = None
    t0 = time.perf_counter()
    dk.compile_all()
    print(f"kernels compiled or loaded from the cache in {time.perf_counter() - t0:.1f} s; "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}, "
          f"{os.cpu_count()} CPUs")
    floor_ok = True
    n = args.samples
    for name in ("orthoglide", "1prrr-2prpar"):
        robot = workbench.load_robot(name)
        P, v, a = samples_along_paper_trajectory(n)
        th, dth, ddth, _ = robot.motion(P, v, a)
        inverse_dynamics_cartesian(robot, P[:10], v[:10], a[:10])      # table built and checked
        tf, cf, (F, lam, ok) = best_of(lambda: inverse_dynamics_cartesian(robot, P, v, a),
                                       args.repeats)
        tr, cr, (Fr, lamr, okr) = best_of(lambda: _inverse_dynamics_cartesian_numpy(robot, P, v, a),
                                          max(1, args.repeats // 2))
        tj, cj, (Fj, _) = best_of(lambda: inverse_dynamics(robot, th, dth, ddth), args.repeats)
        with dk.disabled():
            tjr, cjr, (Fjr, _) = best_of(lambda: inverse_dynamics(robot, th, dth, ddth),
                                         max(1, args.repeats // 2))
        rate = n / tf
        floor_ok &= rate >= FLOOR
        dev = max(np.abs(F - Fr).max() / np.abs(Fr).max(),
                  np.abs(Fj - Fjr).max() / np.abs(Fjr).max())
        print(f"{robot.name} ({n:,} samples; fast path vs numpy: max |dF| / peak |F| = {dev:.1e})")
        print(_line("from (P, v, a)", n, (tf, cf), (tr, cr))
              + f" [floor {FLOOR:,.0f}: {'ok' if rate >= FLOOR else 'BELOW'}]")
        print(_line("from (theta, thetadot, thetaddot)", n, (tj, cj), (tjr, cjr)))
        if PinocchioModel is None:
            print("  Pinocchio path: workbench.verify.pinocchio_model not available")
            continue
        m = min(args.pin_samples, n)
        pm = PinocchioModel(robot)
        stride = max(1, 601 // m)
        sel = (np.arange(m) * stride) % 601
        t0 = time.perf_counter()
        F_pin, _ = pm.inverse_dynamics(P[sel], v[sel], a[sel])
        t_pin = time.perf_counter() - t0
        rate_pin = m / t_pin
        err = np.nanmax(np.abs(F_pin - F[sel])) / np.abs(F).max()
        print(f"  Pinocchio path: {rate_pin:,.0f} samples/s ({m} samples); "
              f"closed form / Pinocchio = {rate / rate_pin:,.0f}x; "
              f"max |F_closed - F_pin| / peak |F| = {err:.1e}")
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0 if floor_ok else 1


if __name__ == "__main__":
    sys.exit(main())
