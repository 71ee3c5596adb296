"""Atomic writes: the old file or the whole new one, never a partial file."""

from __future__ import annotations

import pytest

from workbench.fileio import write_atomic


def test_write_atomic_replaces_the_whole_file(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old")
    write_atomic(p, "new contents")
    assert p.read_text() == "new contents"
    assert [f.name for f in tmp_path.iterdir()] == ["a.txt"]


def test_interrupted_write_leaves_the_old_file_and_no_temporary(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old")

    with pytest.raises(TypeError):
        write_atomic(p, object())  # the write itself fails (as on a full disk)
    assert p.read_text() == "old"
    assert [f.name for f in tmp_path.iterdir()] == ["a.txt"]


def test_a_generated_module_is_imported_from_its_bytecode_and_a_changed_source_wins(tmp_path):
    """Generated modules get their bytecode written beside them even when Python writes none
    (PYTHONDONTWRITEBYTECODE); the import reads it, and a rewritten source is not shadowed by
    the old bytecode."""
    import importlib.util
    import os
    import sys

    from workbench import generated

    path = tmp_path / "gen_mod.py"
    generated.write_module(path, "VALUE = 1\n")
    old = sys.dont_write_bytecode
    sys.dont_write_bytecode = True
    try:
        mod = generated.import_file(path, "workbench_test_gen_mod_a")
        cfile = importlib.util.cache_from_source(str(path))
        assert mod.VALUE == 1 and os.path.exists(cfile)
        assert mod.__spec__.cached == cfile and mod.__cached__ == cfile
        generated.write_module(path, "VALUE = 22\n")       # another size, a later mtime
        st = os.stat(path)
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 2_000_000_000))
        mod2 = generated.import_file(path, "workbench_test_gen_mod_b")
        assert mod2.VALUE == 22
    finally:
        sys.dont_write_bytecode = old
        sys.modules.pop("workbench_test_gen_mod_a", None)
        sys.modules.pop("workbench_test_gen_mod_b", None)


_WRITER_CHECK = r"""
import sys
from pathlib import Path

import numpy as np

from workbench.studies.runner import ArraysWriter

d = Path(sys.argv[1])
rng = np.random.default_rng(3)
arrays = {"a/workspace/grid": rng.standard_normal((64, 64, 32)),
          "a/maps/ok": rng.random((50, 50)) > 0.5, "b/trajectory/t": np.arange(7.0)}
w = ArraysWriter(d / "arrays.npz", arrays)
assert w.pid is not None, "not forked"
assert 0.0 < w.finish() < 60.0 and w.pid is None
with np.load(d / "arrays.npz", allow_pickle=False) as z:
    assert sorted(z.files) == sorted(arrays)
    for k, a in arrays.items():
        assert z[k].dtype == a.dtype and np.array_equal(z[k], a), k
bad = ArraysWriter(d / "gone" / "arrays.npz", arrays)
try:
    bad.finish()
except OSError as exc:
    print("error:", exc)
slow = ArraysWriter(d / "big.npz", {"x": rng.standard_normal((4000, 1000))})
slow.abort()
assert slow.pid is None
slow.abort()
print("ok")
"""


def test_arrays_written_by_a_child_read_back_and_a_failure_is_said(tmp_path):
    """The study's arrays.npz, deflated by a forked child while the report is drawn (in a
    fresh interpreter: pytest-timeout's thread keeps this one from forking): the arrays read
    back equal (numpy.load), a folder that is gone gives the child's reason as an OSError in
    the parent, and abort() ends a child that still writes."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", _WRITER_CHECK, str(tmp_path)], cwd=root,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[-1] == "ok"
    assert lines[0].startswith("error: arrays.npz not written: FileNotFoundError: [Errno 2]")
