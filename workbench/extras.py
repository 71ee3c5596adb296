"""Optional dependencies: a feature that only one command needs is an extra of the package
(pyproject.toml's ``[project.optional-dependencies]``), and without it that feature says in one
line which extra installs it (the CLI prints the line and exits with code 2, as for any
:class:`~workbench.errors.WorkbenchError`)."""

from __future__ import annotations

import importlib

from workbench.errors import WorkbenchError


class MissingExtra(WorkbenchError):
    """A feature's optional dependency is not installed."""


def require(module: str, extra: str, feature: str):
    """Import ``module`` for ``feature``, or raise :class:`MissingExtra` naming the extra.

    Parameters
    ----------
    module : str
        Module to import (``"distributed"``).
    extra : str
        The package's extra that installs it (``"dask"``).
    feature : str
        What needs it, as a person calls it (``"sweep --scheduler"``).
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtra(f"{feature} needs the {module!r} package, which is not installed: "
                           f"pip install 'workbench[{extra}]'") from None
