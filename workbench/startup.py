"""What the workbench's own processes (the ``workbench`` command, the desktop window, and the
children they fork) set up before they import the libraries.

SciPy 1.15 and later tag its functions with ``xp_capabilities``, which rewrites each tagged
function's docstring when its module is imported: it parses the docstring with its copy of
numpydoc, appends a table of the array backends the function supports to the Notes section
and renders the docstring again. The study imports nearly 300 such functions
(``scipy.integrate``, ``scipy.ndimage``, ``scipy.spatial`` and what they import), and that
parsing takes 0.15 to 0.35 s of every run's start, on the one core the run then waits on.
:func:`lighter_scipy_docstrings` keeps the tagging and its table of capabilities (scipy's
test helpers read the table) and appends the same note to the docstring as written, without
parsing it. Only a reader of ``help()`` sees a difference: the note stands at the end of the
docstring instead of inside its Notes section.

The scripting API (``import workbench``) does not call this: a library leaves the docstrings
of its user's other libraries as they are.
"""

from __future__ import annotations

import textwrap


class _DocAsWritten:
    """Stands in for ``scipy._lib._docscrape.FunctionDoc`` inside ``xp_capabilities``: the
    sections scipy adds (``doc['Notes'].append(note)``) are kept, and ``str()`` gives the
    docstring as written followed by them, after the one signature line scipy cuts off."""

    def __init__(self, func, *args, **kwargs):
        self._doc = getattr(func, "__doc__", None) or ""
        self._added: dict[str, list[str]] = {}

    def __getitem__(self, section: str) -> list:
        return self._added.setdefault(section, [])

    def __str__(self) -> str:
        # the notes take the docstring's margin (that of its lines after the first), so that
        # ``inspect.cleandoc`` (``help()``) dedents them with it
        rest = [ln for ln in self._doc.expandtabs().splitlines()[1:] if ln.strip()]
        margin = " " * min((len(ln) - len(ln.lstrip()) for ln in rest), default=0)
        added = [textwrap.indent(str(text).strip("\n"), margin)
                 for texts in self._added.values() for text in texts]
        body = "\n\n".join(part for part in [self._doc.rstrip()] + added if part.strip())
        return "signature\n" + body + "\n"


def lighter_scipy_docstrings() -> bool:
    """Let scipy's ``xp_capabilities`` append its note without parsing each docstring (see the
    module docstring). Returns True when the decorator was found and now uses the light path;
    False when this scipy has no such decorator (nothing to change). Modules imported before
    the call keep the docstrings they were given."""
    try:
        from scipy._lib import _array_api
    except ImportError:
        return False
    if getattr(_array_api, "FunctionDoc", None) is None or not hasattr(_array_api,
                                                                        "xp_capabilities"):
        return False
    _array_api.FunctionDoc = _DocAsWritten
    return True


def prepare_process() -> None:
    """Call first in a process the workbench owns (its command line, its window)."""
    lighter_scipy_docstrings()
