"""Malformed study files: every one gives exit 2 and one clear line per problem, never a traceback.

Each file in tests/data/malformed_studies/ starts with ``# expect: FRAGMENT`` lines, one per
problem the file holds; the command must print exactly that many lines on stderr, each of the
form ``file: key.path: message`` (or ``file: message`` for syntax errors), and every fragment
must appear in one of them.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "data" / "malformed_studies"
FILES = sorted(CORPUS.glob("*.toml"))


def expectations(path: Path) -> list[str]:
    text = path.read_bytes().decode("utf-8", errors="replace")
    return [line[len("# expect: "):].strip() for line in text.splitlines()
            if line.startswith("# expect: ")]


def run_cli(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def check_lines(path: Path, stderr: str):
    expected = expectations(path)
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert "Traceback" not in stderr
    assert len(lines) == len(expected), f"{path.name}: expected {len(expected)} lines, got:\n{stderr}"
    for frag in expected:
        assert any(frag in line for line in lines), f"{path.name}: {frag!r} not in:\n{stderr}"
    for line in lines:
        # "file: key: message" -- the file named first
        assert line.split(": ")[0].endswith(".toml"), line


def test_corpus_is_large_enough():
    assert len(FILES) >= 30
    for f in FILES:
        assert expectations(f), f"{f.name} has no '# expect:' line"


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_validate_exit_2(path, monkeypatch):
    monkeypatch.chdir(ROOT)
    rc, out, err = run_cli(["validate", str(path.relative_to(ROOT))])
    assert rc == 2
    check_lines(path, err)
    # messages name the study file (or, for a broken robot file, that file)
    assert str(path.relative_to(ROOT)) in err or "bad_robot.toml" in err


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_run_exit_2_and_writes_nothing(path, monkeypatch, tmp_path):
    monkeypatch.chdir(ROOT)
    out_dir = tmp_path / "out"
    rc, out, err = run_cli(["run", str(path.relative_to(ROOT)), "-o", str(out_dir), "--quiet"])
    assert rc == 2
    check_lines(path, err)
    assert not out_dir.exists()
    assert list(tmp_path.iterdir()) == []


def test_validate_reports_every_file_at_once_in_a_subprocess():
    """The real command line: all files in one call, exit 2, no traceback, one line each."""
    rels = [str(f.relative_to(ROOT)) for f in FILES]
    p = subprocess.run([sys.executable, "-m", "workbench", "validate", *rels], cwd=ROOT,
                       capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert len(lines) == sum(len(expectations(f)) for f in FILES)


@pytest.mark.parametrize("name", ["newer_schema", "many_problems", "unreachable_waypoint",
                                  "bad_toml_syntax"])
def test_run_subprocess(name, tmp_path):
    path = CORPUS / f"{name}.toml"
    p = subprocess.run([sys.executable, "-m", "workbench", "run", str(path.relative_to(ROOT)),
                        "-o", str(tmp_path / "out")], cwd=ROOT, capture_output=True, text=True,
                       timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 2
    check_lines(path, p.stderr)
    assert p.stdout == ""
    assert not (tmp_path / "out").exists()


def test_valid_and_invalid_together(monkeypatch):
    monkeypatch.chdir(ROOT)
    good = "studies/workspace-only.toml"
    bad = str((CORPUS / "negative_grid_step.toml").relative_to(ROOT))
    rc, out, err = run_cli(["validate", good, bad])
    assert rc == 2
    assert f"{good}: valid" in out
    assert len(err.strip().splitlines()) == 1


def test_bad_format_option(monkeypatch, tmp_path):
    monkeypatch.chdir(ROOT)
    rc, out, err = run_cli(["run", "studies/workspace-only.toml", "-o", str(tmp_path / "o"),
                            "--format", "docx"])
    assert rc == 2
    assert err.strip() == "--format: expected html, pdf or a comma-separated list of them, got 'docx'"


def test_output_dir_that_is_not_results(monkeypatch, tmp_path):
    """A run never replaces a folder that does not hold study results."""
    monkeypatch.chdir(ROOT)
    (tmp_path / "notes.txt").write_text("keep me")
    rc, out, err = run_cli(["run", "studies/workspace-only.toml", "-o", str(tmp_path)])
    assert rc == 2
    assert "holds files the workbench did not write (notes.txt)" in err
    assert len(err.strip().splitlines()) == 1
    assert (tmp_path / "notes.txt").read_text() == "keep me"


def test_new_study_refuses_to_overwrite(monkeypatch, tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("keep")
    rc, out, err = run_cli(["new-study", str(p)])
    assert rc == 2 and "exists; use --force" in err
    assert p.read_text() == "keep"


def test_analysis_input_errors_name_the_study(monkeypatch, tmp_path):
    """Problems an analysis finds while running (validation skipped) are addressed to the study
    file and the analysis table, and leave nothing behind."""
    from workbench.errors import InputErrors
    from workbench.studies import load_study, run_study

    monkeypatch.chdir(ROOT)
    rel = "tests/data/malformed_studies/unreachable_path.toml"
    study = load_study(rel, check_reachability=False)
    with pytest.raises(InputErrors) as info:
        run_study(study, tmp_path / "out", formats=())
    lines = [e.one_line() for e in info.value.errors]
    assert lines and all(line.startswith(f"{rel}: analyses.trajectory") for line in lines), lines
    assert "'og'" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_missing_study_file(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    for cmd in (["validate", "nope.toml"], ["run", "nope.toml"]):
        rc, out, err = run_cli(cmd)
        assert rc == 2
        assert err.strip() == "nope.toml: cannot read study file: No such file or directory"
    assert list(tmp_path.iterdir()) == []
