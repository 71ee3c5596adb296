"""500-variant Orthoglide sweep (leg length x platform mass; workspace, maps, trajectory,
dynamics) on 1 and 2 local worker processes and on a 2-worker Dask LocalCluster.

    PYTHONPATH=. .venv/bin/python tests/benchmarks/bench_sweep.py [--variants N] [--out DIR]

Prints one JSON line per engine: wall time of the variants (pool start-up apart), variants/s,
per-task overhead (a trivial task's round trip) against the mean task's work, and whether the
tables are byte-identical across engines. The load average is printed too: on a shared machine
compare the ratios, not the absolute rates.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def main() -> None:
    from workbench.design.sweep import run_sweep
    from workbench.studies.study import load_study

    ap = argparse.ArgumentParser()
    ap.add_argument("--variants", type=int, default=500, help="25 x (N / 25) variants")
    ap.add_argument("--out", default=None)
    ap.add_argument("--engines", default="local1,local2,dask2")
    a = ap.parse_args()
    study = load_study(ROOT / "studies" / "sweep-orthoglide.toml")
    if a.variants != 500:
        sweep = study.sections["sweep"]
        p0, p1 = sweep.parameters
        p1 = dataclasses.replace(p1, steps=max(1, a.variants // p0.steps))
        study = dataclasses.replace(study, sections={
            "sweep": dataclasses.replace(sweep, parameters=(p0, p1))})
    out = Path(a.out or tempfile.mkdtemp(prefix="bench-sweep-"))
    tables = {}
    for eng in a.engines.split(","):
        t0 = time.perf_counter()
        load0 = os.getloadavg()[0]
        if eng.startswith("dask"):
            from distributed import LocalCluster

            with LocalCluster(n_workers=int(eng[4:]), threads_per_worker=1, processes=True,
                              dashboard_address=None) as cl:
                res = run_sweep(study, out / eng, scheduler=cl.scheduler_address)
        else:
            res = run_sweep(study, out / eng, workers=int(eng[5:]), scheduler="")
        total = time.perf_counter() - t0
        tables[eng] = (out / eng / "sweep.csv").read_bytes()
        e = res.engine
        print(json.dumps({"engine": eng, "variants": len(res.rows), "wall_s": e["wall_s"],
                          "total_s_with_startup": round(total, 2),
                          "variants_per_s": e["variants_per_s"], "startup_s": e["startup_s"],
                          "tasks": e["tasks"], "batch_size": e["batch_size"],
                          "per_task_overhead_s": e["per_task_overhead_s"],
                          "mean_task_work_s": e["mean_task_work_s"],
                          "overhead_fraction": e["overhead_fraction"],
                          "busy_fraction": e["parallel_efficiency"],
                          "work_s": e["work_s"], "work_cpu_s": e["work_cpu_s"],
                          "cpu_share_of_workers": e["cpu_share"],
                          "cpu_s_per_variant": round(e["work_cpu_s"] / len(res.rows), 4),
                          "ok": sum(r["status"] == "ok" for r in res.rows),
                          "loadavg_1min_start_end": [load0, os.getloadavg()[0]]}), flush=True)
    names = list(tables)
    print(json.dumps({"identical_tables": all(tables[n] == tables[names[0]] for n in names),
                      "out": str(out)}))


if __name__ == "__main__":
    main()
