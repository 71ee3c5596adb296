"""The cache folder of generated code, and writing and importing the modules kept there.

Code generated at run time (a plug-in leg type's closed-form code and Lagrange terms, the leg
kernels compiled for a set of leg types: :mod:`workbench.robots.closed_form`,
:mod:`workbench.analysis.lagrange_derivation`, :mod:`workbench.kernels`) is written here once
per version of its sources, under a name keyed by their sha256, and imported from its file
(numba's on-disk cache is keyed by the file a function is defined in).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile
from pathlib import Path

import platformdirs

#: the environment variable of the folder (default: the user's cache folder)
ENV = "WORKBENCH_CACHE_DIR"


def cache_dir() -> Path:
    """The folder of generated code: ``$WORKBENCH_CACHE_DIR``, else the user's cache folder
    (platformdirs: ``~/.cache/workbench`` on Linux, ``$XDG_CACHE_HOME/workbench`` when set),
    never inside the installed package."""
    env = os.environ.get(ENV)
    p = Path(env) if env else Path(platformdirs.user_cache_dir("workbench", appauthor=False))
    p.mkdir(parents=True, exist_ok=True)
    return p


def write_module(path: Path, text: str) -> None:
    """Write a generated module atomically (several processes may write the same file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def _write_bytecode(path: Path) -> None:
    """The module's bytecode beside it (``__pycache__``), written when missing or stale even
    if Python writes none on import (``PYTHONDONTWRITEBYTECODE``): a generated module is this
    cache's own file, and compiling its source again in every process costs about 20 ms.
    ``py_compile`` writes atomically and keys the file by the source's mtime and size, as an
    import does; a failure to write leaves the import to compile the source."""
    import py_compile

    cfile = importlib.util.cache_from_source(str(path))
    try:
        st = path.stat()
        c = os.stat(cfile)
        if c.st_mtime >= st.st_mtime:
            return
    except OSError:
        pass
    try:
        py_compile.compile(str(path), cfile=cfile, doraise=True)
    except (OSError, py_compile.PyCompileError):
        pass


def import_file(path: Path, name: str):
    """Import a generated module from its file, once per name."""
    mod = sys.modules.get(name)
    if mod is not None:
        return mod
    _write_bytecode(Path(path))
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[name]
        raise
    return mod
