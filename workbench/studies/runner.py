"""Run a study: every enabled analysis for every robot, comparison, verification, saved results.

:func:`run_study` is the one entry point used by the GUI, the CLI and the tests. Each analysis
is called through its protocol (:class:`workbench.analysis.contract.Analysis`): with its
settings and exactly the results it declares it needs. Its declarations (scalars, arrays,
checks) go into results.json beside the values; a declared check whose value is missing fails.
Results go to ``out_dir``::

    results.json   layout in workbench.studies.results (StudyResult.load reads it)
    arrays.npz     "{robot_key}/{analysis}/{array_name}" -> array
    {robot_key}-workspace.ply, .stl
                   surface mesh of each workspace (marching tetrahedra, vertices refined onto
                   the boundary); its volume against the voxel count and the refined volume is
                   ``robots[i].analyses.geometry`` in results.json
    report.html    (and report.pdf) as asked

The directory is built in a temporary sibling folder and renamed into place at the very end, so
a run that fails, is cancelled or is killed leaves ``out_dir`` exactly as it was; the report is
rendered into ``out_dir`` once the results are in place.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import importlib.metadata
import json
import math
import platform
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from workbench import fileio
from workbench.analysis import contract
from workbench.errors import Cancelled, InputError, InputErrors
from workbench.studies.migrations import STUDY_SCHEMA_VERSION
from workbench.studies.registry import ANALYSES
from workbench.studies.results import RESULTS_SCHEMA_VERSION, StudyResult
from workbench.studies.study import Study, load_study

#: Packages whose versions go into the provenance.
PROVENANCE_PACKAGES = ("numpy", "scipy", "pin", "pybullet", "PySide6", "pyqtgraph", "open3d",
                       "jinja2", "pillow", "contourpy")

Progress = Callable[[float, str], None]


@dataclasses.dataclass
class RobotRun:
    """The live results of one robot: the robot model, one result object per analysis kind and
    its declarations."""

    key: str
    name: str
    robot: Any
    results: dict[str, Any] = dataclasses.field(default_factory=dict)
    declared: dict[str, contract.Declared] = dataclasses.field(default_factory=dict)
    timings: dict[str, float] = dataclasses.field(default_factory=dict)
    #: :class:`workbench.analysis.geometry3d.WorkspaceGeometry` (mesh, volume cross-check)
    #: when the workspace analysis ran; its files sit in the results folder.
    geometry: Any = None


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
    from workbench.bundled import source_checkout

    root = source_checkout()
    if root is None or not (root / ".git").exists():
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


# --- declarations, checks, comparison ----------------------------------------------------------
def declared_values(declared: contract.Declared, scalars: dict) -> dict:
    """``{key: value}`` of every declared scalar found in ``result.scalars()``."""
    return {d.key: contract.scalar_value(d, scalars) for d in declared.scalars}


def declared_json(declared: contract.Declared, scalars: dict, arrays: dict) -> dict:
    """``robots[i].declared[kind]`` of results.json: declarations with values and shapes."""
    values = declared_values(declared, scalars)
    out = contract.to_json(declared)
    sc = {}
    for d in out["scalars"]:
        key = d.pop("key")
        sc[key] = {"value": jsonable(values[key]), **d}
    ar = {}
    for d in out["arrays"]:
        name = d.pop("name")
        if name in arrays:
            ar[name] = dict(d, shape=[int(x) for x in np.shape(arrays[name])])
    return {"scalars": sc, "arrays": ar}


def verification_summary(runs: list[RobotRun]) -> dict:
    """Every declared check of every robot and analysis, with pass/fail.

    A check whose scalar has no value fails (``reason`` says so)."""
    checks = []
    for run in runs:
        for kind, decl in run.declared.items():
            values = declared_values(decl, jsonable(run.results[kind].scalars()))
            for c in contract.evaluate_checks(decl, values):
                checks.append({"robot": run.key, "analysis": kind, **jsonable(c)})
    return {"passed": all(c["passed"] is not False for c in checks), "checks": checks}


def _comparison(runs: list[RobotRun]) -> dict:
    """:func:`workbench.analysis.comparison.compare` over the robots along the common
    trajectory; {} unless every robot has a trajectory and a dynamics result."""
    from workbench.analysis.comparison import compare

    if not runs or not all("trajectory" in r.results and "dynamics" in r.results for r in runs):
        return {}
    return jsonable(compare({r.key: r.results for r in runs},
                            robots={r.key: r.robot for r in runs},
                            names={r.key: r.name for r in runs}))


# --- output directory ------------------------------------------------------------------------
def _check_out_dir(out_dir: Path) -> None:
    if out_dir.exists():
        if not out_dir.is_dir():
            raise InputError("exists and is not a directory", source=str(out_dir))
        entries = [p.name for p in out_dir.iterdir()]
        if entries and "results.json" not in entries:
            raise InputError("the output directory exists and does not hold study results "
                             "(no results.json); choose another with -o", source=str(out_dir))


def save_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``arrays.npz`` as ``numpy.savez_compressed`` writes it (one ``NAME.npy`` member per
    array, deflated; ``numpy.load`` reads it), at deflate level 1: the paper's 26 MB of arrays
    in 0.28 s instead of 0.43 s, for a file 2 % larger (10.3 MB instead of 10.0)."""
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, a in sorted(arrays.items()):
            with zf.open(name + ".npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asarray(a), allow_pickle=False)


class ArraysWriter:
    """``arrays.npz`` written by a forked child while this process draws the report (deflating
    26 MB takes 0.3 s of a core; the report's own work runs meanwhile); written here, at
    :meth:`finish`, when ``fork`` is false or this process may not fork (see
    :mod:`workbench.forking`).

    :meth:`finish` waits for the file and raises :class:`OSError` with the child's one-line
    reason when it could not be written; :meth:`abort` ends the child (a cancel, an error)."""

    def __init__(self, path: Path, arrays: dict[str, np.ndarray], fork: bool = True):
        import os

        from workbench import forking

        self.path, self.arrays = path, arrays
        self.pid = None
        if not fork or forking.cores() < 2 or not forking.can_fork():
            return
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:                                    # the child: write, say why not, exit
            code = 0
            try:
                import gc

                gc.disable()            # short-lived: no collection copies the parent's pages
                os.close(r)
                forking.worker_init()
                t0 = time.perf_counter()
                save_arrays(path, arrays)
                said = repr(time.perf_counter() - t0)  # the seconds it took
            except BaseException as exc:               # noqa: BLE001 - reported to the parent
                code = 1
                said = f"{type(exc).__name__}: {exc}"
            try:
                os.write(w, said.encode("utf-8", "replace")[:2000])
            except OSError:
                pass
            os._exit(code)                              # no atexit handlers, no stdio flush
        os.close(w)
        self.pid, self._fd = pid, r

    def finish(self) -> float:
        """Wait for the file; returns the seconds its writing took."""
        import os

        if self.pid is None:
            t0 = time.perf_counter()
            save_arrays(self.path, self.arrays)
            return time.perf_counter() - t0
        chunks = []
        while True:
            b = os.read(self._fd, 4096)
            if not b:
                break
            chunks.append(b)
        os.close(self._fd)
        _, status = os.waitpid(self.pid, 0)
        self.pid = None
        said = b"".join(chunks).decode("utf-8", "replace")
        if status != 0:
            raise OSError(f"{self.path.name} not written: {said or f'wait status {status}'}")
        return float(said)

    def abort(self) -> None:
        """End the child, if it still runs (no-op otherwise)."""
        import os
        import signal

        if self.pid is None:
            return
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(self.pid, 0)
        os.close(self._fd)
        self.pid = None


def start_pdf_engine(formats):
    """The PDF child, started now so that Qt and Chromium are up when the report is written;
    None when no PDF is asked for or the engine is missing (the report then says why)."""
    if "pdf" not in formats:
        return None
    from workbench.reporting.pdf import PdfEngine, PdfUnavailable

    try:
        return PdfEngine.start()
    except (PdfUnavailable, OSError):
        return None


def _preload_report(interactive: bool = False) -> None:
    from workbench.reporting.report import preload

    preload(interactive=interactive)


def _render(result: StudyResult, formats, pdf_engine=None,
            while_printing=None, interactive: bool = False) -> tuple[dict, list[str]]:
    from workbench.reporting.report import render_report

    out = render_report(result, list(formats), pdf_engine=pdf_engine,
                        while_printing=while_printing, interactive=interactive)
    result.timings.update({f"report/{k}": v for k, v in out.timings.items()})
    return dict(out), list(out.messages)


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
        # the numpy writers: the same binary PLY / STL that open3d reads back (tested), without
        # importing open3d, which costs 0.6-0.8 s in each robot's process
        export_mesh(path, geo.vertices, geo.triangles, use_open3d=False)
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
def _run_robot(study: Study, entry, kinds, tmp: Path, check_cancel, step0: int, report,
               n_steps: int, cancel=None) -> RobotRun:
    """Every enabled analysis of one robot of the study, in order (the workspace's surface
    mesh is written into ``tmp``)."""
    from workbench.robots import build_robot

    robot = build_robot(entry.description)
    run = RobotRun(entry.key, entry.description.name, robot)
    for i, kind in enumerate(kinds):
        check_cancel()
        label = f"{entry.key} {kind}"
        report((step0 + i) / n_steps, label)
        ak = ANALYSES[kind].protocol()
        settings = study.settings(kind)
        inputs = {k: run.results[k] for k in ak.needs}
        t0 = time.perf_counter()
        try:
            res = ak.run(robot, settings, inputs,
                         _progress(report, label, step0 + i, n_steps), cancel)
        except (InputError, InputErrors) as exc:
            raise _in_study(exc, study, kind, entry.key) from None
        run.results[kind] = res
        # the units of per-actuator quantities follow this robot's actuators (N or N*m, ...)
        run.declared[kind] = contract.resolve_units(ak.declare(res, settings),
                                                    robot.actuator_kinds)
        contract.check_arrays(kind, run.declared[kind], res.arrays())
        run.timings[kind] = time.perf_counter() - t0
        if kind == "workspace":
            check_cancel()
            report((step0 + i + 1) / n_steps, f"{label}: surface mesh")
            t0 = time.perf_counter()
            run.geometry = workspace_geometry(res, robot, tmp, entry.key)
            run.timings["geometry"] = time.perf_counter() - t0
    return run


def study_workers(n_robots: int) -> int:
    """Processes that run a study's robots side by side: ``WORKBENCH_STUDY_WORKERS`` when set
    (1: one after the other, in this process), else one per core, at most one per robot."""
    from workbench import forking

    return forking.workers(n_robots, "WORKBENCH_STUDY_WORKERS")


_ROBOT_JOB: tuple | None = None


def _forked_robot(index: int):
    """In a forked child: run robot ``index``; progress goes to the parent through a queue."""
    study, kinds, tmp, queue, n_steps = _ROBOT_JOB
    entry = study.robots[index]
    step0 = index * len(kinds)

    def report(fraction, message):
        queue.put((index, fraction, message))

    return _run_robot(study, entry, kinds, tmp, lambda: None, step0, report, n_steps)


def import_ahead(kinds) -> None:
    """Import what the analyses ``kinds`` import when they run (their ``imports``): before the
    robots' processes fork, so that scipy's modules, Pinocchio and PyBullet are imported once
    and shared, not once per robot (about 1 s each) and once more here for the summary."""
    import importlib

    for kind in kinds:
        for module in ANALYSES[kind].protocol().imports:
            importlib.import_module(module)


def _run_robots(study: Study, kinds, tmp: Path, check_cancel, state, report, n_steps: int,
                cancel, idle=None) -> list[RobotRun]:
    """Every robot's analyses: side by side in forked child processes when there are several
    robots and cores (:func:`study_workers`), else one after the other here. The results are
    the same either way (each robot's analyses only read that robot and the study); a child's
    error is raised here, and a cancel ends the children."""
    global _ROBOT_JOB
    from workbench import forking

    n = len(study.robots)
    if study_workers(n) < 2 or not forking.can_fork():
        runs = []
        for entry in study.robots:
            runs.append(_run_robot(study, entry, kinds, tmp, check_cancel, state["step"],
                                   report, n_steps, cancel))
            state["step"] += len(kinds)
        return runs
    import multiprocessing

    import_ahead(kinds)
    ctx = multiprocessing.get_context("fork")
    queue = ctx.SimpleQueue()
    _ROBOT_JOB = (study, kinds, tmp, queue, n_steps)
    done = [0.0] * n

    def drain():
        while not queue.empty():
            i, fraction, message = queue.get()
            done[i] = max(done[i], fraction - i * len(kinds) / n_steps)
            report(sum(done), message)

    with forking.shared_heap():
        pool = ctx.Pool(study_workers(n), initializer=forking.worker_init)
    try:
        jobs = [pool.apply_async(_forked_robot, (i,)) for i in range(n)]
        if idle is not None:
            idle()                             # this process waits anyway
        while True:
            drain()
            pending = [j for j in jobs if not j.ready()]
            if not pending:
                break
            check_cancel()
            pending[0].wait(0.02)
        drain()
        runs = [j.get() for j in jobs]         # re-raises a robot's error here
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
        _ROBOT_JOB = None
    state["step"] += n * len(kinds)
    return runs


def _progress(report, label, base, n_steps):
    def p(fraction, message=""):
        f = min(max(float(fraction), 0.0), 1.0)
        report((base + f) / n_steps, f"{label}: {message}" if message else label)
    return p


def run_study(study: Study | str | Path, out_dir: str | Path, progress: Progress | None = None,
              cancel: Callable[[], bool] | None = None, formats=None,
              pdf_engine=None, interactive: bool | None = None) -> StudyResult:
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
    pdf_engine : workbench.reporting.pdf.PdfEngine, optional
        A PDF child the caller started ahead of time (the CLI starts it before it reads the
        study); used up, or closed when no PDF is written. Default: started here.
    interactive : bool, optional
        The HTML report embeds the interactive figures; default: the study's ``[report]
        interactive`` (true unless the study says otherwise). The PDF prints the static ones.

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
    interactive = bool(study.report.interactive if interactive is None else interactive)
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
        if not errors:
            from workbench.studies import mass_matching

            errors = mass_matching.apply(study.robots, study.mass_matching, study.source)
        if errors:
            raise InputErrors(errors)
    _check_out_dir(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    fileio.remove_stale(out_dir)

    report = progress or (lambda f, m: None)
    kinds = study.enabled_kinds()
    n_steps = max(1, len(study.robots) * len(kinds)) + 1 + (1 if formats else 0)
    state = {"step": 0}

    def check_cancel():
        if cancel is not None and cancel():
            raise Cancelled("study run cancelled")

    tmp = fileio.partial_folder(out_dir)
    if tmp.exists():
        shutil.rmtree(tmp)
    timings: dict[str, float] = {}
    writer = None
    if pdf_engine is not None and "pdf" not in formats:
        pdf_engine.close()
        pdf_engine = None
    try:
        tmp.mkdir(parents=True)
        if pdf_engine is None:
            pdf_engine = start_pdf_engine(formats)
        t0 = time.perf_counter()
        timings["setup"] = t0 - t_start
        runs = _run_robots(study, kinds, tmp, check_cancel, state, report, n_steps, cancel,
                           idle=(lambda: _preload_report(interactive)) if formats else None)
        timings["robots"] = time.perf_counter() - t0
        for run in runs:
            for k, v in run.timings.items():
                timings[f"{run.key}/{k}"] = v
        check_cancel()
        report(state["step"] / n_steps, "comparison and verification summary")
        t0 = time.perf_counter()
        comparison = _comparison(runs)
        verification = verification_summary(runs)
        prov = provenance(study)
        arrays: dict[str, np.ndarray] = {}
        robots_json = []
        for run in runs:
            analyses, declared = {}, {}
            for kind, res in run.results.items():
                analyses[kind] = jsonable(res.scalars())
                res_arrays = {n: np.asarray(a) for n, a in res.arrays().items()}
                declared[kind] = declared_json(run.declared[kind], analyses[kind], res_arrays)
                for name, a in res_arrays.items():
                    arrays[f"{run.key}/{kind}/{name}"] = a
                if kind == "workspace" and run.geometry is not None:
                    # the mesh itself is in the PLY/STL files; the scalars hold the cross-check
                    analyses["geometry"] = geometry_scalars(run.geometry)
                    from workbench.analysis.geometry3d import declare_geometry

                    declared["geometry"] = declared_json(declare_geometry(run.geometry),
                                                         analyses["geometry"], {})
            d = run.robot.description
            robots_json.append({"key": run.key, "name": run.name, "kind": d.kind,
                                "source": d.source, "description": jsonable(d.to_dict()),
                                "analyses": analyses, "declared": declared,
                                "timings": {k: round(v, 6) for k, v in run.timings.items()},
                                **({"mass_matching": jsonable(d.mass_matching)}
                                   if d.mass_matching is not None else {})})
        doc = {"schema_version": RESULTS_SCHEMA_VERSION,
               "study_schema_version": STUDY_SCHEMA_VERSION,
               "study": jsonable(study.to_dict()),
               "provenance": prov,
               "robots": robots_json,
               "comparison": comparison,
               "verification": verification,
               "timings": {k: round(v, 6) for k, v in timings.items()}}
        text = json.dumps(doc, indent=1, allow_nan=False, ensure_ascii=False) + "\n"
        (tmp / "results.json").write_text(text, encoding="utf-8")
        # the report is drawn from these results in memory (the document as it reads back).
        # The arrays: for an HTML report alone, deflated by a child while it is drawn (a child
        # process, unlike a thread, leaves this process safe to fork the figure pool); with a
        # PDF, here while the PDF child prints (a third process slowed the print by 0.1-0.4 s);
        # without a report (a sweep's kept variants), here: nothing to overlap
        result = StudyResult.from_document(tmp, json.loads(text), arrays)
        timings["summary"] = time.perf_counter() - t0
        writer = ArraysWriter(tmp / "arrays.npz", arrays,
                              fork=bool(formats) and "pdf" not in formats)
        saved = []

        def save():
            if not saved:
                saved.append(writer.finish())

        state["step"] += 1
        reports, messages = {}, []
        if formats:
            # inside the temporary folder, so that a signal during the report still leaves
            # the results folder as it was; a report that fails does not lose the results
            check_cancel()
            report(state["step"] / n_steps, f"report ({', '.join(formats)})")
            t0 = time.perf_counter()
            try:
                reports, messages = _render(result, formats, pdf_engine, save,
                                            interactive=interactive)
            except (Cancelled, KeyboardInterrupt, MemoryError):
                raise
            except Exception as exc:          # noqa: BLE001 - said, and the results are kept
                messages = [f"report not written ({type(exc).__name__}: {exc}); the results "
                            f"are saved: `workbench report {out_dir}` renders it again"]
            timings["report"] = time.perf_counter() - t0
        save()
        timings["save"] = saved[0]
        fileio.normalise_permissions(tmp)
        fileio.commit_folder(tmp, out_dir, cancel)
    except BaseException:
        if writer is not None:
            writer.abort()
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        if pdf_engine is not None:
            pdf_engine.close()
    timings["total"] = time.perf_counter() - t_start
    report(1.0, "done")
    out = result
    out.folder = out_dir
    out.reports = {k: out_dir / Path(v).name for k, v in reports.items()}
    out.messages = messages
    out.runs = runs
    out.timings = dict(out.timings, **{k: v for k, v in timings.items() if k not in out.timings})
    return out


def load_arrays(results_dir: str | Path) -> dict[str, np.ndarray]:
    """Every array of a results folder, by ``robot/analysis/name``."""
    with np.load(Path(results_dir) / "arrays.npz", allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


__all__ = ["run_study", "StudyResult", "RobotRun", "provenance", "verification_summary",
           "load_arrays", "jsonable", "RESULTS_SCHEMA_VERSION"]
