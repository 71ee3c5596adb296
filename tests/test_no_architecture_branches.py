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


# --- leg types: declared once (workbench/robots/legtypes/), never branched on elsewhere --------
import ast  # noqa: E402
import fnmatch  # noqa: E402

#: where leg-type names may appear: the declarations, the code generated from them (tables of
#: generated functions keyed by type name; regenerated and compared by tests/test_dynamics.py)
#: and the schema-1 migration table
LEG_TYPE_HOMES = ("robots/legtypes/*", "analysis/lagrange_generated.py")
MIGRATION = {"robots/description.py": {"_V1_KINDS", "migrate_v1"}}


def _docstrings(tree):
    return {id(n.value) for n in ast.walk(tree)
            if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant)}


def _is_type_name(node):
    return ((isinstance(node, ast.Attribute) and node.attr == "type_name")
            or (isinstance(node, ast.Call) and getattr(node.func, "id", "") == "getattr"
                and len(node.args) > 1 and getattr(node.args[1], "value", None) == "type_name"))


def _leg_type_hits(rel, tree, names):
    skip = set()
    for node in ast.walk(tree):      # the migration's own definitions
        if isinstance(node, (ast.FunctionDef, ast.Assign)):
            defined = {node.name} if isinstance(node, ast.FunctionDef) else \
                {getattr(t, "id", None) for t in node.targets}
            if defined & MIGRATION.get(rel, set()):
                skip |= {id(n) for n in ast.walk(node)}
    docs = _docstrings(tree)
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if (isinstance(node, ast.Constant) and node.value in names and id(node) not in docs):
            yield node.lineno, f"leg type name {node.value!r}"
        elif isinstance(node, ast.Compare) and any(map(_is_type_name,
                                                       [node.left, *node.comparators])):
            yield node.lineno, "compares a leg's type_name"


def test_no_branch_on_a_leg_type_outside_its_declaration():
    """Leg-type names ("PRPaR", "PRRR", ... as string literals) and ``type_name ==`` / ``in``
    comparisons appear only in the leg type declarations and the schema-1 migration: everything
    else asks the declaration (CHAIN, KERNEL, CONSTRAINT, PARAMS)."""
    from workbench.robots.registry import leg_types

    names = set(leg_types()) | {"PRPaR", "PRRR"}
    hits = []
    for p, text in _sources():
        rel = p.relative_to(ROOT).as_posix()
        if any(fnmatch.fnmatch(rel, pat) for pat in LEG_TYPE_HOMES):
            continue
        for line, what in _leg_type_hits(rel, ast.parse(text), names):
            hits.append(f"{rel}:{line}: {what}: {text.splitlines()[line - 1].strip()}")
    assert not hits, "\n".join(hits)


def test_the_leg_type_check_sees_a_branch():
    """The check above finds the branches it is meant to forbid."""
    src = ('"""PRPaR in a docstring is fine."""\n'
           'if leg.type_name == "PRPaR":\n    pass\n'
           'k = getattr(leg, "type_name", None) in ("X",)\n'
           'TABLE = {"PRRR": 1}\n')
    found = list(_leg_type_hits("x.py", ast.parse(src), {"PRPaR", "PRRR"}))
    assert [n for n, _ in found].count(2) == 2 and 4 in [n for n, _ in found] \
        and 5 in [n for n, _ in found] and 1 not in [n for n, _ in found]
