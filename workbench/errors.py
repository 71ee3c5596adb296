"""Errors that reach a person: one line, naming the file, the key path and what was expected.

Messages are safe to print whatever the input held: :func:`escape_text` shows control
characters (newlines, escape sequences, the right-to-left override ...) as ``\\n``, ``\\x1b``,
``\\u202e``; :func:`show_value` cuts a value's text to :data:`MAX_VALUE_CHARS`; and
:func:`capped_lines` prints at most :data:`MAX_ERRORS` problems, then ``... and N more``.
"""

from __future__ import annotations

import difflib
import unicodedata
from collections.abc import Mapping

#: Longest text of a value quoted in a message.
MAX_VALUE_CHARS = 80
#: Most problems printed for one command.
MAX_ERRORS = 50
#: Longest message line (a safety net: values are already cut).
MAX_LINE_CHARS = 2000


def _escape_char(c: str) -> str:
    o = ord(c)
    if c == "\n":
        return "\\n"
    if c == "\t":
        return "\\t"
    if c == "\r":
        return "\\r"
    if o < 0x100:
        return f"\\x{o:02x}"
    if o < 0x10000:
        return f"\\u{o:04x}"
    return f"\\U{o:08x}"


def escape_text(text: str) -> str:
    """``text`` with every control or format character (Unicode categories Cc, Cf, Cs, Co, Cn,
    Zl, Zp: newlines, ANSI escapes, bidirectional overrides such as U+202E, zero-width
    characters) written as a visible escape; other characters unchanged."""
    text = str(text)
    if text.isprintable():
        return text
    out = []
    for c in text:
        if c == " " or (c.isprintable() and unicodedata.category(c)[0] != "C"):
            out.append(c)
        else:
            out.append(_escape_char(c))
    return "".join(out)


def cut(text: str, limit: int = MAX_VALUE_CHARS) -> str:
    """``text`` cut to ``limit`` characters, saying how long it was."""
    text = str(text)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


def show_value(value, limit: int = MAX_VALUE_CHARS) -> str:
    """A value for a message: ``repr`` (strings, numbers, lists), escaped, cut to ``limit``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str) and len(value) > limit:  # never repr a 50 MB string whole
        return escape_text(repr(value[:limit])[:-1]) + f"'... ({len(value)} characters)"
    if isinstance(value, (list, tuple)) and len(value) > limit:
        return escape_text(cut(repr(list(value[:limit])), limit)) + f" ({len(value)} items)"
    if isinstance(value, dict):
        return "a table"
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # huge integers, deep structures
        text = f"<{type(value).__name__}>"
    return escape_text(cut(text, limit))


def closest_name(word, names) -> str | None:
    """The name of ``names`` that ``word`` looks like a misspelling of, or None."""
    word = str(word)
    if len(word) > 64:                       # a name, not a value: no fuzzy match on a 50 MB key
        return None
    close = difflib.get_close_matches(word, [str(n) for n in names], n=1, cutoff=0.75)
    return close[0] if close else None


def did_you_mean(word, names) -> str:
    """``"; did you mean NAME?"`` for the name ``word`` looks like a misspelling of, or ``""``."""
    close = closest_name(word, names)
    return f"; did you mean {close}?" if close else ""


def unknown_key(key, value, allowed) -> str:
    """What to say of a key a table does not know: ``unknown table`` when its value is a table
    (``unknown key`` otherwise), the keys it could be, and the one it looks like a misspelling
    of: ``unknown table (expected one of: actuators, ..., geometry, ...; did you mean
    geometry?)``."""
    names = sorted(str(a) for a in allowed)
    table = isinstance(value, Mapping) or (isinstance(value, list) and bool(value) and all(
        isinstance(v, Mapping) for v in value))           # [[robot]]: an array of tables
    what = "unknown table" if table else "unknown key"
    return f"{what} (expected one of: {', '.join(names)}{did_you_mean(key, names)})"


def misspelt(table: Mapping, allowed, path: str = "") -> set[str]:
    """Key paths that the unknown keys of ``table`` look like misspellings of and that the
    table lacks (``[geometryy]`` for a missing ``[geometry]``): their "missing" problems follow
    from the misspelling, which is said once (see :func:`without_knock_on`)."""
    out = set()
    for k in table:
        if k not in allowed:
            close = closest_name(k, allowed)
            if close is not None and close not in table:
                out.add(f"{path}.{close}" if path else close)
    return out


def without_knock_on(errors: list, paths) -> list:
    """``errors`` without the "missing ..." ones at or under ``paths`` (:func:`misspelt`)."""
    paths = tuple(paths)
    if not paths:
        return list(errors)
    def knock_on(e):
        key = e.key or ""
        return e.message.startswith("missing") and any(
            key == p or key.startswith((p + ".", p + "[")) for p in paths)
    return [e for e in errors if not knock_on(e)]


def capped_lines(lines, limit: int = MAX_ERRORS) -> list[str]:
    """The first ``limit`` lines, then ``... and N more problems`` when there were more."""
    lines = list(lines)
    if len(lines) <= limit:
        return lines
    return lines[:limit] + [f"... and {len(lines) - limit} more problems"]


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

    def __reduce__(self):        # rebuilt with its parts from a child process (pickle)
        return (type(self), (self.message, self.source, self.key))

    def one_line(self) -> str:
        parts = [cut(p, 200) for p in (self.source, self.key) if p]
        line = escape_text(": ".join(parts + [str(self.message)]))
        return line if len(line) <= MAX_LINE_CHARS else line[:MAX_LINE_CHARS] + "..."


class InputErrors(WorkbenchError):
    """Several input problems found at once (validation reports all of them)."""

    def __init__(self, errors: list[InputError]):
        self.errors = list(errors)
        super().__init__("\n".join(self.lines()))

    def __reduce__(self):
        return (type(self), (self.errors,))

    def lines(self, limit: int = MAX_ERRORS) -> list[str]:
        """One line per problem, capped at ``limit`` (then ``... and N more problems``)."""
        out = [e.one_line() for e in self.errors[:limit]]
        if len(self.errors) > limit:
            out.append(f"... and {len(self.errors) - limit} more problems")
        return out


class SolverError(WorkbenchError):
    """A numerical solver did not converge under the settings given (exit code 2): the message
    names the solver, what was measured and the settings to change. Not a verification verdict:
    a verdict needs an answer to judge."""


class Cancelled(WorkbenchError):
    """A long computation was cancelled through its ``cancel`` callback."""
