"""The package as a user installs it: the wheel built from this tree, installed without ``-e``
into a fresh virtual environment, runs the CLI on its bundled robots and studies from another
folder; an optional dependency that is missing is named in one line.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import numpy as np
import pytest

import workbench

ROOT = Path(__file__).resolve().parents[1]


def _outside_the_tree(entries):
    """The import path of this process less the source tree: the main environment's
    site-packages (and what its .pth files added, such as Pinocchio's cmeel prefix) stay, the
    checkout (and its tests/) go. The main environment may live inside the tree (.venv)."""
    prefix = Path(sys.prefix).resolve()
    keep = []
    for p in entries:
        if not p or not Path(p).is_dir():
            continue
        rp = Path(p).resolve()
        inside_tree = rp == ROOT or ROOT in rp.parents
        inside_env = rp == prefix or prefix in rp.parents
        if inside_tree and not inside_env:
            continue
        keep.append(str(rp))
    return keep


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A wheel of this tree installed (not editable) into a new virtual environment that sees
    the main environment's dependencies through a .pth file."""
    tmp = tmp_path_factory.mktemp("wheel")
    # 1. the wheel, built by the project's build backend (installed by the [test] extra, so no
    #    download is needed)
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                        "--no-index", "-q", "-w", str(tmp / "dist"), str(ROOT)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    (whl,) = (tmp / "dist").glob("workbench-*.whl")
    # 2. a fresh environment (its own site-packages, no system site-packages) with pip
    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=True, system_site_packages=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    # the dependencies (numpy, scipy, Pinocchio, ...) from the main environment, after the new
    # environment's own site-packages on the path; never the source tree
    (site / "_main_environment.pth").write_text("\n".join(_outside_the_tree(sys.path)) + "\n")
    r = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(whl)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    work = tmp / "elsewhere"                       # another folder: no checkout around it
    work.mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "WORKBENCH_CACHE_DIR")}
    # the installed files compile their own kernels: keep them apart from the checkout's cache
    env["NUMBA_CACHE_DIR"] = str(tmp / "numba-cache")
    # the user's cache folder, where the generated code goes (workbench.generated.cache_dir)
    env["XDG_CACHE_HOME"] = str(tmp / "user-cache")
    files = {p.relative_to(site) for p in (site / "workbench").rglob("*") if p.is_file()}
    return {"wheel": whl, "env": env_dir, "site": site, "py": py, "cwd": work, "environ": env,
            "user_cache": tmp / "user-cache" / "workbench", "installed_files": files}


def _run(installed, *args, timeout=600):
    return subprocess.run([str(a) for a in args], cwd=installed["cwd"], env=installed["environ"],
                          capture_output=True, text=True, timeout=timeout)


def test_the_wheel_holds_the_package_data(installed):
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    for kind, src in (("robots", ROOT / "robots"), ("studies", ROOT / "studies"),
                      ("templates", ROOT / "reports" / "templates")):
        files = [p for p in src.rglob("*") if p.is_file() and "__pycache__" not in p.parts]
        assert files
        for p in files:
            assert f"workbench/data/{kind}/{p.relative_to(src).as_posix()}" in names, p
    # every module of the package, nothing of the tests or the example reports
    for p in (ROOT / "workbench").rglob("*.py"):
        if "__pycache__" in p.parts:
            continue
        assert f"workbench/{p.relative_to(ROOT / 'workbench').as_posix()}" in names, p
    assert not [n for n in names if n.startswith(("tests/", "reports/")) or "examples" in n]


@pytest.mark.slow
# the installed copy compiles its own numba kernels on these first runs (about 115 s of CPU);
# 185 s were measured with the suite's two workers on two shared cores
@pytest.mark.timeout(600)
def test_the_installed_wheel_runs_from_another_folder(installed):
    """``workbench ik orthoglide 0 0 0`` and a bundled study run by the installed console script
    in a folder outside the checkout. How the source tree is kept out: the new environment's
    import path is its own site-packages plus the main environment's dependency folders, with
    every folder of the checkout removed (_outside_the_tree; the main .venv's site-packages is
    kept, and an editable install there exposes the checkout only through a .pth file that is
    not processed from a path entry), no PYTHONPATH, and the working folder is a temporary one;
    the test then asks the installed interpreter where workbench and its data come from."""
    py, site = installed["py"], installed["site"]
    probe = _run(installed, py, "-c", (
        "import json, sys, workbench; from workbench import bundled; "
        "print(json.dumps({'file': workbench.__file__, 'path': sys.path, "
        "'robots': str(bundled.folder('robots')), 'studies': str(bundled.folder('studies')), "
        "'templates': str(bundled.folder('templates')), 'checkout': bundled.source_checkout() is None}))"))
    assert probe.returncode == 0, probe.stderr[-3000:]
    where = json.loads(probe.stdout)
    assert Path(where["file"]).resolve() == (site / "workbench" / "__init__.py").resolve()
    for kind in ("robots", "studies", "templates"):
        assert Path(where[kind]).resolve() == (site / "workbench" / "data" / kind).resolve()
    assert where["checkout"]
    for p in where["path"]:
        if p and Path(p).is_dir() and Path(p).resolve() != site.resolve():
            assert not (Path(p) / "workbench" / "__init__.py").is_file(), p   # no other copy
            assert Path(p).resolve() != ROOT

    exe = installed["env"] / "bin" / "workbench"
    r = _run(installed, exe, "ik", "orthoglide", "0", "0", "0")
    assert r.returncode == 0, r.stderr[-3000:]
    data = json.loads(r.stdout)
    ref = workbench.load_robot("orthoglide").inverse_kinematics(np.zeros(3))
    # the installed copy of the same code on the same machine; the JSON numbers are printed
    # with repr (exact), so only the installed kernels' compilation could move a last bit
    np.testing.assert_allclose(data["q"], ref, rtol=4 * np.finfo(float).eps, atol=0)

    study = Path(where["studies"]) / "workspace-only.toml"
    out = installed["cwd"] / "results" / "ws"
    r = _run(installed, exe, "run", study, "-o", "results/ws", "--format", "html")
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip().splitlines()[-1] == str(out / "report.html")
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "Orthoglide" in html and "Workspace" in html
    doc = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert doc["provenance"]["git_revision"] is None          # not a checkout
    ws = doc["robots"][0]["analyses"]["workspace"]
    assert ws["volume"] > 0

    # the code generated at first use (the leg kernels for the registered leg types) went to
    # the user's cache folder; the installed package gained nothing but Python's bytecode
    assert list((installed["user_cache"] / "kernels").glob("leg_kernels_*.py"))
    site = installed["site"]
    now = {p.relative_to(site) for p in (site / "workbench").rglob("*") if p.is_file()}
    added = now - installed["installed_files"]
    assert all(p.parent.name == "__pycache__" and p.suffix == ".pyc" for p in added), \
        sorted(map(str, added))[:10]


def _blocked(module: str, code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a child interpreter where ``import module`` fails as if the module were
    not installed (``sys.modules[name] = None`` makes every import of it raise ImportError)."""
    return subprocess.run([sys.executable, "-c", f"import sys; sys.modules[{module!r}] = None\n{code}"],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)


def test_sweep_on_a_cluster_without_dask_names_the_extra(tmp_path):
    out = tmp_path / "out"
    r = _blocked("distributed", "from workbench.cli import main\n"
                 f"sys.exit(main(['sweep', 'studies/sweep-orthoglide.toml', '-o', {str(out)!r}, "
                 "'--scheduler', 'tcp://127.0.0.1:9']))")
    assert r.returncode == 2, r.stderr[-3000:]
    lines = r.stderr.strip().splitlines()
    assert lines == ["a sweep on a Dask scheduler (--scheduler, [sweep] scheduler) needs the "
                     "'distributed' package, which is not installed: pip install 'workbench[dask]'"
                     ], r.stderr[-3000:]
    assert not out.exists() and not list(tmp_path.iterdir())       # nothing half-written
