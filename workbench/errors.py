"""Errors that reach a person: one line, naming the file, the key path and what was expected."""

from __future__ import annotations


class WorkbenchError(Exception):
    """Base class of every error the workbench reports to a user (CLI exit code 2)."""


class InputError(WorkbenchError):
    """Invalid input: a file, a key inside it, and what was expected.

    Parameters
    ----------
    message : str
        What was expected and what was found.
    source : str, optional
        The file (or "argument") the problem is in.
    key : str, optional
        Dotted key path inside the file, e.g. ``geometry.l4a``.
    """

    def __init__(self, message: str, source: str | None = None, key: str | None = None):
        self.message = message
        self.source = source
        self.key = key
        super().__init__(self.one_line())

    def one_line(self) -> str:
        parts = [p for p in (self.source, self.key) if p]
        return ": ".join(parts + [self.message])


class InputErrors(WorkbenchError):
    """Several input problems found at once (validation reports all of them)."""

    def __init__(self, errors: list[InputError]):
        self.errors = list(errors)
        super().__init__("\n".join(e.one_line() for e in self.errors))


class UnreachablePoseError(WorkbenchError):
    """A single pose asked for by a person is outside what the robot can reach."""


class Cancelled(WorkbenchError):
    """A long computation was cancelled through its ``cancel`` callback."""
