"""Parameter sweeps of a study: variants, one table, Pareto front, per-variant results on request.

A study's ``[sweep]`` table (:mod:`workbench.design.sweep_settings`) says which parameters vary
and how; every variant runs in a worker (:mod:`workbench.design.variants`, on the engines of
:mod:`workbench.design.engines`), or NSGA-II chooses them (:mod:`workbench.design.optimise`).
The table holds one row per variant: index, status (``ok``, ``failed``, ``check-failed``),
reason, the parameters and every scalar with its unit in the header (``name [unit]``).

Output folder (built in a temporary sibling and renamed into place at the end, as the runner
does: a cancelled, failed or killed sweep leaves the folder as it was)::

    sweep.csv      the table (byte-identical for the same study and seed, whatever the engine)
    pareto.csv     the non-dominated feasible rows (when objectives are declared)
    sweep.json     spec, columns and units, Pareto indices, chosen design, engine measurements
    report.html    self-contained figures (when [sweep] report = true)
    variants/      per-variant results folders (keep_results = true)
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from workbench import fileio
from workbench.design.sweep_settings import (SweepParameter, SweepSettings, objective_matrix,
                                             parse_constraint, parse_objective)
from workbench.design.variants import base_payload, scalar_unit
from workbench.errors import Cancelled, InputError
from workbench.fileio import write_atomic
from workbench.settings import settings_to_table

SWEEP_SCHEMA_VERSION = 1


# --- variants -----------------------------------------------------------------------------
def parameter_values(p: SweepParameter) -> list[float]:
    """The factorial values of one parameter."""
    if p.values:
        return [float(v) for v in p.values]
    lo, hi = p.range
    return [float(v) for v in np.linspace(lo, hi, p.steps)] if p.steps > 1 else [float(lo)]


def make_variants(s: SweepSettings) -> list[dict[str, float]]:
    """Parameter values of every variant (factorial or Latin hypercube), in table order."""
    if s.method == "factorial":
        grids = [parameter_values(p) for p in s.parameters]
        return [dict(zip([p.name for p in s.parameters], combo))
                for combo in itertools.product(*grids)]
    if s.method == "lhs":
        from scipy.stats import qmc

        U = qmc.LatinHypercube(d=len(s.parameters), rng=np.random.default_rng(s.seed)).random(
            s.samples)
        out = []
        for u in U:
            row = {}
            for p, x in zip(s.parameters, u):
                if p.values:
                    row[p.name] = float(p.values[min(int(x * len(p.values)), len(p.values) - 1)])
                else:
                    row[p.name] = float(p.range[0] + x * (p.range[1] - p.range[0]))
            out.append(row)
        return out
    raise ValueError(f"no fixed variant list for method {s.method!r}")


# --- table ------------------------------------------------------------------------------------
def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def table_columns(rows: list[dict], settings: SweepSettings) -> list[str]:
    names = sorted({k for r in rows for k in r["scalars"]})
    return [p.name for p in settings.parameters] + names


def _row_units(rows: list[dict]) -> dict[str, str]:
    """The declared units of the scalars of the rows (the analyses' declarations)."""
    out: dict[str, str] = {}
    for r in rows:
        out.update(r.get("units") or {})
    return out


def write_table_text(rows: list[dict], settings: SweepSettings, extra: Mapping[str, list] = None
                     ) -> str:
    """CSV text: one header line (``name [unit]``), one row per variant, floats with repr."""
    cols = table_columns(rows, settings)
    punit = {p.name: p.unit for p in settings.parameters}
    extra = extra or {}
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    head = ["variant", "status", "reason"] + list(extra)
    declared = _row_units(rows)
    for c in cols:
        u = punit[c] if c in punit else declared.get(c) or scalar_unit(c)
        head.append(f"{c} [{u}]" if u else c)
    w.writerow(head)
    for k, r in enumerate(rows):
        vals = {**r["values"], **r["scalars"]}
        w.writerow([r["variant"], r["status"], r["reason"]] + [_fmt(extra[e][k]) for e in extra]
                   + [_fmt(vals.get(c)) for c in cols])
    return buf.getvalue()


# --- Pareto front -------------------------------------------------------------------------------
def pareto_mask(F: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Non-dominated rows among ``ok`` (minimisation), shape (N,)."""
    idx = np.flatnonzero(ok)
    out = np.zeros(len(F), bool)
    for i in idx:
        d = np.all(F[idx] <= F[i], 1) & np.any(F[idx] < F[i], 1)
        out[i] = not d.any()
    return out


def choose(F: np.ndarray, front: np.ndarray) -> int | None:
    """The front row closest to the ideal point after normalising each objective to [0, 1]."""
    idx = np.flatnonzero(front)
    if not len(idx):
        return None
    f = F[idx]
    lo, hi = f.min(0), f.max(0)
    span = np.where(hi > lo, hi - lo, 1.0)
    d = np.linalg.norm((f - lo) / span, axis=1)
    return int(idx[int(np.argmin(d))])


def check_objective_names(rows: list[dict], settings: SweepSettings) -> None:
    """Every objective/constraint name is a column of the ok rows, else a clear error."""
    have = {k for r in rows if r["status"] == "ok" for k in r["scalars"]}
    if not have:
        return
    names = [parse_objective(o)[1] for o in settings.objectives] + [
        parse_constraint(c)[0] for c in settings.constraints]
    for i, n in enumerate(names):
        if n not in have:
            close = sorted(k for k in have if k.split(".")[0] == n.split(".")[0])[:12]
            raise InputError(f"no scalar {n!r} in the results (columns of that analysis: "
                             f"{', '.join(close)})", "sweep", "objectives" if i < len(
                                 settings.objectives) else "constraints")


# --- the sweep --------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """What :func:`run_sweep` returns."""

    out_dir: Path
    rows: list
    columns: list
    pareto: list
    chosen: int | None
    engine: dict
    report: Path | None = None
    seconds: float = 0.0

    @property
    def table_csv(self) -> Path:
        return self.out_dir / "sweep.csv"

    def summary(self) -> str:
        ok = sum(r["status"] == "ok" for r in self.rows)
        rate = len(self.rows) / self.seconds if self.seconds > 0 else float("nan")
        return (f"{len(self.rows)} variants ({ok} ok, {len(self.rows) - ok} failed or failing a "
                f"check), {self.seconds:.1f} s, {rate:.2f} variants/s on "
                f"{self.engine.get('kind')} x{self.engine.get('workers')}")


def _check_out_dir(out_dir: Path) -> None:
    if out_dir.exists():
        if not out_dir.is_dir():
            raise InputError("exists and is not a directory", source=str(out_dir))
        entries = [p.name for p in out_dir.iterdir()]
        if entries and "sweep.json" not in entries:
            raise InputError("the output directory exists and does not hold sweep results "
                             "(no sweep.json); choose another with -o", source=str(out_dir))


def auto_batch_size(n: int, workers: int, tasks_per_worker: int = 16,
                    max_batch: int = 64) -> int:
    """About ``tasks_per_worker`` tasks per worker (load balance, progress), at most
    ``max_batch`` variants per task (the engine says both: see ``tasks_per_worker`` and
    ``max_batch`` of :mod:`workbench.design.engines`)."""
    return max(1, min(max_batch, math.ceil(n / max(1, workers * tasks_per_worker))))


def run_sweep(study, out_dir: str | Path, progress: Callable[[float, str], None] | None = None,
              cancel: Callable[[], bool] | None = None, *, on_event=None, workers: int | None = None,
              scheduler: str | None = None, engine=None) -> SweepResult:
    """Run a study's ``[sweep]``: every variant, the table, the Pareto front, the report.

    Parameters
    ----------
    study : Study or path
        With a ``[sweep]`` table.
    out_dir : path
        Output folder, replaced atomically at the end.
    progress : callable(fraction, message), optional
        As for :func:`~workbench.studies.runner.run_study` (the GUI's progress bar).
    cancel : callable() -> bool, optional
        Polled while the variants run; True stops the workers, raises
        :class:`~workbench.errors.Cancelled` and leaves ``out_dir`` as it was.
    on_event : callable(dict), optional
        Machine-readable progress: ``{"done", "total", "failed", "fraction", "elapsed_s",
        "eta_s"}`` after every finished task.
    workers, scheduler : optional
        Override ``[sweep] workers`` and ``scheduler``.
    engine : Engine, optional
        An already open engine (tests, repeated sweeps); not closed here.
    """
    from workbench.design import engines as E
    from workbench.studies.study import Study, load_study

    t_start = time.perf_counter()
    if not isinstance(study, Study):
        study = load_study(study)
    s = study.sections.get("sweep")
    if s is None:
        raise InputError("the study has no [sweep] table", study.source, "sweep")
    out_dir = Path(out_dir).resolve()
    _check_out_dir(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    fileio.remove_stale(out_dir)
    tmp = fileio.partial_folder(out_dir)
    if tmp.exists():
        shutil.rmtree(tmp)
    base = base_payload(study)
    scheduler = s.scheduler if scheduler is None else scheduler
    workers = s.workers if workers is None else workers
    own = engine is None
    try:
        tmp.mkdir(parents=True)
        if s.keep_results:
            (tmp / "variants").mkdir()
            base["keep_dir"] = str(tmp / "variants")
        if own:
            engine = E.open_engine(scheduler, workers)
        t0 = time.perf_counter()
        engine.start(base)
        startup = time.perf_counter() - t0 + getattr(engine, "startup_s", 0.0)
        overhead = engine.probe(10)
        ev = _Evaluator(engine, s, progress, cancel, on_event)
        t_work = time.perf_counter()
        if s.method == "nsga2":
            from workbench.design.optimise import run_nsga2

            ev.total = s.population * s.generations
            rows, generation = run_nsga2(s, ev)
            extra = {"generation": generation}
        else:
            variants = make_variants(s)
            ev.total = len(variants)
            rows = ev.evaluate(list(enumerate(variants)))
            extra = {}
        wall = time.perf_counter() - t_work
        check_objective_names(rows, s)
        front, chosen = np.zeros(len(rows), bool), None
        if s.objectives:
            F, G, usable = objective_matrix(rows, s)
            feasible = usable & np.all(G <= 0, 1)
            front = pareto_mask(F, feasible)
            chosen = choose(F, front)
            extra = {**extra, "feasible": [int(v) for v in feasible],
                     "pareto": [int(v) for v in front],
                     "chosen": [int(i == chosen) for i in range(len(rows))]}
        write_atomic(tmp / "sweep.csv", write_table_text(rows, s, extra))
        if s.objectives:
            sel = [k for k in range(len(rows)) if front[k]]
            write_atomic(tmp / "pareto.csv", write_table_text(
                [rows[k] for k in sel], s, {k: [v[i] for i in sel] for k, v in extra.items()}))
        work = sum(ev.task_seconds)
        n_tasks = len(ev.task_seconds)
        mean_task = work / n_tasks if n_tasks else 0.0
        engine_info = {
            "kind": engine.kind, "workers": engine.workers,
            "address": getattr(engine, "address", None),
            "batch_size": ev.batch_size, "tasks": n_tasks,
            "startup_s": round(startup, 4), "wall_s": round(wall, 4),
            "work_s": round(work, 4), "work_cpu_s": round(sum(ev.task_cpu), 4),
            "cpu_share": round(sum(ev.task_cpu) / work, 4) if work else None,
            "variants_per_s": round(len(rows) / wall, 4) if wall else None,
            "per_task_overhead_s": round(overhead, 6), "mean_task_work_s": round(mean_task, 6),
            "overhead_fraction": round(overhead / (overhead + mean_task), 6) if mean_task else None,
            "parallel_efficiency": round(work / (wall * engine.workers), 4) if wall else None,
        }
        cols = table_columns(rows, s)
        punit = {p.name: p.unit for p in s.parameters}
        meta = {"schema_version": SWEEP_SCHEMA_VERSION, "study": study.source,
                "study_sha256": study.sha256, "sweep": settings_to_table(s),
                "variants": len(rows),
                "failed": [{"variant": r["variant"], "status": r["status"], "reason": r["reason"]}
                           for r in rows if r["status"] != "ok"],
                "columns": [{"name": c, "unit": punit[c] if c in punit else
                         _row_units(rows).get(c) or scalar_unit(c),
                             "parameter": c in punit} for c in cols],
                "pareto": [int(k) for k in np.flatnonzero(front)],
                "chosen": None if chosen is None else {
                    "variant": rows[chosen]["variant"], "values": rows[chosen]["values"],
                    "objectives": {o: rows[chosen]["scalars"].get(parse_objective(o)[1])
                                   for o in s.objectives}},
                "engine": engine_info}
        write_atomic(tmp / "sweep.json", json.dumps(_jsonable(meta), indent=1) + "\n")
        report = None
        if s.report:
            from workbench.design.figures import sweep_report_html

            write_atomic(tmp / "report.html", sweep_report_html(study, rows, s, front, chosen,
                                                                engine_info, extra))
            report = out_dir / "report.html"
        if cancel is not None and cancel():
            raise Cancelled("sweep cancelled")
        fileio.normalise_permissions(tmp)
        fileio.replace_folder(tmp, out_dir)
    except BaseException:
        if own and engine is not None and hasattr(engine, "terminate"):
            engine.terminate()
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        if own and engine is not None:
            engine.close()
    if progress:
        progress(1.0, "done")
    return SweepResult(out_dir=out_dir, rows=rows, columns=cols, pareto=meta["pareto"],
                       chosen=chosen, engine=engine_info, report=report,
                       seconds=time.perf_counter() - t_start)


def _jsonable(v):
    from workbench.studies.runner import jsonable

    return jsonable(v)


class _Evaluator:
    """Sends variants to an engine in batches; progress, ETA, cancel; keeps task timings."""

    def __init__(self, engine, settings: SweepSettings, progress, cancel, on_event):
        self.engine, self.s = engine, settings
        self.progress, self.cancel, self.on_event = progress, cancel, on_event
        self.total = 0
        self.done = 0
        self.failed = 0
        self.t0 = time.perf_counter()
        self.task_seconds: list[float] = []
        self.task_cpu: list[float] = []
        self.batch_size = settings.batch_size

    def evaluate(self, items: list[tuple[int, dict]]) -> list[dict]:
        """Rows of the given ``(index, values)`` variants, sorted by index."""
        if not items:
            return []
        if self.s.batch_size:
            b = self.s.batch_size
        else:
            b = auto_batch_size(max(self.total, len(items)), self.engine.workers,
                                getattr(self.engine, "tasks_per_worker", 16),
                                getattr(self.engine, "max_batch", 64))
            b = min(b, max(1, math.ceil(len(items) / self.engine.workers)))
        self.batch_size = max(self.batch_size or 0, b)
        batches = [items[k:k + b] for k in range(0, len(items), b)]
        rows = []
        if self.cancel is not None and self.cancel():
            raise Cancelled("sweep cancelled")
        for _, rws, secs, cpu in self.engine.run(batches, self.cancel):
            rows.extend(rws)
            self.task_seconds.append(secs)
            self.task_cpu.append(cpu)
            self.done += len(rws)
            self.failed += sum(r["status"] != "ok" for r in rws)
            self._report()
        rows.sort(key=lambda r: r["variant"])
        return rows

    def _report(self):
        el = time.perf_counter() - self.t0
        total = max(self.total, self.done)
        eta = el / self.done * (total - self.done) if self.done else None
        ev = {"done": self.done, "total": total, "failed": self.failed,
              "fraction": self.done / total if total else 1.0,
              "elapsed_s": round(el, 3), "eta_s": None if eta is None else round(eta, 1)}
        if self.on_event:
            self.on_event(ev)
        if self.progress:
            tail = "" if eta is None else f", ETA {eta:.0f} s"
            self.progress(0.99 * ev["fraction"],
                          f"variants {self.done}/{total} ({self.failed} failed){tail}")
