"""Files shipped with the workbench: the bundled robots, the example studies, the report templates.

An installed wheel holds them as package data, read through :mod:`importlib.resources`:
``workbench/data/robots``, ``workbench/data/studies`` and ``workbench/data/templates`` (the build
maps the repository's top-level ``robots/``, ``studies/`` and ``reports/templates/`` there; see
``[tool.hatch.build.targets.wheel.force-include]`` in pyproject.toml). A source checkout, and an
editable install of one, has no ``workbench/data``: there they are read from those top-level
folders beside the package.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

#: Where each kind of bundled file sits in a source checkout, relative to its root.
CHECKOUT_FOLDERS = {"robots": ("robots",), "studies": ("studies",),
                    "templates": ("reports", "templates")}


def _package_dir() -> Path:
    # pip installs a wheel as files on disk, so the package's resources are a real folder
    return Path(str(files("workbench")))


def source_checkout() -> Path | None:
    """The root of the source checkout this package runs from (its pyproject.toml beside the
    package folder), or None for an installed wheel."""
    root = _package_dir().parent
    return root if (root / "pyproject.toml").is_file() else None


def folder(kind: str) -> Path:
    """The folder of the bundled files of one kind: ``robots``, ``studies`` or ``templates``."""
    if kind not in CHECKOUT_FOLDERS:
        raise ValueError(f"no bundled files of kind {kind!r}")
    data = _package_dir() / "data" / kind
    if data.is_dir():
        return data
    root = source_checkout()
    if root is None:
        raise FileNotFoundError(f"workbench installation without its bundled {kind} ({data})")
    return root.joinpath(*CHECKOUT_FOLDERS[kind])
