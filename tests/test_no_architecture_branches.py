"""No code branches on an architecture: a robot is its list of legs (robots/*.toml ``kind``).

The schema-1 architecture names survive only in the migration table of
workbench/robots/description.py; no module compares a robot's ``kind`` or tests a robot's class.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "workbench"
V1_NAMES = ("orthoglide-3prpar", "Orthoglide(", "PRRR2PRPaR", '== "1prrr-2prpar"',
            '"1prrr-2prpar" ==')


def _sources():
    for p in sorted(ROOT.rglob("*.py")):
        yield p, p.read_text()


def test_architecture_names_only_in_the_migration():
    hits = []
    for p, text in _sources():
        for k, line in enumerate(text.splitlines(), 1):
            if any(n in line for n in V1_NAMES):
                rel = p.relative_to(ROOT).as_posix()
                if rel == "robots/description.py" and line.lstrip().startswith('"orthoglide-3prpar"'):
                    continue                        # the schema-1 migration table
                hits.append(f"{rel}:{k}: {line.strip()}")
    assert not hits, "\n".join(hits)


def test_no_branch_on_kind_or_architecture_class():
    pat = re.compile(r"\b(robot|description|rb|r|d|m)\.kind\s*(==|!=|in\b)|"
                     r"isinstance\([^)]*(Orthoglide|PRRR2PRPaR)|architecture_for")
    hits = [f"{p.relative_to(ROOT)}:{k}: {ln.strip()}" for p, text in _sources()
            for k, ln in enumerate(text.splitlines(), 1) if pat.search(ln)]
    assert not hits, "\n".join(hits)
