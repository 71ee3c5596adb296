"""Served drag latency: from a drag message sent by a client to the updated pose on the clients.

    .venv/bin/python tests/benchmarks/bench_serve.py [N]

Starts ``workbench serve studies/paper-comparison.toml`` (both robots) on loopback, connects
clients that speak the page's protocol (``tests/serve_client.py``), and sends N gizmo drag
messages (``TransformControlsUpdateMessage``, as the page sends while the handle is dragged),
each to a new pose, 0.12 s apart. For each it measures the time until a client has the
panel update that carries that exact pose (the server moved the platform, solved the IK of
both robots, computed J_h, κ, ψ, the distance to singularity and the way out, redrew the bodies
and the handle, sent every panel). With 1 client (the one dragging) and with 10 clients (one
drags, nine watch, each watcher in its own process as each browser is, their times taken on
the system's monotonic clock that every process shares): the median and the 90th percentile
over every client and drag. Floor:
30 ms median. Reference path: the same model work in this process
(``Manipulator.move_to`` + the status of both robots), so the ratio is what the network, the
gate, viser and the drawing add.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from serve_client import Client  # noqa: E402

N = int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1] != "--watch" else 100
FLOOR_MS = 30.0


def poses(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.03, 0.03, size=(n, 3))


GAP = 0.12      # s between two drag messages: every client has the last pose by then


def watch(url, seed, n, out):
    """A watching client in its own process (as each browser is): the time (the system's
    monotonic clock, shared by every process) at which each pose of the drag arrived."""
    import json

    c = Client(url)
    try:
        c.wait(lambda c: c.ready(), 60)
        print("ready", flush=True)
        got = []
        for P in poses(n, seed):
            P = [float(x) for x in P]
            got.append(c.wait(lambda c: (e := c.exact()) is not None and e["P"] == P
                              and c.exact_t, 30))
        Path(out).write_text(json.dumps(got))
    finally:
        c.close()


def run(url, n_clients, n, tmp):
    """Latencies (ms) of ``n`` drags seen by the dragging client and ``n_clients - 1``
    watchers, each watcher in its own process."""
    import json

    seed = n_clients
    outs = [Path(tmp) / f"watch-{n_clients}-{k}.json" for k in range(n_clients - 1)]
    procs = [subprocess.Popen([sys.executable, __file__, "--watch", url, str(seed), str(n),
                               str(o)], stdout=subprocess.PIPE, text=True) for o in outs]
    drag = Client(url)
    try:
        for p in procs:
            assert p.stdout.readline().strip() == "ready"
        drag.wait(lambda c: c.ready(), 60)
        drag.drag_handle([0.0, 0.0, 0.0], "start")
        t0s, lat = [], []
        for P in poses(n, seed):
            P = [float(x) for x in P]
            t0 = time.perf_counter()
            drag.drag_handle(P)
            t1 = drag.wait(lambda c: (e := c.exact()) is not None and e["P"] == P
                           and c.exact_t, 20)
            lat.append((t1 - t0) * 1e3)
            t0s.append(t0)
            time.sleep(max(0.0, GAP - (time.perf_counter() - t0)))
        drag.drag_handle(P, "end")
        for p, o in zip(procs, outs):
            p.wait(60)
            lat += [(t1 - t0) * 1e3 for t0, t1 in zip(t0s, json.loads(o.read_text()))]
        return np.array(lat)
    finally:
        drag.close()
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(10)
            p.stdout.close()


def reference(n):
    from workbench.gui.state import Manipulator
    from workbench.robots import load_robot

    m = Manipulator([load_robot("orthoglide"), load_robot("1prrr-2prpar")])
    m.move_to([0.001, 0.0, 0.0])
    _ = m.status
    ts = []
    for P in poses(n, 99):
        t = time.perf_counter()
        m.move_to(P)
        _ = m.status
        ts.append((time.perf_counter() - t) * 1e3)
    return float(np.median(ts))


def main():
    err = open(os.devnull, "w")
    p = subprocess.Popen([sys.executable, "-m", "workbench", "serve",
                          str(ROOT / "studies" / "paper-comparison.toml"), "--port", "0"],
                         stdout=subprocess.PIPE, stderr=err, text=True, cwd=ROOT)
    try:
        url = p.stdout.readline().strip().replace("http://", "ws://")
        time.sleep(3.0)                        # the surfaces computed at the start are done
        ref = reference(N)
        print(f"reference: Manipulator.move_to + status of both robots in-process: "
              f"{ref:.2f} ms median")
        results = {}
        import tempfile

        tmp = tempfile.mkdtemp(prefix="bench-serve-")
        for k in (1, 10):
            lat = run(url, k, N, tmp)
            med, p90 = float(np.median(lat)), float(np.percentile(lat, 90))
            results[k] = med
            print(f"{k:2d} client{'s' if k > 1 else ' '}: drag message -> updated pose on the "
                  f"client: {med:.2f} ms median, {p90:.2f} ms p90 ({len(lat)} samples); "
                  f"{med / ref:.1f}x the in-process model work")
        ok = all(v < FLOOR_MS for v in results.values())
        print(f"floor: {FLOOR_MS:g} ms median with 1 and 10 clients -> "
              f"{'PASS' if ok else 'FAIL'} ({results[1]:.2f} / {results[10]:.2f} ms)")
        return 0 if ok else 1
    finally:
        p.terminate()
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(10)
        p.stdout.close()
        err.close()


if __name__ == "__main__":
    if sys.argv[1:2] == ["--watch"]:
        watch(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5])
        sys.exit(0)
    sys.exit(main())
