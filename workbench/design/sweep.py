"""Parameter sweeps of a study: variants, one table, Pareto front, per-variant results on request.

A study's ``[sweep]`` table (validated by :func:`parse_sweep_table`, hooked into
:func:`workbench.studies.study.parse_study`)::

    [sweep]
    robot = "orthoglide"          # key of the study robot that varies (default: the first)
    method = "factorial"          # "factorial", "lhs" (Latin hypercube) or "nsga2" (optimise)
    samples = 100                 # lhs: number of variants
    seed = 1                      # lhs / nsga2
    strokes = "follow"            # "fixed" or "follow" (shift each stroke with the IGM at P = 0)
    objectives = ["max workspace.cube.side", "min dynamics.max_peak_force"]
    constraints = ["maps.gci_mean >= 0.6"]

    [[sweep.parameters]]
    name = "L"                    # column name
    targets = ["geometry.l4a", "geometry.l4b", "geometry.l4c"]
    range = [0.28, 0.36]          # or values = [...]
    steps = 25                    # factorial: points of the range
    unit = "m"

Targets: ``geometry.KEY`` and ``bodies.BODY.mass`` (robot file overrides, on top of the study's
own), ``actuators.qK.min`` / ``.max`` / ``.length`` (stroke ends; length about the midpoint),
``analyses.KIND.FIELD`` (a number of an analysis' settings, e.g. ``analyses.trajectory.duration``).

Each variant is a study of that one robot with the variant's overrides, validated like a study
file (an unreachable trajectory is a row with its reason), run analysis by analysis as
:func:`workbench.studies.runner.run_study` does (through its ``_call_analysis``), or through
``run_study`` itself into ``variants/NNNNN`` when ``keep_results = true``. The table holds one
row per variant: index, status (``ok``, ``failed``, ``check-failed``), reason, the parameters and
every scalar with its unit in the header (``name [unit]``). Scalars are read by ONE function,
:func:`variant_scalars`.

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
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal, Mapping

import numpy as np

from workbench.errors import Cancelled, InputError, InputErrors
from workbench.fileio import write_atomic

SWEEP_SCHEMA_VERSION = 1
METHODS = ("factorial", "lhs", "nsga2")


@dataclass(frozen=True)
class SweepParameter:
    """One swept parameter (a ``[[sweep.parameters]]`` table)."""

    name: str = field(default="", metadata={
        "doc": "column name of the parameter in the table (letters, digits, '_', '-', '.')",
        "unit": ""})
    targets: tuple[str, ...] = field(default=(), metadata={
        "doc": "what the value sets: geometry.KEY, bodies.BODY.mass, actuators.qK.min|max|"
               "length, analyses.KIND.FIELD (every target gets the same value)", "unit": "",
        "min_items": 1})
    values: tuple[float, ...] = field(default=(), metadata={
        "doc": "explicit values (else the range is used)", "unit": ""})
    range: tuple[float, float] | None = field(default=None, metadata={
        "doc": "[low, high] of the parameter", "unit": "", "ordered": True})
    steps: int = field(default=5, metadata={
        "doc": "factorial: points of the range, ends included", "unit": "", "min": 1,
        "max": 100000})
    unit: str = field(default="", metadata={"doc": "unit shown in the table header", "unit": ""})


@dataclass(frozen=True)
class SweepSettings:
    """Settings of a sweep (study file table ``[sweep]``)."""

    parameters: tuple[SweepParameter, ...] = field(default=(), metadata={
        "doc": "the swept parameters [[sweep.parameters]]", "unit": "", "min_items": 1})
    robot: str = field(default="", metadata={
        "doc": "key of the study robot that varies; empty = the first", "unit": ""})
    method: Literal["factorial", "lhs", "nsga2"] = field(default="factorial", metadata={
        "doc": "factorial (every combination), lhs (Latin hypercube of `samples` variants) or "
               "nsga2 (multi-objective optimisation of the objectives)", "unit": ""})
    samples: int = field(default=100, metadata={
        "doc": "lhs: number of variants", "unit": "", "min": 1, "max": 10000000})
    seed: int = field(default=0, metadata={
        "doc": "seed of the Latin hypercube and of NSGA-II", "unit": "", "min": 0})
    strokes: Literal["fixed", "follow"] = field(default="fixed", metadata={
        "doc": "fixed: the strokes of the robot file; follow: each stroke shifts with the "
               "actuator coordinate of the pose P = 0 when the geometry changes", "unit": ""})
    objectives: tuple[str, ...] = field(default=(), metadata={
        "doc": "'max SCALAR' or 'min SCALAR' (table column names, e.g. 'max workspace.cube."
               "side'): the Pareto front and the chosen design", "unit": ""})
    constraints: tuple[str, ...] = field(default=(), metadata={
        "doc": "'SCALAR >= VALUE' or 'SCALAR <= VALUE' (feasible designs only on the front)",
        "unit": ""})
    generations: int = field(default=10, metadata={
        "doc": "nsga2: number of generations", "unit": "", "min": 1, "max": 100000})
    population: int = field(default=20, metadata={
        "doc": "nsga2: population size", "unit": "", "min": 2, "max": 100000})
    workers: int = field(default=0, metadata={
        "doc": "local worker processes; 0 = one per core", "unit": "", "min": 0})
    scheduler: str = field(default="", metadata={
        "doc": "address of an existing Dask distributed scheduler (tcp://host:8786); empty = "
               "local processes", "unit": ""})
    batch_size: int = field(default=0, metadata={
        "doc": "variants per task; 0 = automatic (local processes: about 16 tasks per worker, "
               "at most 64 variants each; Dask: about 4 per worker, at most 256 each)",
        "unit": "", "min": 0})
    keep_results: bool = field(default=False, metadata={
        "doc": "also write each variant's results folder (results.json, arrays.npz) under "
               "variants/", "unit": ""})
    report: bool = field(default=True, metadata={
        "doc": "write report.html (figures of every objective against every parameter, the "
               "Pareto front, the chosen design)", "unit": ""})


# --- validation ---------------------------------------------------------------------------
_NAME_OK = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.")


def _tuples(v):
    if isinstance(v, list):
        return tuple(_tuples(x) for x in v)
    if isinstance(v, Mapping):
        return {k: _tuples(x) for k, x in v.items()}
    return v


def parse_objective(text: str) -> tuple[str, str]:
    """``'max NAME'`` -> ``('max', 'NAME')``; raises ValueError."""
    parts = str(text).split()
    if len(parts) != 2 or parts[0] not in ("max", "min"):
        raise ValueError(f"expected 'max NAME' or 'min NAME', got {text!r}")
    return parts[0], parts[1]


def parse_constraint(text: str) -> tuple[str, str, float]:
    """``'NAME >= 0.6'`` -> ``('NAME', '>=', 0.6)``; raises ValueError."""
    parts = str(text).split()
    if len(parts) != 3 or parts[1] not in (">=", "<="):
        raise ValueError(f"expected 'NAME >= VALUE' or 'NAME <= VALUE', got {text!r}")
    try:
        v = float(parts[2])
    except ValueError:
        raise ValueError(f"expected a number after {parts[1]}, got {parts[2]!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"expected a finite number after {parts[1]}, got {parts[2]!r}")
    return parts[0], parts[1], v


def parse_sweep_table(table, source: str, robots: list, analyses: Mapping,
                      ) -> tuple[SweepSettings | None, list[InputError]]:
    """Validate a ``[sweep]`` table against the study's robots and analyses.

    Parameters
    ----------
    table : mapping
    source : str
        Study file name for messages.
    robots : list of RobotEntry
        With their descriptions when they were loaded.
    analyses : dict of str to AnalysisEntry
    """
    from workbench.studies.settings import parse_settings

    settings, errors = parse_settings(SweepSettings, _tuples(table), source, "sweep")
    if errors:
        return None, errors
    err = lambda k, m: errors.append(InputError(m, source, f"sweep.{k}"))  # noqa: E731
    keys = [r.key for r in robots]
    entry = None
    if settings.robot:
        if settings.robot not in keys:
            err("robot", f"expected one of the study's robot keys ({', '.join(keys)}), got "
                         f"{settings.robot!r}")
        else:
            entry = robots[keys.index(settings.robot)]
    elif robots:
        entry = robots[0]
    desc = getattr(entry, "description", None)
    if not settings.parameters:
        err("parameters", "expected at least one [[sweep.parameters]] table")
    names = set()
    for i, p in enumerate(settings.parameters):
        pre = f"parameters[{i}]"
        if not p.name or not set(p.name) <= _NAME_OK:
            err(f"{pre}.name", f"expected a name of letters, digits, '_', '-' and '.', got "
                               f"{p.name!r}")
        elif p.name in names or p.name in ("variant", "status", "reason"):
            err(f"{pre}.name", f"duplicate or reserved column name {p.name!r}")
        names.add(p.name)
        if not p.values and p.range is None:
            err(pre, "expected values = [...] or range = [low, high]")
        if p.values and not all(math.isfinite(float(v)) for v in p.values):
            err(f"{pre}.values", "expected finite numbers")
        if settings.method == "nsga2" and p.range is None:
            err(f"{pre}.range", "nsga2 searches continuous ranges: expected range = [low, high]")
        if not p.targets:
            err(f"{pre}.targets", "expected at least one target, e.g. [\"geometry.l4a\"]")
        for j, t in enumerate(p.targets):
            why = _target_problem(t, desc, analyses)
            if why:
                err(f"{pre}.targets[{j}]", why)
    for i, o in enumerate(settings.objectives):
        try:
            _, name = parse_objective(o)
            why = _scalar_name_problem(name, analyses)
            if why:
                err(f"objectives[{i}]", why)
        except ValueError as exc:
            err(f"objectives[{i}]", str(exc))
    for i, c in enumerate(settings.constraints):
        try:
            name, _, _ = parse_constraint(c)
            why = _scalar_name_problem(name, analyses)
            if why:
                err(f"constraints[{i}]", why)
        except ValueError as exc:
            err(f"constraints[{i}]", str(exc))
    if settings.method == "nsga2" and not settings.objectives:
        err("objectives", "nsga2 needs at least one objective ('max NAME' or 'min NAME')")
    if settings.scheduler and "://" not in settings.scheduler and ":" not in settings.scheduler:
        err("scheduler", f"expected a scheduler address like tcp://host:8786, got "
                         f"{settings.scheduler!r}")
    return (None if errors else settings), errors


def _scalar_name_problem(name: str, analyses: Mapping) -> str | None:
    kind = name.split(".", 1)[0]
    if kind == "verification":
        return None
    a = analyses.get(kind)
    if a is None or not a.enabled:
        on = [k for k, v in analyses.items() if v.enabled]
        return (f"expected a scalar of an enabled analysis ({', '.join(on)}), got {name!r}")
    return None


def _target_problem(t: str, desc, analyses: Mapping) -> str | None:
    parts = t.split(".")
    head = parts[0]
    if head == "geometry" and len(parts) == 2:
        if desc is not None and parts[1] not in desc.geometry:
            return (f"unknown geometry parameter {parts[1]!r} of {desc.name!r} (expected one "
                    f"of: {', '.join(desc.geometry)})")
        return None
    if head == "bodies" and len(parts) == 3:
        if parts[2] != "mass":
            return f"expected bodies.BODY.mass, got {t!r}"
        if desc is not None and parts[1] not in desc.bodies:
            return f"unknown body {parts[1]!r} (expected one of: {', '.join(desc.bodies)})"
        return None
    if head == "actuators" and len(parts) == 3:
        if parts[1] not in ("q1", "q2", "q3") or parts[2] not in ("min", "max", "length"):
            return f"expected actuators.q1|q2|q3.min|max|length, got {t!r}"
        return None
    if head == "analyses" and len(parts) == 3:
        a = analyses.get(parts[1])
        if a is None or not a.enabled:
            return f"analysis {parts[1]!r} is not enabled in this study"
        v = getattr(a.settings, parts[2], None)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return (f"expected a numeric setting of [analyses.{parts[1]}], got {parts[2]!r}")
        return None
    return ("expected geometry.KEY, bodies.BODY.mass, actuators.qK.min|max|length or "
            f"analyses.KIND.FIELD, got {t!r}")


def sweep_to_table(s: SweepSettings) -> dict:
    from workbench.studies.settings import settings_to_table

    return settings_to_table(s)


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


# --- one variant (runs in a worker process) ------------------------------------------------
def base_payload(study) -> dict:
    """What every worker needs, once: the study as plain data (a few kB)."""
    s = study.sweep
    key = s.robot or study.robots[0].key
    d = study.to_dict()
    d.pop("sweep", None)
    d["robots"] = [r for r in d["robots"] if r["key"] == key]
    return {"study": d, "base_dir": str(study.base_dir), "source": study.source,
            "parameters": [{"name": p.name, "targets": list(p.targets)} for p in s.parameters],
            "strokes": s.strokes, "keep_dir": None}


def _set(d: dict, path: list[str], value) -> None:
    for k in path[:-1]:
        d = d.setdefault(k, {})
    d[path[-1]] = value


_REFERENCE: dict = {}


def _reference(robot: str, overrides, base_dir: Path):
    """The base robot's strokes and its actuator values (and reachability) at the origin, the
    same for every variant of a sweep: read and solved once per worker (a few entries kept,
    keyed on the robot file's path, size and modification time and on the overrides)."""
    from workbench.robots import build_robot
    from workbench.robots.description import load_description, resolve_robot_path

    path = resolve_robot_path(robot, base_dir)
    st = path.stat()
    key = (str(path), st.st_size, st.st_mtime_ns, json.dumps(overrides, sort_keys=True,
                                                              default=str))
    hit = _REFERENCE.get(key)
    if hit is None:
        ref = load_description(robot, overrides or None, base_dir)
        q0, _, ok0 = build_robot(ref).solve_ik(np.zeros((1, 3)))
        hit = ({k: tuple(v) for k, v in ref.strokes.items()}, q0.copy(), ok0.copy())
        if len(_REFERENCE) > 16:
            _REFERENCE.clear()
        _REFERENCE[key] = hit
    return hit


def _variant_table(base: dict, values: Mapping[str, float]) -> dict:
    """The study table of one variant (the base with the variant's values written in)."""
    import copy

    from workbench.robots.description import load_description

    t = copy.deepcopy(base["study"])
    entry = t["robots"][0]
    ov = entry.setdefault("overrides", {})
    stroke_edits = []
    for p in base["parameters"]:
        v = float(values[p["name"]])
        for target in p["targets"]:
            parts = target.split(".")
            if parts[0] in ("geometry", "bodies"):
                _set(ov, parts, v)
            elif parts[0] == "analyses":
                t["analyses"].setdefault(parts[1], {})[parts[2]] = v
            else:
                stroke_edits.append((parts[1], parts[2], v))
    if base["strokes"] == "follow" or stroke_edits:
        bdir = Path(base["base_dir"])
        ref_strokes, q0, ok0 = _reference(entry["robot"],
                                          base["study"]["robots"][0].get("overrides"), bdir)
        strokes = {k: list(v) for k, v in ref_strokes.items()}
        if base["strokes"] == "follow":
            from workbench.robots import build_robot

            var = build_robot(load_description(entry["robot"], ov or None, bdir))
            q1, _, ok1 = var.solve_ik(np.zeros((1, 3)))
            if ok0[0] and ok1[0]:
                for i, k in enumerate(("q1", "q2", "q3")):
                    d = float(q1[0, i] - q0[0, i])
                    strokes[k] = [strokes[k][0] + d, strokes[k][1] + d]
        for k, end, v in stroke_edits:
            lo, hi = strokes[k]
            if end == "min":
                strokes[k] = [v, hi]
            elif end == "max":
                strokes[k] = [lo, v]
            else:
                m = 0.5 * (lo + hi)
                strokes[k] = [m - v / 2, m + v / 2]
        ov["actuators"] = strokes
    return t


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, InputErrors):
        msgs = [e.message + (f" ({e.key})" if e.key else "") for e in exc.errors]
        return "; ".join(msgs[:3]) + (f"; and {len(msgs) - 3} more" if len(msgs) > 3 else "")
    if isinstance(exc, InputError):
        return exc.message + (f" ({exc.key})" if exc.key else "")
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}"


def run_variant(base: dict, index: int, values: Mapping[str, float]) -> dict:
    """Run one variant; never raises for the variant's own problems (a row with its reason).

    Returns
    -------
    dict
        ``{"variant", "status", "reason", "values", "scalars", "seconds"}``.
    """
    from workbench.studies.study import parse_study

    t0 = time.perf_counter()
    row = {"variant": int(index), "status": "ok", "reason": "", "values": dict(values),
           "scalars": {}}
    try:
        table = _variant_table(base, values)
        study = parse_study(table, source=base["source"], base_dir=Path(base["base_dir"]),
                            check_robots=True, check_reachability=True)
        if base.get("keep_dir"):
            from workbench.studies.runner import run_study

            res = run_study(study, Path(base["keep_dir"]) / f"{index:05d}", formats=())
            live = res.runs[0]
            results, verification, declared = live.results, res.verification, live.declared
        else:
            results, verification, declared = _run_analyses(study)
        row["scalars"] = variant_scalars(results, verification)
        row["units"] = declared_units(declared)
        bad = [c for c in verification.get("checks", []) if not c.get("passed", True)]
        if bad:
            row["status"] = "check-failed"
            row["reason"] = "; ".join(f"{c['check']} = {c['value']!r} (tolerance "
                                      f"{c['tolerance']!r})" for c in bad[:3])
    except (InputError, InputErrors) as exc:
        row.update(status="failed", reason=_one_line(exc), scalars={})
    except Cancelled:
        raise
    except Exception as exc:  # noqa: BLE001 - a variant that breaks is a row, not the end
        row.update(status="failed", reason=_one_line(exc), scalars={})
    row["seconds"] = time.perf_counter() - t0
    return row


def _run_analyses(study):
    """Every enabled analysis of the one robot, as :func:`run_study` runs them (the analysis
    protocol: exactly the declared inputs, the declarations, the declared checks; no files).

    Returns
    -------
    results : dict of kind to result object
    verification : dict
        ``{"passed", "checks"}`` as in results.json.
    declared : dict of kind to :class:`workbench.analysis.contract.Declared`
    """
    from workbench.robots import build_robot
    from workbench.studies.registry import ANALYSES
    from workbench.studies.runner import RobotRun, verification_summary

    entry = study.robots[0]
    robot = build_robot(entry.description)
    run = RobotRun(entry.key, entry.description.name, robot)
    for kind in study.enabled_kinds():
        ak = ANALYSES[kind].protocol()
        settings = study.settings(kind)
        res = ak.run(robot, settings, {k: run.results[k] for k in ak.needs}, None, None)
        run.results[kind] = res
        run.declared[kind] = ak.declare(res, settings)
    return run.results, verification_summary([run]), run.declared


def run_batch(base: dict, batch: list[tuple[int, dict]]) -> tuple[list[dict], float, float]:
    """A task: several variants in one go (batched so the per-task overhead stays small).

    Returns
    -------
    rows : list of dict
    seconds : float
        Wall time spent inside the worker on this task.
    cpu_seconds : float
        CPU time of the worker process on this task (below ``seconds`` when the machine is
        shared: their ratio is the share of a core the worker got).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    rows = [run_variant(base, i, v) for i, v in batch]
    return rows, time.perf_counter() - t0, time.process_time() - c0


# --- the scalars of a variant (the one place to re-point to declared contracts) -------------
_SKIP = {"settings", "timing", "timings", "kind_names", "joint_names", "robot", "law", "slices",
         "grid"}

#: units by the last part of a flattened name (until analyses declare their scalars)
_UNITS = (
    ("workspace.volume", "m^3"), ("workspace.bounding_box", "m"), ("workspace.cube", "m"),
    ("maps.gci", "1"), ("maps.fraction", "1"), ("maps.transmission", "1"), ("maps.psi", "1"),
    ("trajectory.duration", "s"), ("trajectory.time_step", "s"), ("trajectory.samples", ""),
    ("trajectory.max_abs_qdd", "m/s^2"), ("trajectory.max_abs_qd", "m/s"),
    ("trajectory.max_speed", "m/s"), ("trajectory.max_acceleration", "m/s^2"),
    ("trajectory.", "m"),
    ("dynamics.total_moving_mass", "kg"), ("dynamics.peak_power", "W"),
    ("dynamics.energy", "J"), ("dynamics.total_energy", "J"), ("dynamics.", "N"),
    ("verification.", "1"),
)


def scalar_unit(name: str) -> str:
    """Unit of a flattened scalar name ('' when unknown)."""
    for prefix, unit in _UNITS:
        if name.startswith(prefix):
            return unit
    return ""


def _flatten(prefix: str, v, out: dict) -> None:
    if isinstance(v, Mapping):
        for k, x in v.items():
            if k not in _SKIP:
                _flatten(f"{prefix}.{k}", x, out)
    elif isinstance(v, (list, tuple)):
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) or x is None for x in v):
            for i, x in enumerate(v):
                _flatten(f"{prefix}[{i}]", x, out)
    elif isinstance(v, bool):
        out[prefix] = float(v)
    elif isinstance(v, (int, float)):
        out[prefix] = float(v)
    elif v is None:
        out[prefix] = float("nan")


def declared_units(declared: Mapping[str, Any]) -> dict[str, str]:
    """``{flattened name: unit}`` of every declared scalar (``"kind.key"``, and
    ``"kind.key[i]"`` for each component), from the analyses' declarations."""
    out = {}
    for kind, decl in declared.items():
        for d in decl.scalars:
            out[f"{kind}.{d.key}"] = d.unit
            for i in range(len(d.components)):
                out[f"{kind}.{d.key}[{i}]"] = d.unit
    return out


def variant_scalars(results: Mapping[str, Any], verification: Mapping | None = None
                    ) -> dict[str, float]:
    """Every numeric scalar of one robot's results, flattened: ``{"kind.a.b[i]": value}``.

    Parameters
    ----------
    results : dict of str to result object
        ``RobotRun.results`` of :mod:`workbench.studies.runner` (each with ``.scalars()``).
    verification : dict, optional
        ``verification_summary`` output: adds ``verification.passed`` (1 or 0).
    """
    from workbench.studies.runner import jsonable

    out: dict[str, float] = {}
    for kind, res in results.items():
        _flatten(kind, jsonable(res.scalars()), out)
    if verification is not None and verification.get("checks"):
        out["verification.passed"] = float(bool(verification.get("passed", True)))
    return out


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
def objective_matrix(rows: list[dict], settings: SweepSettings):
    """Objectives as minimisation (N, k), constraint violations (N, m), usable mask (N,)."""
    objs = [parse_objective(o) for o in settings.objectives]
    cons = [parse_constraint(c) for c in settings.constraints]
    n = len(rows)
    F = np.full((n, len(objs)), np.nan)
    G = np.zeros((n, len(cons)))
    for i, r in enumerate(rows):
        s = r["scalars"]
        for j, (sense, name) in enumerate(objs):
            v = s.get(name, np.nan)
            F[i, j] = -v if sense == "max" else v
        for j, (name, op, bound) in enumerate(cons):
            v = s.get(name, np.nan)
            G[i, j] = (bound - v) if op == ">=" else (v - bound)
    usable = np.array([r["status"] == "ok" for r in rows], bool) & np.all(np.isfinite(F), 1)
    G = np.where(np.isfinite(G), G, np.inf)
    return F, G, usable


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
    s = study.sweep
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
                "study_sha256": study.sha256, "sweep": sweep_to_table(s),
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
