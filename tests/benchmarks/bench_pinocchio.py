"""Per-sample Pinocchio constrained inverse dynamics: samples/s, and the closed form's ratio to it.

Run on demand (not collected by pytest)::

    .venv/bin/python tests/benchmarks/bench_pinocchio.py [--samples 601]

Pinocchio path per sample (``workbench.verify.pinocchio_model``): assembly at the platform
position (closed-form start, verified by the loop-closure residual), joint velocity and
acceleration of the tree from Pinocchio's Jacobians and drifts, RNEA, and the least-squares
solve of ``[S^T Jc^T][tau; lambda] = RNEA``. Also timed: the same without assembly and joint
motion (RNEA + constraint Jacobian + solve only), and ``constraintDynamics`` (forward).
Closed form: ``workbench.analysis.dynamics.inverse_dynamics_cartesian`` over all samples at once.

``measure(name, samples)`` returns the numbers as a dict for other benchmarks.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import workbench  # noqa: E402
from workbench.analysis.trajectory import TrajectorySettings, run_trajectory  # noqa: E402
from workbench.verify.pinocchio_model import PinocchioModel  # noqa: E402


def _timed(fn, repeat=1):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def measure(name: str, samples: int = 601) -> dict:
    """Samples/s of the Pinocchio paths and of the closed form along the default trajectory."""
    robot = workbench.load_robot(name)
    st = TrajectorySettings(samples=samples)
    tr = run_trajectory(robot, st)
    x, v, a = tr.x, tr.v, tr.a
    n = len(x)
    model = PinocchioModel(robot)

    t_full, (F, lam, Q, QD, QDD) = _timed(
        lambda: model.inverse_dynamics(x, v, a, return_joint_motion=True))

    def core():
        out = np.empty((n, 3))
        for k in range(n):
            out[k] = model._id_one(Q[k], QD[k], QDD[k])[0]
        return out
    t_core, F_core = _timed(core, 3)

    def forward():
        out = np.empty((n, 3))
        for k in range(n):
            out[k] = model._fd_one(Q[k], QD[k], F[k])[0]
        return out
    t_fd, a_fd = _timed(forward)

    res = {"robot": name, "samples": n,
           "pinocchio_id_samples_per_s": n / t_full,
           "pinocchio_id_core_samples_per_s": n / t_core,
           "pinocchio_fd_samples_per_s": n / t_fd,
           "round_trip_error": float(np.abs(a_fd - a).max() / np.abs(a).max())}
    try:
        from workbench.analysis.dynamics import inverse_dynamics_cartesian
    except ImportError:                                  # pragma: no cover
        return res
    reps = max(1, 200_000 // n)
    xs, vs, as_ = (np.tile(y, (reps, 1)) for y in (x, v, a))
    inverse_dynamics_cartesian(robot, xs[:n], vs[:n], as_[:n])            # warm-up
    t_cf, (F_cf, _, _) = _timed(lambda: inverse_dynamics_cartesian(robot, xs, vs, as_), 3)
    res["closed_form_samples_per_s"] = len(xs) / t_cf
    res["ratio_closed_form_to_pinocchio"] = res["closed_form_samples_per_s"] / res[
        "pinocchio_id_samples_per_s"]
    res["max_rel_diff"] = float(np.abs(F - F_cf[:n]).max() / np.abs(F_cf[:n]).max())
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=601)
    args = ap.parse_args(argv)
    for name in ("orthoglide", "1prrr-2prpar"):
        r = measure(name, args.samples)
        print(f"{name:14s} Pinocchio inverse dynamics: {r['pinocchio_id_samples_per_s']:7.0f} samples/s "
              f"(core RNEA + Jc + solve {r['pinocchio_id_core_samples_per_s']:.0f}/s; "
              f"constraintDynamics {r['pinocchio_fd_samples_per_s']:.0f}/s; round trip "
              f"{r['round_trip_error']:.1e})")
        if "closed_form_samples_per_s" in r:
            print(f"{'':14s} closed form: {r['closed_form_samples_per_s']:,.0f} samples/s; ratio "
                  f"closed form / Pinocchio = {r['ratio_closed_form_to_pinocchio']:,.0f}; "
                  f"forces agree to {r['max_rel_diff']:.1e} of the peak")
    return 0


if __name__ == "__main__":
    sys.exit(main())
