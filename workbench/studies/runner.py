"""Run a study: every enabled analysis for every robot, comparison, verification, saved results.

:func:`run_study` is the one entry point used by the GUI, the CLI and the tests. Results go to
``out_dir``::

    results.json   {"schema_version", "study", "provenance", "robots": [...], "comparison",
                    "verification": {"passed", "checks": [...]}}
    arrays.npz     "{robot_key}/{analysis}/{array_name}" -> array
    {robot_key}-workspace.ply, .stl
                   surface mesh of each workspace (marching tetrahedra, vertices refined onto
                   the boundary); its volume against the voxel count and the refined volume is
                   ``robots[i].analyses.geometry`` in results.json
    report.html    (and report.pdf) when workbench.reporting is available

The directory is built in a temporary sibling folder and renamed into place at the very end, so
a run that fails, is cancelled or is killed leaves ``out_dir`` exactly as it was.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import importlib
import importlib.metadata
import inspect
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from workbench.errors import Cancelled, InputError, InputErrors
from workbench.studies.migrations import STUDY_SCHEMA_VERSION
from workbench.studies.registry import ANALYSES
from workbench.studies.study import Study, load_study

#: Version of the results.json layout.
RESULTS_SCHEMA_VERSION = 1

#: Packages whose versions go into the provenance.
PROVENANCE_PACKAGES = ("numpy", "scipy", "pin", "pybullet", "PySide6", "pyqtgraph", "open3d",
                       "jinja2", "matplotlib")

Progress = Callable[[float, str], None]


@dataclasses.dataclass
class RobotRun:
    """The results of one robot: the robot model and one result object per analysis kind."""

    key: str
    robot: Any
    results: dict[str, Any] = dataclasses.field(default_factory=dict)
    timings: dict[str, float] = dataclasses.field(default_factory=dict)
    #: :class:`workbench.analysis.geometry3d.WorkspaceGeometry` (mesh, volume cross-check)
    #: when the workspace analysis ran; its files sit in the results folder.
    geometry: Any = None


@dataclasses.dataclass
class StudyResult:
    """What :func:`run_study` returns.

    Attributes
    ----------
    study : Study
    out_dir : Path
        Where results.json, arrays.npz and the reports now are.
    robots : list of RobotRun
    comparison : dict
    verification : dict
        ``{"passed": bool, "checks": [{"robot", "check", "value", "tolerance", "passed"}]}``.
    provenance : dict
    reports : dict of str to Path
        Report files written, by format (paths inside ``out_dir``).
    messages : list of str
        Things a person should know (report formats skipped and why, ...).
    timings : dict of str to float
        Wall time per step, s.
    """

    study: Study
    out_dir: Path
    robots: list[RobotRun]
    comparison: dict
    verification: dict
    provenance: dict
    reports: dict = dataclasses.field(default_factory=dict)
    messages: list = dataclasses.field(default_factory=list)
    timings: dict = dataclasses.field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """True when every verification check passed (or there was none)."""
        return bool(self.verification.get("passed", True))

    @property
    def results_json(self) -> Path:
        return self.out_dir / "results.json"

    @property
    def arrays_npz(self) -> Path:
        return self.out_dir / "arrays.npz"


# --- small helpers ------------------------------------------------------------------------------
def jsonable(v):
    """Plain JSON data: numpy to Python, tuples to lists, non-finite floats to None."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer, int)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, Path):
        return str(v)
    if v is None or isinstance(v, str):
        return v
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return jsonable(dataclasses.asdict(v))
    return str(v)


def _git_revision() -> str | None:
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        if rev.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
        return rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def provenance(study: Study) -> dict:
    """Study file and hash, package versions, date, git revision, platform."""
    import workbench

    versions = {}
    for name in PROVENANCE_PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "study_file": study.source,
        "study_sha256": study.sha256,
        "study_migrated_from": study.migrated_from,
        "workbench_version": workbench.__version__,
        "git_revision": _git_revision(),
        "date": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "packages": versions,
    }


def _call_analysis(fn: Callable, robot, settings, done: dict, progress, cancel):
    """Call a ``run_*`` function, passing earlier results by parameter name.

    Parameters named like an earlier analysis kind (``trajectory_result``, ``dynamics``, ...)
    receive that result; ``settings``, ``progress`` and ``cancel`` are passed by name.
    """
    sig = inspect.signature(fn)
    args, kwargs = [], {}
    params = list(sig.parameters.values())
    for i, p in enumerate(params):
        name = p.name
        if i == 0 and name in ("robot", "model", "r"):
            args.append(robot)
            continue
        if name == "settings":
            value = settings
        elif name == "progress":
            value = progress
        elif name == "cancel":
            value = cancel
        elif name == "robot":
            value = robot
        else:
            match = [k for k in done if k in name or (k == "trajectory" and name.startswith("traj"))
                     or (k == "dynamics" and name in ("closed_form", "dyn"))]
            if "dynamics" in done and "force" in name:
                value = np.asarray(done["dynamics"].F)  # closed-form F_q1..3, (N, 3)
            elif match:
                value = done[match[0]]
            elif p.default is not inspect.Parameter.empty:
                continue
            else:
                raise TypeError(f"{fn.__module__}.{fn.__name__}: no value for parameter {name!r}")
        if p.kind is inspect.Parameter.POSITIONAL_ONLY:
            args.append(value)
        else:
            kwargs[name] = value
    return fn(*args, **kwargs)


# --- verification summary --------------------------------------------------------------------
def _checks_of(kind: str, robot_key: str, result, settings) -> list[dict]:
    """Verification checks a result reports: ``result.checks(settings)`` or ``result.checks()``."""
    fn = getattr(result, "checks", None)
    if fn is None:
        fn = getattr(result, "verification_checks", None)
    if fn is None:
        return []
    if callable(fn):
        try:
            items = fn(settings)
        except TypeError:
            items = fn()
    else:
        items = fn
    out = []
    for c in items or []:
        if dataclasses.is_dataclass(c):
            c = dataclasses.asdict(c)
        c = dict(c)
        value, tol = c.get("value"), c.get("tolerance")
        passed = c.get("passed")
        if passed is None and value is not None and tol is not None:
            passed = abs(float(value)) <= float(tol)
        out.append({"robot": robot_key, "analysis": kind, "check": str(c.get("check", c.get("name"))),
                    "value": jsonable(value), "tolerance": jsonable(tol),
                    "passed": bool(passed) if passed is not None else True,
                    **({"unit": c["unit"]} if "unit" in c else {}),
                    **({"note": c["note"]} if "note" in c else {})})
    return out


#: Checks used when a settings class has no tolerance field for them:
#: kind -> [(check name, scalar key, default tolerance)]
DEFAULT_CHECKS = {
    "pinocchio": [("closed form vs Pinocchio: max |F_cf - F_pin| / peak |F_cf|", "max_rel_diff_per_actuator", 1e-6),
                  ("Pinocchio forward dynamics fed with the closed-form forces: relative "
                   "acceleration error", "round_trip_error_closed_form", 1e-6)],
}


def _find_scalar(d, key):
    """The value of ``key`` anywhere in nested scalars (breadth first), or None."""
    queue = [d]
    while queue:
        cur = queue.pop(0)
        if isinstance(cur, dict):
            if key in cur and not isinstance(cur[key], dict):
                return cur[key]
            queue.extend(v for v in cur.values() if isinstance(v, dict))
    return None


def _tolerance_checks(kind: str, robot_key: str, scalars: dict, settings) -> list[dict]:
    """Checks from tolerance fields: a settings field whose doc starts with "tolerance" is
    compared with the scalar of the same name (``value <= tolerance``); a list value gives one
    check per actuator."""
    out = []
    fields_ = dataclasses.fields(settings) if dataclasses.is_dataclass(settings) else ()
    tol_fields = {f.name: f for f in fields_
                  if str(f.metadata.get("doc", "")).lower().startswith("tolerance")}
    items = [(f.metadata["doc"].split(":", 1)[-1].strip(), name, getattr(settings, name),
              f.metadata.get("unit", "")) for name, f in tol_fields.items()]
    for name, key, tol in DEFAULT_CHECKS.get(kind, []):
        if not any(k == key for _, k, _, _ in items):
            items.append((name, key, tol, ""))
    for label, key, tol, unit in items:
        value = _find_scalar(scalars, key)
        if value is None:
            continue
        values = value if isinstance(value, list) else [value]
        for i, v in enumerate(values):
            if v is None or isinstance(v, (dict, list, str)):
                continue
            name = f"{label} (F_q{i + 1})" if isinstance(value, list) else label
            out.append({"robot": robot_key, "analysis": kind, "check": name, "key": key,
                        "value": float(v), "tolerance": float(tol),
                        "passed": bool(abs(float(v)) <= float(tol)),
                        **({"unit": unit} if unit else {})})
    return out


def verification_summary(runs: list[RobotRun], study: Study) -> dict:
    """Every verification check of every robot, pass/fail against the study's tolerances.

    A result object may list its own checks (``result.checks(settings)``); otherwise the
    tolerance fields of the settings are compared with the result's scalars.
    """
    checks = []
    for run in runs:
        for kind in ("dynamics", "pinocchio", "pybullet"):
            if kind not in run.results:
                continue
            res, settings = run.results[kind], study.settings(kind)
            own = _checks_of(kind, run.key, res, settings)
            checks.extend(own if own else
                          _tolerance_checks(kind, run.key, jsonable(res.scalars()), settings))
    return {"passed": all(c["passed"] for c in checks), "checks": checks}


def _comparison(runs: list[RobotRun], study: Study) -> dict:
    """``workbench.analysis.comparison.compare`` over the robots' results, when available."""
    try:
        mod = importlib.import_module("workbench.analysis.comparison")
        compare = mod.compare
    except (ImportError, AttributeError):
        return {}
    if not runs or not all("trajectory" in r.results and "dynamics" in r.results for r in runs):
        return {}  # the comparison is about driving forces along a common trajectory
    by_robot = {r.key: dict(r.results) for r in runs}
    robots = {r.key: r.robot for r in runs}
    sig = inspect.signature(compare)
    kwargs = {}
    if "robots" in sig.parameters:
        kwargs["robots"] = robots
    if "study" in sig.parameters:
        kwargs["study"] = study
    out = compare(by_robot, **kwargs)
    if hasattr(out, "scalars"):
        out = out.scalars()
    return jsonable(out)


# --- output directory ------------------------------------------------------------------------
def _check_out_dir(out_dir: Path) -> None:
    if out_dir.exists():
        if not out_dir.is_dir():
            raise InputError("exists and is not a directory", source=str(out_dir))
        entries = [p.name for p in out_dir.iterdir()]
        if entries and "results.json" not in entries:
            raise InputError("the output directory exists and does not hold study results "
                             "(no results.json); choose another with -o", source=str(out_dir))


def _clean_stale(out_dir: Path) -> None:
    """Remove temporary siblings left by killed runs (their process is gone)."""
    for p in out_dir.parent.glob(f".{out_dir.name}.partial-*"):
        try:
            pid = int(p.name.rsplit("-", 1)[1])
        except ValueError:
            continue
        try:
            os.kill(pid, 0)
            continue  # still running
        except ProcessLookupError:
            shutil.rmtree(p, ignore_errors=True)
        except PermissionError:
            continue


def _normalise_permissions(folder: Path) -> None:
    """Files written through mkstemp are private (0600): give them the usual umask mode."""
    umask = None
    try:  # Linux: read it without changing it (os.umask is process-wide, the GUI has threads)
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                umask = int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    if umask is None:
        umask = os.umask(0o022)
        os.umask(umask)
    for p in folder.iterdir():
        if p.is_file():
            os.chmod(p, 0o666 & ~umask)


def _replace_dir(tmp: Path, out_dir: Path) -> None:
    """Move ``tmp`` to ``out_dir``, replacing an older results folder."""
    old = None
    if out_dir.exists():
        old = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
        if old.exists():
            shutil.rmtree(old)
        os.replace(out_dir, old)
    os.replace(tmp, out_dir)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _commit_dir(tmp: Path, out_dir: Path, cancel) -> None:
    """:func:`_replace_dir` with SIGTERM and SIGINT held: a last ``cancel`` check, the swap,
    and a roll-back when a signal came during the swap, so that a cancelled run always leaves
    ``out_dir`` as it was. Past this point the run is complete."""
    import signal

    sigs = {signal.SIGTERM, signal.SIGINT}
    cancelled = lambda: (cancel is not None and cancel()) or bool(sigs & signal.sigpending())  # noqa: E731
    held = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    old = None
    try:
        if cancelled():
            raise Cancelled("study run cancelled")
        if out_dir.exists():
            old = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
            if old.exists():
                shutil.rmtree(old)
            os.replace(out_dir, old)
        os.replace(tmp, out_dir)
        if cancelled():
            os.replace(out_dir, tmp)
            if old is not None:
                os.replace(old, out_dir)
            raise Cancelled("study run cancelled")
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def save_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **{k: np.asarray(v) for k, v in sorted(arrays.items())})


def _render(results_dir: Path, formats) -> tuple[dict, list[str]]:
    try:
        from workbench.reporting import render_report  # type: ignore[attr-defined]
    except ImportError:
        try:
            from workbench.reporting.report import render_report  # type: ignore
        except ImportError as exc:
            return {}, [f"report not written: workbench.reporting.render_report is not available "
                        f"in this installation ({exc})"]
    try:
        out = render_report(results_dir, list(formats))
    except Exception as exc:  # noqa: BLE001 - the results stay valid without a report
        return {}, [f"report not written: the report renderer failed "
                    f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                    f"re-render later with `workbench report DIR`"]
    messages = list(getattr(out, "messages", []) or [])
    if isinstance(out, dict):
        paths = {k: Path(v) for k, v in out.items() if v}
    elif isinstance(out, (list, tuple)):
        paths = {Path(p).suffix.lstrip("."): Path(p) for p in out}
    else:
        paths = {f: results_dir / f"report.{f}" for f in formats
                 if (results_dir / f"report.{f}").exists()}
    return paths, messages


def _in_study(exc, study: Study, kind: str, robot_key: str) -> InputErrors:
    """An analysis' input errors re-addressed to the study file and the analysis table."""
    out = []
    for e in (exc.errors if isinstance(exc, InputErrors) else [exc]):
        key = e.key or ""
        if not key.startswith("analyses."):
            key = f"analyses.{kind}.{key}" if key else f"analyses.{kind}"
        out.append(InputError(f"{e.message} (robot {robot_key!r})", study.source, key))
    return InputErrors(out)


# --- workspace geometry ----------------------------------------------------------------------
def workspace_geometry(ws, robot, folder: Path, robot_key: str):
    """Surface mesh of a workspace result, written as ``{robot_key}-workspace.ply`` and ``.stl``.

    The vertices are refined onto the boundary with the robot's reachability predicate
    (deterministic bisection), so the mesh volume is an independent estimate to set against
    the voxel count and the refined volume of the workspace analysis.

    Parameters
    ----------
    ws : WorkspaceResult
    robot : ParallelRobot
    folder : Path
        The (temporary) results folder; the files move with it when the run completes.
    robot_key : str

    Returns
    -------
    WorkspaceGeometry
    """
    from workbench.analysis.geometry3d import export_mesh, run_geometry

    geo = run_geometry(ws, robot, out_dir=None)
    files = {}
    if not len(geo.triangles):          # empty workspace: nothing to mesh, no files
        geo.files = files
        return geo
    for key, suffix in (("mesh_ply", "ply"), ("mesh_stl", "stl")):
        path = folder / f"{robot_key}-workspace.{suffix}"
        export_mesh(path, geo.vertices, geo.triangles)
        files[key] = path.name          # relative to the results folder
    geo.files = files
    return geo


def geometry_scalars(geo) -> dict:
    """``results.json`` entry of a workspace mesh: volumes (m^3), relative differences, counts,
    file names relative to the results folder."""
    d = jsonable(geo.scalars())
    d["files"] = {k: Path(str(v)).name for k, v in (geo.files or {}).items()}
    return d


# --- the runner ------------------------------------------------------------------------------
def run_study(study: Study | str | Path, out_dir: str | Path, progress: Progress | None = None,
              cancel: Callable[[], bool] | None = None, formats=None) -> StudyResult:
    """Run every enabled analysis of a study for every robot and save the results.

    Parameters
    ----------
    study : Study or path
        A validated :class:`Study` (or a study file, loaded and validated first).
    out_dir : path
        Results folder; replaced atomically at the end (created if missing). An existing
        folder must be empty or hold earlier results.
    progress : callable(fraction, message), optional
        Called with the overall fraction done in [0, 1].
    cancel : callable() -> bool, optional
        Checked between steps and inside the analyses; True stops the run with
        :class:`~workbench.errors.Cancelled` and leaves ``out_dir`` untouched.
    formats : sequence of str, optional
        Report formats (``"html"``, ``"pdf"``); default: the study's ``[report] formats``;
        an empty sequence writes no report.

    Returns
    -------
    StudyResult

    Raises
    ------
    InputError, InputErrors
        Invalid study, or an analysis found invalid input (e.g. an unreachable trajectory).
    Cancelled
    """
    from workbench.robots import build_robot

    t_start = time.perf_counter()
    if not isinstance(study, Study):
        study = load_study(study)
    out_dir = Path(out_dir).resolve()
    formats = tuple(study.report.formats if formats is None else formats)
    for f in formats:
        if f not in ("html", "pdf"):
            raise InputError(f"unknown report format {f!r} (expected html or pdf)", "--format")
    missing = [e for e in study.robots if e.description is None]
    if missing:  # a study parsed without check_robots: validate the robots now
        from workbench.studies.study import _load_robot

        errors: list[InputError] = []
        for i, entry in enumerate(study.robots):
            if entry.description is None:
                entry.description = _load_robot(entry, f"robots[{i}]", study.base_dir,
                                                study.source, errors)
        if errors:
            raise InputErrors(errors)
    _check_out_dir(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    _clean_stale(out_dir)

    report = progress or (lambda f, m: None)
    kinds = study.enabled_kinds()
    n_steps = max(1, len(study.robots) * len(kinds)) + 1 + (1 if formats else 0)
    state = {"step": 0}

    def sub_progress(label: str):
        base = state["step"]

        def p(fraction, message=""):
            f = min(max(float(fraction), 0.0), 1.0)
            report((base + f) / n_steps, f"{label}: {message}" if message else label)
        return p

    def check_cancel():
        if cancel is not None and cancel():
            raise Cancelled("study run cancelled")

    tmp = out_dir.with_name(f".{out_dir.name}.partial-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    timings: dict[str, float] = {}
    try:
        tmp.mkdir(parents=True)
        runs: list[RobotRun] = []
        for entry in study.robots:
            robot = build_robot(entry.description)
            run = RobotRun(entry.key, robot)
            runs.append(run)
            for kind in kinds:
                check_cancel()
                label = f"{entry.key} {kind}"
                report(state["step"] / n_steps, label)
                fn = ANALYSES[kind].run_function()
                t0 = time.perf_counter()
                try:
                    run.results[kind] = _call_analysis(fn, robot, study.settings(kind),
                                                       run.results, sub_progress(label), cancel)
                except (InputError, InputErrors) as exc:
                    raise _in_study(exc, study, kind, entry.key) from None
                run.timings[kind] = time.perf_counter() - t0
                timings[f"{entry.key}/{kind}"] = run.timings[kind]
                if kind == "workspace":
                    check_cancel()
                    report((state["step"] + 1) / n_steps, f"{label}: surface mesh")
                    t0 = time.perf_counter()
                    run.geometry = workspace_geometry(run.results[kind], robot, tmp, entry.key)
                    run.timings["geometry"] = time.perf_counter() - t0
                    timings[f"{entry.key}/geometry"] = run.timings["geometry"]
                state["step"] += 1
        check_cancel()
        report(state["step"] / n_steps, "comparison and verification summary")
        t0 = time.perf_counter()
        comparison = _comparison(runs, study)
        verification = verification_summary(runs, study)
        prov = provenance(study)
        arrays: dict[str, np.ndarray] = {}
        robots_json = []
        for run in runs:
            analyses = {}
            for kind, res in run.results.items():
                analyses[kind] = jsonable(res.scalars())
                for name, a in res.arrays().items():
                    arrays[f"{run.key}/{kind}/{name}"] = np.asarray(a)
                if kind == "workspace" and run.geometry is not None:
                    # the mesh itself is in the PLY/STL files; the scalars hold the cross-check
                    analyses["geometry"] = geometry_scalars(run.geometry)
            d = run.robot.description
            robots_json.append({"key": run.key, "name": d.name, "kind": d.kind,
                                "source": d.source, "description": jsonable(d.to_dict()),
                                "analyses": analyses,
                                "timings": {k: round(v, 6) for k, v in run.timings.items()}})
        doc = {"schema_version": RESULTS_SCHEMA_VERSION,
               "study_schema_version": STUDY_SCHEMA_VERSION,
               "study": jsonable(study.to_dict()),
               "provenance": prov,
               "robots": robots_json,
               "comparison": comparison,
               "verification": verification,
               "timings": {k: round(v, 6) for k, v in timings.items()}}
        save_arrays(tmp / "arrays.npz", arrays)
        (tmp / "results.json").write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n",
                                          encoding="utf-8")
        timings["save"] = time.perf_counter() - t0
        state["step"] += 1
        reports, messages = {}, []
        if formats:
            check_cancel()
            report(state["step"] / n_steps, f"report ({', '.join(formats)})")
            t0 = time.perf_counter()
            reports, messages = _render(tmp, formats)
            timings["report"] = time.perf_counter() - t0
        _normalise_permissions(tmp)
        _commit_dir(tmp, out_dir, cancel)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    reports = {k: out_dir / Path(v).name for k, v in reports.items()}
    timings["total"] = time.perf_counter() - t_start
    report(1.0, "done")
    return StudyResult(study=study, out_dir=out_dir, robots=runs, comparison=comparison,
                       verification=verification, provenance=prov, reports=reports,
                       messages=messages, timings=timings)


def load_arrays(results_dir: str | Path) -> dict[str, np.ndarray]:
    """Every array of a results folder, by ``robot/analysis/name``."""
    with np.load(Path(results_dir) / "arrays.npz", allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


__all__ = ["run_study", "StudyResult", "RobotRun", "provenance", "verification_summary",
           "load_arrays", "jsonable", "RESULTS_SCHEMA_VERSION"]
