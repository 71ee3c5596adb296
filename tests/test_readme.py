"""The README stays true: its two set-up commands and its Python example."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_readme_opens_with_the_two_setup_commands():
    block = re.search(r"```\n(.*?)```", README, re.S).group(1).strip().splitlines()
    assert len(block) == 2
    main, tests = block
    assert main.startswith("bash .ci/setup && ") and "workbench run studies/paper-comparison.toml" in main
    assert tests.startswith("bash .ci/setup && ") and "pytest" in tests
    assert (ROOT / "studies" / "paper-comparison.toml").is_file()
    ci = (ROOT / ".ci" / "run").read_text()
    assert "README.md" in ci and "pytest" in ci


def test_readme_python_example_runs(tmp_path, monkeypatch):
    """Execute the README's Python block (on the quick single-robot study)."""
    code = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    assert 'run_study("studies/paper-comparison.toml", "results/pc")' in code
    code = code.replace('run_study("studies/paper-comparison.toml", "results/pc")',
                        f'run_study("studies/workspace-only.toml", {str(tmp_path / "pc")!r}, formats=())')
    monkeypatch.chdir(ROOT)
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)  # the project's own documentation, not user data
    x, P = ns["x"], ns["P"]
    assert ns["ok"].all() and not x.mask.any()
    assert abs(x.data - P).max() < 1e-12
    assert (tmp_path / "pc" / "results.json").is_file()
