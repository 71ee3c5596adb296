"""The workbench's own processes import scipy without re-parsing its docstrings
(:mod:`workbench.startup`): scipy's table of array-API capabilities stays as scipy builds it,
each tagged function's docstring is the one written in scipy's source with scipy's note
after it, and the command line and the window apply it. Each case runs in a fresh
interpreter: the change acts on modules imported after it."""

from __future__ import annotations

import ast
import functools
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("scipy._lib._array_api")

_PROBE = textwrap.dedent("""
    import json, sys
    light = sys.argv[1] == "1"
    if light:
        from workbench.startup import lighter_scipy_docstrings
        assert lighter_scipy_docstrings()
    import scipy.integrate, scipy.ndimage, scipy.spatial
    from scipy._lib._array_api import xp_capabilities_table
    out = {}
    for f, caps in xp_capabilities_table.items():
        name = getattr(f, "__module__", "?") + "." + getattr(f, "__qualname__", repr(f))
        out[name] = {"caps": repr(sorted(caps.items())), "doc": f.__doc__ or "",
                     "file": getattr(getattr(f, "__code__", None), "co_filename", None),
                     "line": getattr(getattr(f, "__code__", None), "co_firstlineno", None)}
    print(json.dumps({"functions": out}))
""")


def _probe(light: bool) -> dict:
    res = subprocess.run([sys.executable, "-c", _PROBE, "1" if light else "0"],
                         capture_output=True, text=True, timeout=120, check=True)
    return json.loads(res.stdout)


@functools.lru_cache(maxsize=None)
def _source_tree(path: str):
    return ast.parse(Path(path).read_text(encoding="utf-8"))


def _source_docstring(path: str, line: int) -> str | None:
    """The docstring of the function defined at ``path:line``, read from the source file."""
    for node in ast.walk(_source_tree(path)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            first = min([node.lineno] + [d.lineno for d in node.decorator_list])
            if first == line or node.lineno == line:
                return ast.get_docstring(node, clean=False)
    return None


def test_scipy_keeps_its_capabilities_table_and_each_function_its_own_docstring_and_note():
    full, light = _probe(False), _probe(True)
    assert len(full["functions"]) > 250            # the study's scipy modules tag 294 (1.17)
    assert full["functions"].keys() == light["functions"].keys()
    checked = 0
    for name, entry in full["functions"].items():
        mine = light["functions"][name]
        assert mine["caps"] == entry["caps"], name
        # scipy's own note, in both versions
        assert ("Array API Standard Support" in entry["doc"]) == (
            "Array API Standard Support" in mine["doc"]), name
        note = entry["doc"][entry["doc"].find("**Array API Standard Support**"):]
        note = note.split("See :ref:`dev-arrayapi`")[0].strip()
        words = " ".join(mine["doc"].split())     # the note is indented to each docstring
        assert note and " ".join(note.split()) in words, name
        if mine["file"] and mine["file"].endswith(".py"):
            written = _source_docstring(mine["file"], mine["line"])
            if written and "%(" not in written:     # ndimage fills its own in at import
                # the docstring as written, word for word, then the note
                assert mine["doc"].startswith(written.lstrip(" \n").rstrip()), name
                assert words.index(" ".join(note.split())) >= len(" ".join(written.split()))
                checked += 1
    assert checked > 100          # 139 with scipy 1.17 (the rest are ufuncs or filled in)


def test_the_command_line_imports_scipy_the_light_way():
    code = ("import sys; sys.argv = ['workbench'] + sys.argv[1:]\n"
            "from workbench import cli\n"
            "rc = cli.main()\n"
            "from scipy._lib import _array_api\n"
            "from workbench.startup import _DocAsWritten\n"
            "print('light' if _array_api.FunctionDoc is _DocAsWritten else 'full')\n")
    res = subprocess.run([sys.executable, "-c", code, "ik", "orthoglide", "0", "0", "0"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().splitlines()[-1] == "light"


def test_the_scripting_api_leaves_scipy_as_it_is():
    code = ("import workbench\n"
            "r = workbench.load_robot('orthoglide')\n"
            "import scipy.integrate\n"
            "from scipy._lib import _array_api, _docscrape\n"
            "print(_array_api.FunctionDoc is _docscrape.FunctionDoc)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "True"
