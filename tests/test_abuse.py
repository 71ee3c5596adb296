"""Hostile and careless input: bounded, honest, nothing lost, nothing deleted.

Every child process runs under a 4 GB address-space limit (``RLIMIT_AS``) and a timeout, as a
hostile user's probe would: malformed robot and study files (``tests/data/make_malformed.py``)
and abusive settings must end with exit code 2, one line per problem, no traceback, nothing
written; SIGTERM / SIGINT at random moments end a run with exit 3 and the results folder
byte-identical; a SIGKILL during the PDF step leaves no process behind; an output folder with
the user's files is refused.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
sys.path.insert(0, str(DATA))
import make_malformed  # noqa: E402

MEMORY_LIMIT = 4 << 30
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "default"}


def _limits():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def workbench(args, cwd, timeout=120, preexec=_limits, **kw):
    """``python -m workbench ARGS`` under the memory limit and a timeout: (rc, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-m", "workbench", *map(str, args)], cwd=cwd, env=ENV,
                       capture_output=True, text=True, timeout=timeout, preexec_fn=preexec, **kw)
    return p.returncode, p.stdout, p.stderr


def tree_digest(folder: Path) -> dict:
    """Every entry of a folder (recursively) -> sha256 of its bytes ("dir" for folders)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


# --- the corpus ----------------------------------------------------------------------------------
def test_corpus_files_are_current():
    """The committed corpus is what the generator writes (at least 60 files)."""
    robots, studies = make_malformed.robot_cases(), make_malformed.study_cases()
    assert len(robots) + len(studies) >= 60
    for folder, cases in (("malformed_robots", robots), ("malformed_limits", studies)):
        names = {p.stem for p in (DATA / folder).glob("*.toml")}
        assert names == set(cases), folder
        for name, (data, _) in cases.items():
            assert (DATA / folder / f"{name}.toml").read_bytes() == data, name


def _check_attributed(stderr: str, expected: dict[str, list[str]]):
    """Each stderr line starts with one of the files (or is a cap line); each file has its
    lines, every expected text among them, at most 50 problems plus the cap line."""
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert "Traceback" not in stderr
    by_file = {f: [] for f in expected}
    last = None
    for ln in lines:
        if ln.startswith("... and ") and ln.endswith(" more problems"):
            assert last is not None
            by_file[last].append(ln)
            continue
        owner = [f for f in expected if ln.startswith(f + ": ")]
        assert len(owner) == 1, f"line not attributable to one file: {ln[:200]}"
        last = owner[0]
        by_file[last].append(ln)
    for f, texts in expected.items():
        got = by_file[f]
        assert got, f"no message for {f}"
        assert len(got) <= 51, f
        assert all(len(ln) < 2100 for ln in got), f
        for t in texts:
            assert any(t in ln for ln in got), f"{f}: {t!r} not in {[g[:200] for g in got]}"


def _validate_refuses_all(files, expected, tmp_path):
    """``workbench validate`` of the files in three children at once: exit 2, nothing on
    stdout, every expected text attributed to its file, nothing written anywhere."""
    work = tmp_path / "cwd"
    work.mkdir()
    before = tree_digest(DATA)
    with ThreadPoolExecutor(3) as ex:
        results = list(ex.map(lambda g: workbench(["validate", *g], work),
                              [files[i::3] for i in range(3)]))
    for rc, out, err in results:
        assert rc == 2, err[-2000:]
        assert out == ""
    _check_attributed("\n".join(r[2] for r in results), expected)
    assert list(work.iterdir()) == []
    assert tree_digest(DATA) == before


def test_malformed_robot_files(tmp_path):
    """Every malformed robot file, through a study that names it, in three children at once."""
    cases = make_malformed.robot_cases()
    studies, expected = [], {}
    for name, (_, texts) in sorted(cases.items()):
        robot = DATA / "malformed_robots" / f"{name}.toml"
        s = tmp_path / f"{name}.toml"
        s.write_text(f'schema_version = 1\n[[robots]]\nkey = "r"\nrobot = "{robot}"\n')
        studies.append(s)
        expected[str(robot)] = texts
    _validate_refuses_all(studies, expected, tmp_path)


def test_abusive_settings_table(tmp_path):
    """The table of abusive study settings (tests/data/malformed_limits): each refused before
    any allocation, with the estimate, the limit and how to raise it; in three children."""
    cases = make_malformed.study_cases()
    files = [DATA / "malformed_limits" / f"{n}.toml" for n in sorted(cases)]
    expected = {str(f): cases[f.stem][1] for f in files}
    t0 = time.perf_counter()
    _validate_refuses_all(files, expected, tmp_path)
    assert time.perf_counter() - t0 < 90


def test_abusive_runs_write_nothing(tmp_path):
    """`workbench run` on abusive settings: exit 2 before anything is computed or written."""
    names = ["samples_1e9", "workspace_step_1e-6", "pybullet_image_100000",
             "pinocchio_max_iter_1e9", "maps_grid_max", "nested_arrays_20000"]
    work = tmp_path / "cwd"
    work.mkdir()

    def one(name):
        return workbench(["run", DATA / "malformed_limits" / f"{name}.toml", "-o", work / name,
                          "-q"], work, timeout=120)
    with ThreadPoolExecutor(3) as ex:
        results = list(ex.map(one, names))
    for name, (rc, out, err) in zip(names, results):
        assert rc == 2, (name, err[-1000:])
        assert "Traceback" not in err and out == ""
        assert all(ln.startswith(str(DATA)) for ln in err.splitlines()), err
    assert list(work.iterdir()) == []


def test_big_file_and_50mb_string_refused(tmp_path):
    """A 50 MB string value is refused by size, with a one-line message of bounded length."""
    p = tmp_path / "big.toml"
    p.write_bytes(b'schema_version = 1\nname = "' + b"x" * (50 << 20) + b'"\n')
    rc, out, err = workbench(["validate", p], tmp_path, timeout=60)
    assert rc == 2
    assert err.strip() == f"big.toml: file too large: {p.stat().st_size} bytes (at most " \
                          "1048576 bytes for a robot or study file)"
    (tmp_path / "d.toml").mkdir()
    rc, out, err = workbench(["validate", "d.toml"], tmp_path, timeout=60)
    assert rc == 2 and err.strip() == "d.toml: is a folder, expected a study file"


# --- budget -------------------------------------------------------------------------------------
def test_limit_is_named_and_can_be_raised(tmp_path):
    """The memory message names the estimate and limit; --max-memory raises it, study key too."""
    from workbench.studies.budget import human_bytes
    from workbench.studies.study import load_study

    s = tmp_path / "s.toml"
    s.write_text('schema_version = 1\n[[robots]]\nkey = "og"\nrobot = "orthoglide"\n'
                 '[analyses.trajectory]\nsamples = 200001\n')
    rc, out, err = workbench(["validate", s, "--max-memory", "100MB"], tmp_path)
    assert rc == 2
    assert "more than the limit of 100 MB (set by --max-memory)" in err
    rc, out, err = workbench(["validate", s, "--max-memory", "8GB"], tmp_path)
    assert rc == 0, err
    st = load_study(s, max_memory=8e9)
    assert st.limits.max_memory is None
    s.write_text(s.read_text() + "[limits]\nmax_memory = 1e8\n")
    with pytest.raises(Exception, match="set by limits.max_memory"):
        load_study(s)
    assert load_study(s, max_memory=8e9).limits.max_memory == 1e8   # the option wins
    assert human_bytes(1.5e9) == "1.5 GB"


def test_estimate_bounds_measured_memory(tmp_path):
    """The workspace and trajectory estimates are upper bounds of the peak resident memory a
    fresh process adds, and within a factor 6 of it. Measured as the peak resident size of
    the run (``VmHWM``, reset just before it through ``/proc/self/clear_refs``) above the
    resident size before it: ``ru_maxrss`` keeps the peak of the warm-up, so a run that fits
    in memory the warm-up freed would measure as zero."""
    code = (
        "import sys\n"
        "from workbench.robots import load_robot\n"
        "from workbench.analysis import trajectory, workspace, dynamics\n"
        "r = load_robot('orthoglide')\n"
        "kind = sys.argv[1]\n"
        "box = workspace.default_box(r)\n"
        "from workbench import kernels\n"
        "kernels.compile_all(r)   # the JIT's own memory is a fixed cost, not the analysis'\n"
        "workspace.run_workspace(r, workspace.WorkspaceSettings(step=0.05))\n"
        "def status(key):\n"
        "    for line in open('/proc/self/status'):\n"
        "        if line.startswith(key):\n"
        "            return int(line.split()[1]) * 1024\n"
        "import gc; gc.collect()\n"
        "with open('/proc/self/clear_refs', 'w') as fh:\n"
        "    fh.write('5')   # resets VmHWM to the current resident size\n"
        "base = status('VmRSS:')\n"
        "if kind == 'workspace':\n"
        "    workspace.run_workspace(r, workspace.WorkspaceSettings(step=0.003))\n"
        "else:\n"
        "    tr = trajectory.run_trajectory(r, trajectory.TrajectorySettings(samples=300001))\n"
        "    dynamics.run_dynamics(r, tr)\n"
        "print(status('VmHWM:') - base)\n")
    from workbench.robots import load_robot
    from workbench.studies import budget
    from workbench.studies.study import default_study

    r = load_robot("orthoglide")
    st = default_study(["orthoglide"], enabled=("workspace",))
    st = st.replace_settings("workspace", step=0.003)
    ws = budget.estimate(st.analyses, [("og", r)])
    st = default_study(["orthoglide"], enabled=("trajectory", "dynamics"))
    st = st.replace_settings("trajectory", samples=300001)
    tr = budget.estimate(st.analyses, [("og", r)])

    def measure(kind):
        p = subprocess.run([sys.executable, "-c", code, kind], env=ENV, capture_output=True,
                           text=True, timeout=300, preexec_fn=_limits)
        assert p.returncode == 0, p.stderr
        return float(p.stdout.strip().splitlines()[-1])
    with ThreadPoolExecutor(2) as ex:
        m_ws, m_tr = ex.map(measure, ["workspace", "trajectory"])
    est_ws = budget.totals(ws)[0] - budget.BASE_MEMORY
    est_tr = budget.totals(tr)[0] - budget.BASE_MEMORY
    assert m_ws <= est_ws <= 6 * m_ws, (m_ws, est_ws)
    assert m_tr <= est_tr <= 6 * m_tr, (m_tr, est_tr)
    print(f"measured {m_ws / 1e6:.0f} / {m_tr / 1e6:.0f} MB, estimated {est_ws / 1e6:.0f} / {est_tr / 1e6:.0f} MB")


def test_every_analysis_declares_its_cost_and_the_budget_knows_none():
    """Each analysis says what it costs (its ``cost``); the budget only asks: no analysis kind,
    setting name or analysis module appears in workbench/studies/budget.py."""
    import ast
    import dataclasses

    from workbench.studies.registry import ANALYSES

    for kind, ak in ANALYSES.items():
        assert callable(ak.protocol().cost), kind
    src = (ROOT / "workbench" / "studies" / "budget.py").read_text()
    tree = ast.parse(src)
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
               and isinstance(n.value, str)}
    fields = {f.name for ak in ANALYSES.values() for f in dataclasses.fields(ak.settings_class())}
    assert strings & (set(ANALYSES) | fields) == set()
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not any(m.startswith(("workbench.analysis", "workbench.verify", "workbench.design"))
                   for m in imported if m), imported


def test_the_estimate_is_the_sum_of_the_declared_costs():
    """budget.estimate places each analysis' declared costs, robot by robot, in study order;
    a disabled analysis costs nothing, and an analysis that needs the trajectory gets its
    settings (a longer trajectory: more dynamics samples)."""
    import dataclasses

    from workbench.robots import load_robot
    from workbench.studies import budget
    from workbench.studies.registry import ANALYSES
    from workbench.studies.study import default_study

    robots = [("og", load_robot("orthoglide")), ("pr", load_robot("1prrr-2prpar"))]
    st = default_study(["orthoglide"])
    items = budget.estimate(st.analyses, robots)
    want = []
    on = {k: a.settings for k, a in st.analyses.items() if a.enabled}
    for rkey, robot in robots:
        for kind, s in on.items():
            a = ANALYSES[kind].protocol()
            want += [(kind, rkey, c.key, c.count, c.kept, c.peak, c.seconds)
                     for c in a.cost(robot, s, {k: on[k] for k in a.needs})]
    assert [(i.kind, i.robot, i.key, i.count, i.kept, i.peak, i.seconds) for i in items] == want
    assert {i.kind for i in items} == set(on)
    off = {k: dataclasses.replace(v, enabled=(k != "maps")) for k, v in st.analyses.items()}
    assert {i.kind for i in budget.estimate(off, robots)} == set(on) - {"maps"}
    longer = st.replace_settings("trajectory", duration=1.2)
    n = [i.count for i in budget.estimate(st.analyses, robots[:1]) if i.kind == "dynamics"]
    n2 = [i.count for i in budget.estimate(longer.analyses, robots[:1]) if i.kind == "dynamics"]
    assert n == [601.0] and n2 == [1201.0]


def test_documented_maxima_pass_the_budget():
    """Every setting at its documented maximum (the others at their defaults) is within the
    budget of a 16 GB machine (3/4 of it) and the default 4 h: the documented bounds can run."""
    import dataclasses

    from workbench.robots import load_robot
    from workbench.studies import budget
    from workbench.settings import field_specs
    from workbench.studies.study import default_study

    robots = [("og", load_robot("orthoglide")), ("pr", load_robot("1prrr-2prpar"))]
    base = default_study(["orthoglide"])
    checked = []
    for kind, a in base.analyses.items():
        for f, spec in field_specs(type(a.settings)):
            if "max" in f.metadata and spec.kind == "int":
                st = base.replace_settings(kind, **{f.name: f.metadata["max"]})
                only = {k: dataclasses.replace(v, enabled=(k == kind or k in ("trajectory",
                        "dynamics"))) for k, v in st.analyses.items()}
                errs = budget.check(only, robots, "s", max_memory=0.75 * 16e9)
                assert errs == [], (kind, f.name, errs[0].one_line())
                checked.append(f"{kind}.{f.name}")
    assert {"maps.resolution", "maps.grid_resolution"} <= set(checked)


def test_memory_error_is_exit_2_not_1(tmp_path):
    """A MemoryError the estimate did not foresee: one line, exit 2 (never 1, never swallowed)."""
    s = tmp_path / "s.toml"
    s.write_text('schema_version = 1\n[[robots]]\nkey = "og"\nrobot = "orthoglide"\n'
                 '[analyses.trajectory]\nsamples = 3000001\n[analyses.dynamics]\n')

    def tight():
        resource.setrlimit(resource.RLIMIT_AS, (1500 << 20, 1500 << 20))
    rc, out, err = workbench(["run", s, "-o", tmp_path / "out", "--max-memory", "64GB", "-q",
                              "--format", "none"], tmp_path, preexec=tight, timeout=300)
    assert rc == 2, err[-2000:]
    assert "Traceback" not in err
    assert "ran out of memory" in err
    assert not (tmp_path / "out").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["s.toml"]


def test_a_solver_that_does_not_converge_is_exit_2(tmp_path):
    """Pinocchio's proximal solver given a regularisation it cannot converge from in its
    iterations (mu = 10, 20 iterations): one line naming the file and the settings to change,
    exit 2 (a settings error, not a failed verification: exit 1), nothing written. With the
    default settings the same run passes and reports a constraint violation ~1e-13 m/s^2."""
    base = ('schema_version = 1\n[[robots]]\nkey = "og"\nrobot = "orthoglide"\n'
            '[analyses.trajectory]\nsamples = 41\n[analyses.dynamics]\n'
            '[analyses.workspace]\nenabled = false\n[analyses.maps]\nenabled = false\n'
            '[analyses.pybullet]\nenabled = false\n[analyses.pinocchio]\n')
    s = tmp_path / "s.toml"
    s.write_text(base + "mu = 10.0\n")
    rc, out, err = workbench(["run", s, "-o", tmp_path / "out", "-q", "--format", "none"],
                             tmp_path)
    assert rc == 2, err[-2000:]
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    where, what = lines[0].split(": ", 1)
    assert where.endswith("s.toml") and what.startswith("Pinocchio's proximal solver did not "
                                                         "converge: the loop closures are violated")
    assert "analyses.pinocchio.max_iter" in lines[0] and "analyses.pinocchio.mu" in lines[0]
    assert not (tmp_path / "out").exists()
    s.write_text(base)
    rc, out, err = workbench(["run", s, "-o", tmp_path / "ok", "-q", "--format", "none"],
                             tmp_path)
    assert rc == 0, err[-2000:]
    import json
    doc = json.loads((tmp_path / "ok" / "results.json").read_text())
    info = doc["robots"][0]["analyses"]["pinocchio"]
    v = info["max_forward_dynamics_constraint_violation"]
    assert 0 <= v < 1e-10, info


# --- signals ------------------------------------------------------------------------------------
TINY = ('schema_version = 1\nname = "tiny"\n[[robots]]\nkey = "og"\nrobot = "orthoglide"\n'
        '[analyses.trajectory]\nsamples = 101\n[analyses.dynamics]\n'
        '[report]\nformats = ["html"]\nsections = ["summary", "trajectory", "dynamics"]\n')


def _handler_installed(pid: int) -> bool:
    """SIGTERM is caught (the SigCgt mask in /proc has bit 15 set)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    except OSError:
        pass
    return False


def _interrupted_run(study: Path, out: Path, delay: float, sig, fmt: str):
    p = subprocess.Popen([sys.executable, "-m", "workbench", "run", str(study), "-o", str(out),
                          "-q", "--format", fmt], env=ENV, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, preexec_fn=_limits)
    t0 = time.monotonic()
    while not _handler_installed(p.pid) and p.poll() is None and time.monotonic() - t0 < 60:
        time.sleep(0.002)
    time.sleep(delay)
    sent = p.poll() is None
    if sent:
        p.send_signal(sig)
    out_, err = p.communicate(timeout=120)
    return sent, p.returncode, err


@pytest.mark.timeout(900)
def test_sigterm_at_random_moments_leaves_the_folder_as_it_was(tmp_path):
    """50 runs over an earlier result, each sent SIGTERM (some SIGINT) at a random moment after
    its handler is in place: exit 3 every time and the folder byte-identical, no temporary
    folder left. Moments are drawn over the measured length of an uninterrupted run."""
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    ref = tmp_path / "ref"
    rc, _, err = workbench(["run", study, "-o", ref, "-q"], tmp_path)
    assert rc == 0, err
    (ref / "results.json").write_text((ref / "results.json").read_text() + " ")  # unique bytes
    digest = tree_digest(ref)
    # the length of a run after its handler is in place, for each format
    lengths = {}
    for fmt in ("none", "html"):
        p = subprocess.Popen([sys.executable, "-m", "workbench", "run", str(study), "-o",
                              str(tmp_path / f"calib-{fmt}"), "-q", "--format", fmt], env=ENV,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             preexec_fn=_limits)
        while not _handler_installed(p.pid) and p.poll() is None:
            time.sleep(0.002)
        t0 = time.monotonic()
        assert p.wait(timeout=300) == 0
        lengths[fmt] = time.monotonic() - t0
    rng = random.Random(17)
    trials = [("html" if k % 17 == 0 else "none", signal.SIGINT if k % 5 == 4 else signal.SIGTERM)
              for k in range(50)]

    def trial(k):
        fmt, sig = trials[k]
        folder = tmp_path / f"t{k}"
        folder.mkdir()
        out = folder / "out"
        shutil.copytree(ref, out)
        delay = rng.uniform(0.0, 0.95 * lengths[fmt])
        sent, rc, err = _interrupted_run(study, out, delay, sig, fmt)
        return k, delay, sent, rc, err, tree_digest(out), sorted(p.name for p in folder.iterdir())
    with ThreadPoolExecutor(6) as ex:
        results = list(ex.map(trial, range(50)))
    n_sent = 0
    for k, delay, sent, rc, err, d, entries in results:
        if not sent:   # the run finished before the moment drawn (the machine was fast)
            assert rc == 0
            continue
        if "checks passed" in err:
            # the signal came after the new results were in place (the run had printed its
            # summary): they must be complete, nothing else left, whatever the exit code
            out = tmp_path / f"t{k}" / "out"
            assert rc in (0, -signal.SIGINT, -signal.SIGTERM), (k, rc, err[-800:])
            assert json.loads((out / "results.json").read_text())["robots"], k
            assert (out / "arrays.npz").is_file() and entries == ["out"], (k, entries)
            continue
        n_sent += 1
        assert rc == 3, (k, delay, trials[k], err[-1500:])
        assert "cancelled by SIG" in err and "Traceback" not in err, err[-1500:]
        assert d == digest, (k, delay)
        assert entries == ["out"], entries
    assert n_sent >= 45


def _descendants(pid: int) -> list[int]:
    kids: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                ppid = int(Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def test_sigkill_during_the_pdf_step_leaves_no_process(tmp_path):
    """kill -9 of `workbench run` while QtWebEngine prints the PDF: the PDF child and its
    QtWebEngine processes end within seconds (PR_SET_PDEATHSIG + own process group)."""
    study = tmp_path / "tiny.toml"
    study.write_text(TINY.replace('formats = ["html"]', 'formats = ["pdf"]'))
    p = subprocess.Popen([sys.executable, "-m", "workbench", "run", str(study), "-o",
                          str(tmp_path / "out"), "-q"], env=ENV, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    seen: set[int] = set()
    webengine = False
    while time.monotonic() - t0 < 240 and p.poll() is None:
        for c in _descendants(p.pid):
            seen.add(c)
            try:
                if "QtWebEngine" in Path(f"/proc/{c}/comm").read_text():
                    webengine = True
            except OSError:
                pass
        if webengine:
            break
        time.sleep(0.05)
    assert webengine, "the PDF step never started QtWebEngine"
    time.sleep(0.3)
    seen.update(_descendants(p.pid))
    p.kill()
    p.wait()
    deadline = time.monotonic() + 2.0   # printing alone takes longer: the kill must be prompt
    while time.monotonic() < deadline and any(_alive(c) for c in seen):
        time.sleep(0.1)
    assert not [c for c in seen if _alive(c)]
    assert not (tmp_path / "out").exists()


# --- the output folder ----------------------------------------------------------------------------
def test_user_files_are_refused_unless_force(tmp_path):
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    out = tmp_path / "out"
    rc, _, err = workbench(["run", study, "-o", out, "-q", "--format", "none"], tmp_path)
    assert rc == 0, err
    (out / "notes.txt").write_text("mine")
    (out / "mydata").mkdir()
    (out / "mydata" / "x.csv").write_text("1,2")
    before = tree_digest(out)
    rc, _, err = workbench(["run", study, "-o", out, "-q", "--format", "none"], tmp_path)
    assert rc == 2
    assert err.strip() == (f"{out}: --output: the folder holds files the workbench did not "
                           "write (mydata/, notes.txt); a run replaces the whole folder: choose "
                           "another with -o, or use --force to delete them")
    assert tree_digest(out) == before
    rc, _, err = workbench(["run", study, "-o", out, "-q", "--format", "none", "--force"],
                           tmp_path)
    assert rc == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["arrays.npz", "results.json"]


def test_stale_temporary_folders_are_cleaned(tmp_path):
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    dead = 4_000_000  # above pid_max: no such process
    for n in (f".out.old-{dead}", f".out.partial-{dead}"):
        (tmp_path / n).mkdir()
        (tmp_path / n / "results.json").write_text("{}")
    (tmp_path / f".out.old-{os.getpid()}").mkdir()   # a run still going: left alone
    rc, _, err = workbench(["run", study, "-o", tmp_path / "out", "-q", "--format", "none"],
                           tmp_path)
    assert rc == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [f".out.old-{os.getpid()}", "out", "tiny.toml"])


def test_os_errors_are_one_line(tmp_path):
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    f = tmp_path / "afile"
    f.write_text("x")
    rc, _, err = workbench(["run", study, "-o", f / "sub", "-q", "--format", "none"], tmp_path)
    assert rc == 2
    assert err.strip() == f"{f / 'sub'}: --output: {str(f)!r} is a file, not a folder"

    def full_disk():  # writes past 4 kB fail with EFBIG, as on a full disk
        _limits()
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (4 << 10, 4 << 10))
    rc, _, err = workbench(["run", study, "-o", tmp_path / "out", "-q", "--format", "none"],
                           tmp_path, preexec=full_disk)
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "cannot write the results: File too large" in err
    assert not (tmp_path / "out").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "tiny.toml"]


# --- messages -------------------------------------------------------------------------------------
def test_escape_and_cut():
    from workbench.errors import InputError, InputErrors, escape_text, show_value

    assert escape_text("a\u202eb\x1b[31m\nc\u200bd é") == "a\\u202eb\\x1b[31m\\nc\\u200bd é"
    assert show_value("x" * 1000) == "'" + "x" * 80 + "'... (1000 characters)"
    e = InputError("got 'a\u202eb'\nnext", "f\u202e.toml", "k")
    assert e.one_line() == "f\\u202e.toml: k: got 'a\\u202eb'\\nnext"
    lines = InputErrors([InputError(f"m{i}", "f") for i in range(120)]).lines()
    assert len(lines) == 51 and lines[-1] == "... and 70 more problems"


# --- truth at the singularity ---------------------------------------------------------------------
def test_poses_beyond_the_parallel_singularity_are_outside(tmp_path):
    """(L/sqrt 6)(1,1,1) is the Orthoglide's parallel singularity: just beyond it det A changes
    sign, and ik refuses the pose (fk of the IGM answer would give another point)."""
    from workbench.linalg3 import det3
    from workbench.robots import load_robot

    r = load_robot("orthoglide")
    s = 0.31 / np.sqrt(6)
    P = np.array([[s - 0.005] * 3, [s + 0.005] * 3, [0.13] * 3])
    A, _, ok = r.velocity_matrices(P)
    d = det3(A)
    assert ok.all() and d[0] > 0 and d[1] < 0 and d[2] < 0
    lim = r.within_limits(P)
    assert lim["stroke"].all() and lim["passive"].all()
    assert lim["assembly"].tolist() == [True, False, False]
    q, _, _ = r.solve_ik(P[2:])
    assert np.linalg.norm(r.forward_kinematics(q)[0] - P[2]) > 0.005  # not the same pose
    rc, out, err = workbench(["ik", "orthoglide", "0.13", "0.13", "0.13"], tmp_path)
    assert rc == 2 and "beyond a parallel singularity" in err
    rc, out, err = workbench(["ik", "orthoglide", "0.1", "-inf", "0"], tmp_path)
    assert rc == 2 and err.strip().endswith("expected a finite number, got '-inf'")
    rc, out, err = workbench(["fk", "orthoglide", "1e300", "1e300", "1e300"], tmp_path)
    lines = err.strip().splitlines()            # one line per actuator out of its stroke
    assert rc == 2 and "Warning" not in err and len(lines) == 3
    assert all(f"actuator q{i + 1} = 1e+300 m is outside its stroke" in ln
               for i, ln in enumerate(lines))
