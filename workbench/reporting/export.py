"""Every saved array of a study's results as CSV, for any tool (``workbench export RESULTS_DIR
--format csv``, :mod:`workbench.studies.report_commands`).

One file per array, ``{robot}/{analysis}/{name}.csv`` under ``RESULTS_DIR/csv`` (or ``-o DIR``),
beside a ``README.txt`` listing each file with its label, shape and unit. The first row of each
file names the columns with their unit, e.g. ``F_q1 [N],F_q2 [N],F_q3 [N]``; numbers are written
with 17 significant digits, so reading them back gives the saved float64 values exactly.
A 1-D array is one column; an array of more than two dimensions is one column, flattened in C
order (its shape is in the README and in the header).
MATLAB reads a file with ``readmatrix(file)`` (the header row is skipped) or ``readtable``.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from workbench.fileio import write_atomic

FORMATS = ("csv",)


def _header(info, a: np.ndarray) -> list[str]:
    unit = f" [{info.unit}]"
    if a.ndim == 2:
        cols = list(info.columns) or [f"{info.name}[{j}]" for j in range(a.shape[1])]
        return [f"{c}{unit}" for c in cols]
    if a.ndim == 1:
        return [f"{info.name}{unit}"]
    return [f"{info.name}{unit} (shape {'x'.join(map(str, a.shape))}, C order)"]


def array_csv(info, a: np.ndarray) -> str:
    """The CSV text of one saved array (header row of names with units)."""
    a = np.asarray(a)
    body = a if a.ndim == 2 else a.reshape(-1, 1)
    if a.dtype == bool:
        body = body.astype(np.int8)
    out = io.StringIO()
    out.write(",".join(h.replace(",", ";") for h in _header(info, a)) + "\n")
    fmt_ = "%d" if body.dtype.kind in "iub" else "%.17g"
    if len(body):
        np.savetxt(out, body, fmt=fmt_, delimiter=",")
    return out.getvalue()


def export_csv(res, out_dir=None) -> list[Path]:
    """Write every array of a study's results (a :class:`workbench.studies.results.StudyResult`)
    as CSV, under ``out_dir`` (default: ``csv`` in its results folder); return the files written
    (README last)."""
    results_dir = Path(res.folder)
    out = Path(out_dir) if out_dir else results_dir / "csv"
    lines = [f"Arrays of {results_dir.resolve()} (study {res.study.get('name', '')!r}), "
             "one CSV file each.", "First row: column names with their unit in brackets; "
             "numbers with 17 significant digits.", "Booleans are written 0/1.", "",
             "file | what | shape | unit"]
    written = []
    for r in res.robots:
        for kind, a in r.analyses.items():
            for name, info in a.arrays.items():
                arr = a.array(name)
                rel = Path(r.key) / kind / f"{name}.csv"
                path = out / rel
                path.parent.mkdir(parents=True, exist_ok=True)
                write_atomic(path, array_csv(info, arr))
                written.append(path)
                lines.append(f"{rel.as_posix()} | {r.name}: {info.label} | "
                             f"{'x'.join(map(str, arr.shape))} | {info.unit}")
    readme = out / "README.txt"
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(readme, "\n".join(lines) + "\n")
    return written + [readme]
