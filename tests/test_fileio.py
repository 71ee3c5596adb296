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
