"""Benchmark: PyBullet verification wall time per simulated second, both robots and both runs.

Run as ``.venv/bin/python tests/benchmarks/bench_pybullet.py``. Prints, per robot, the wall time
per simulated second of the feed-forward and the tracking run (1 ms steps, the default solver
settings) and the ratio to the closed-form inverse dynamics of the same trajectory.
"""

from __future__ import annotations

import time

import workbench
from workbench.analysis.dynamics import run_dynamics
from workbench.analysis.trajectory import TrajectorySettings, run_trajectory
from workbench.verify.pybullet_sim import PyBulletSettings, run_pybullet


def main() -> None:
    for name in ("orthoglide", "1prrr-2prpar"):
        robot = workbench.load_robot(name)
        tr = run_trajectory(robot, TrajectorySettings())
        run_dynamics(robot, tr)  # warm-up (first call imports and caches)
        t0 = time.perf_counter()
        dyn = run_dynamics(robot, tr)
        t_dyn = time.perf_counter() - t0
        res = run_pybullet(robot, PyBulletSettings(render=False), tr, dyn.F)
        s = res.scalars()
        ff, trk = s["feedforward"], s["tracking"]
        sim = s["simulated_time"]
        print(f"{name:14s} {s['samples']} steps: feed-forward {ff['wall_time_per_simulated_second']:.3f} "
              f"s/s, tracking {trk['wall_time_per_simulated_second']:.3f} s/s; "
              f"closed form {t_dyn / sim:.5f} s/s; PyBullet / closed form "
              f"{(ff['wall_time'] + trk['wall_time']) / t_dyn:.0f}x")


if __name__ == "__main__":
    main()
