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
