"""Throughput of the workspace / map pipeline on a 100^3 grid, against an honest per-point loop.

Run: ``.venv/bin/python tests/benchmarks/bench_workspace.py [--n 100]``

* pipeline: :func:`workbench.analysis.maps.point_measures` (IGM, J_h^-1, closed-form singular
  values, det A and det B of the velocity equation, actuator and passive-joint limits) on every
  grid point, in cache-sized chunks; floor 1e6 points/s;
* per-point loop: the same quantities one point at a time with the robot's array API on (1, 3)
  arrays and numpy.linalg (svd, det), timed on a subsample and extrapolated;
* whole analyses of one robot on the 100^3 grid: the workspace (reachability, refined volume,
  largest cube) and the maps' 3D grid (global figures); floor 2 s each.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

import workbench  # noqa: E402
from workbench.analysis.maps import MapsSettings, point_measures, run_maps  # noqa: E402
from workbench.analysis.workspace import WorkspaceSettings, default_box, run_workspace  # noqa: E402


def per_point(robot, P):
    out = []
    for p in P:
        p = p[None]
        q, Jinv, ok = robot.solve_ik(p)
        lim = robot.within_limits(p, q)["all"]
        s = np.linalg.svd(Jinv[0], compute_uv=False) if ok[0] else np.ones(3)
        A, B, _ = robot.velocity_matrices(p)
        out.append((lim[0], s[2] / s[0], 1 / s[0], 1 / s[2], np.linalg.det(A[0]), np.linalg.det(B[0]),
                    np.linalg.norm(Jinv[0], axis=1)))
    return out


def best_of(f, repeat=3):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        r = f()
        ts.append(time.perf_counter() - t)
    return min(ts), r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100, help="grid points per side")
    ap.add_argument("--loop-sample", type=int, default=2000)
    args = ap.parse_args(argv)
    n = args.n
    ok_all = True
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for name in ("orthoglide", "1prrr-2prpar"):
        robot = workbench.load_robot(name)
        box = default_box(robot)
        axes = [np.linspace(b[0], b[1], n) for b in box]
        P = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        point_measures(robot, P[:100000])                       # warm-up
        t_pipe, m = best_of(lambda: point_measures(robot, P))
        rate = len(P) / t_pipe
        sub = P[np.random.default_rng(0).choice(len(P), args.loop_sample, replace=False)]
        t_loop, _ = best_of(lambda: per_point(robot, sub), repeat=1)
        loop_rate = len(sub) / t_loop
        # the two agree on the subsample
        ms = point_measures(robot, sub)
        ref = per_point(robot, sub[:200])
        ic = np.array([r[1] for r in ref])
        reach = np.array([r[0] for r in ref])
        assert np.array_equal(reach, ms["reachable"][:200])
        assert np.allclose(ic[reach], ms["inverse_condition"][:200][reach], rtol=1e-9)

        step = float(np.max(box[:, 1] - box[:, 0])) / (n - 1)
        t_ws, ws = best_of(lambda: run_workspace(robot, WorkspaceSettings(box=box.tolist(),
                                                                          step=step)), repeat=1)
        ms_set = MapsSettings(box=box.tolist(), grid_resolution=n, slices=(), singularities=False)
        t_maps, mp = best_of(lambda: run_maps(robot, ms_set), repeat=1)
        full = MapsSettings(box=box.tolist(), grid_resolution=n)
        t_full, _ = best_of(lambda: run_maps(robot, full), repeat=1)
        print(f"\n{robot.name}: {len(P)} grid points ({n}^3)")
        print(f"  pipeline (IGM, J_h, singular values, det A, det B, limits): {t_pipe:.3f} s, "
              f"{rate / 1e6:.2f} M points/s")
        print(f"  per-point loop: {loop_rate:.0f} points/s (extrapolated {len(P) / loop_rate:.0f} s "
              f"for the grid); speed-up x{rate / loop_rate:.0f}")
        print(f"  workspace analysis (grid {ws.reachable.shape}, refined volume, cube): {t_ws:.2f} s "
              f"[{', '.join(f'{k} {v:.2f}' for k, v in ws.timing.items())}]")
        print(f"  maps 3D grid (global figures): {t_maps:.2f} s")
        print(f"  maps with 4 slices, singular loci and distance maps: {t_full:.2f} s")
        print(f"  volume {ws.volume * 1e3:.3f} dm^3, cube side {ws.cube_side * 1e3:.1f} mm, "
              f"GCI {mp.gci_mean:.4f}, fraction in psi bounds {mp.fraction_psi:.4f}")
        floor_ok = rate >= 1e6 and t_ws < 2.0 and t_maps < 2.0
        ok_all &= floor_ok
        print(f"  floors (>= 1 M points/s, each 100^3 analysis < 2 s): "
              f"{'met' if floor_ok else 'NOT met'}")
    return 0 if ok_all else 1


if __name__ == "__main__":
    raise SystemExit(main())
