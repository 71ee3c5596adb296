"""Throughput of the closed-form IK + J_h^-1 + condition number, and its ratio to Pinocchio.

Run on demand (not collected by pytest)::

    .venv/bin/python tests/benchmarks/bench_kinematics.py [--poses 2000000] [--pin-poses 300]

Closed form: ``robot.solve_ik`` (q and J_h^-1, eq. 2, 3, 5, 6, vectorised) followed by the 2-norm
condition number from the closed-form 3x3 singular values (:mod:`workbench.linalg3`; falls back
to ``numpy.linalg.svd`` when that module is missing), in cache-sized chunks.
Pinocchio path, one pose at a time: assembly at the pose (closed-form start verified by the loop
closure residual), dp/dq from the constraint null space, its inverse and condition number.
Floor (issue 2): 2 million poses/s for the closed form on the 2-core CI machine.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import workbench  # noqa: E402

FLOOR = 2.0e6

try:
    from workbench.linalg3 import CHUNK, condition_number3
    COND_SOURCE = "workbench.linalg3 (closed-form singular values)"
except ImportError:                                   # pragma: no cover
    CHUNK = 16384

    def condition_number3(M):
        s = np.linalg.svd(M, compute_uv=False)
        return s[:, 0] / s[:, -1]
    COND_SOURCE = "numpy.linalg.svd (workbench.linalg3 missing)"


def closed_form_pass(robot, P, chunk):
    """IK + J_h^-1 + condition number over all poses, in chunks; returns the outputs."""
    n = len(P)
    q = np.empty((n, 3))
    Jinv = np.empty((n, 3, 3))
    cond = np.empty(n)
    ok = np.empty(n, bool)
    for k in range(0, n, chunk):
        sl = slice(k, k + chunk)
        q[sl], Jinv[sl], ok[sl] = robot.solve_ik(P[sl])
        cond[sl] = condition_number3(Jinv[sl])
    return q, Jinv, cond, ok


def best_of(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def pinocchio_pass(model, P):
    out = np.empty(len(P))
    for k in range(len(P)):
        q = model.assemble(P[k:k + 1])[0]
        J = model.actuator_jacobian(q)
        Jinv = np.linalg.inv(J)
        out[k] = np.linalg.cond(Jinv)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=2_000_000)
    ap.add_argument("--pin-poses", type=int, default=300)
    ap.add_argument("--chunk", type=int, default=CHUNK)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    print(f"condition number: {COND_SOURCE}; chunk {args.chunk} poses")
    rng = np.random.default_rng(0)
    worst = np.inf
    for name in ("orthoglide", "1prrr-2prpar"):
        robot = workbench.load_robot(name)
        P = rng.uniform(-0.1, 0.1, (args.poses, 3))
        closed_form_pass(robot, P[:args.chunk], args.chunk)            # warm-up
        t_cf, (q, Jinv, cond, ok) = best_of(lambda: closed_form_pass(robot, P, args.chunk),
                                            args.repeat)
        rate = args.poses / t_cf
        worst = min(worst, rate)
        # parts, to see where the time goes
        t_ik, _ = best_of(lambda: [robot.solve_ik(P[k:k + args.chunk])
                                   for k in range(0, args.poses, args.chunk)], args.repeat)
        t_c, _ = best_of(lambda: [condition_number3(Jinv[k:k + args.chunk])
                                  for k in range(0, args.poses, args.chunk)], args.repeat)
        t_pub, _ = best_of(lambda: robot.condition_number(P), 1)
        line = (f"{name:14s} closed form IK+J^-1+cond: {rate / 1e6:6.2f} M poses/s "
                f"(solve_ik {args.poses / t_ik / 1e6:.2f} M/s, condition {args.poses / t_c / 1e6:.2f} M/s; "
                f"public robot.condition_number {args.poses / t_pub / 1e6:.2f} M/s)")
        try:
            from workbench.verify.pinocchio_model import PinocchioModel
        except ImportError as exc:                     # pragma: no cover
            print(line, f"| Pinocchio not available: {exc}")
            continue
        model = PinocchioModel(robot)
        Ppin = P[:args.pin_poses]
        pinocchio_pass(model, Ppin[:5])
        t_pin, c_pin = best_of(lambda: pinocchio_pass(model, Ppin), 1)
        rate_pin = len(Ppin) / t_pin
        err = float(np.max(np.abs(c_pin - cond[:len(Ppin)]) / cond[:len(Ppin)]))
        print(line)
        print(f"{'':14s} Pinocchio per pose: {rate_pin:8.0f} poses/s; ratio closed form / "
              f"Pinocchio = {rate / rate_pin:,.0f}; condition numbers agree to {err:.1e} relative")
    status = "PASS" if worst >= FLOOR else "BELOW FLOOR"
    print(f"floor {FLOOR / 1e6:.1f} M poses/s: {status} (slowest robot {worst / 1e6:.2f} M poses/s)")
    return 0 if worst >= FLOOR else 1


if __name__ == "__main__":
    sys.exit(main())
