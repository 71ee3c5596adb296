"""Reading TOML files that may hold anything: every byte sequence gives a table or one-line errors.

:func:`loads` is the one reader of robot and study files. Before and after :mod:`tomllib` it
checks what a hostile or careless file can do to the programs that read it:

* size (:data:`MAX_BYTES`): a 50 MB file is refused before it is decoded;
* encoding: binary data (NUL bytes), UTF-16/UTF-32 (byte-order marks) and invalid UTF-8 are
  named, with the line of the first bad byte; a UTF-8 byte-order mark is accepted;
* nesting depth (:data:`MAX_DEPTH` tables or arrays inside each other): checked on the text
  before parsing, so that ``[[[[...` 20 000 deep never reaches a recursive parser;
* numbers: integers beyond 64 bits and floats that are NaN or infinite are refused, with the key;
* strings longer than :data:`MAX_STRING` characters and more than :data:`MAX_ITEMS` values.

Every problem is an :class:`~workbench.errors.InputError` naming the file (and the key path
when there is one); :func:`loads` raises :class:`~workbench.errors.InputErrors` (capped, see
:mod:`workbench.errors`).
"""

from __future__ import annotations

import copy
import hashlib
import math
import tomllib
from pathlib import Path

from workbench.errors import InputError, InputErrors

#: Largest file read, bytes (the bundled files are a few kB).
MAX_BYTES = 1 << 20
#: Deepest nesting of tables and arrays.
MAX_DEPTH = 24
#: Longest string value, characters.
MAX_STRING = 10_000
#: Most values (table entries plus array items) in one file.
MAX_ITEMS = 100_000
_INT64 = (1 << 63) - 1


def _line_of(raw: bytes, pos: int) -> int:
    return raw.count(b"\n", 0, pos) + 1


def decode(raw: bytes, source: str) -> str:
    """UTF-8 text of a file, or a one-line InputError saying what the bytes are."""
    if len(raw) > MAX_BYTES:
        raise InputError(f"file too large: {len(raw)} bytes (at most {MAX_BYTES} bytes for a "
                         "robot or study file)", source)
    for bom, name in ((b"\xff\xfe\x00\x00", "UTF-32"), (b"\x00\x00\xfe\xff", "UTF-32"),
                      (b"\xff\xfe", "UTF-16"), (b"\xfe\xff", "UTF-16")):
        if raw.startswith(bom):
            raise InputError(f"the file is {name} text; save it as UTF-8", source)
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise InputError(f"not a text file (a NUL byte on line {_line_of(raw, nul)}); expected "
                         "TOML in UTF-8", source)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"invalid TOML: the file is not UTF-8 text (byte 0x{raw[exc.start]:02x} "
                         f"on line {_line_of(raw, exc.start)})", source) from None


def nesting_depth(text: str, limit: int = MAX_DEPTH) -> tuple[int, int]:
    """Deepest bracket nesting of TOML values in ``text`` (strings and comments skipped),
    stopping at ``limit + 1``. Returns (depth, line where the limit was passed or 0).

    Table headers (``[a.b]``, ``[[a]]``) are not nesting: their depth is counted from the
    dotted key length by the check on the parsed data.
    """
    depth = best = 0
    line = 1
    i, n = 0, len(text)
    at_line_start = True
    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
            at_line_start = True
            i += 1
            continue
        if c in " \t\r":
            i += 1
            continue
        if c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if c in "\"'":
            q3 = text[i:i + 3]
            if q3 in ('"""', "'''"):
                j = text.find(q3, i + 3)
                while c == '"' and j > 0 and _escaped(text, j):
                    j = text.find(q3, j + 1)
                line += text.count("\n", i, n if j < 0 else j)
                i = n if j < 0 else j + 3
            else:
                j = i + 1
                while j < n and text[j] != c and text[j] != "\n":
                    j += 2 if (c == '"' and text[j] == "\\") else 1
                i = j + 1
            at_line_start = False
            continue
        if at_line_start and c == "[" and depth == 0:   # a table header: skip the line's header
            j = text.find("]", i)
            i = n if j < 0 else j + 1
            while i < n and text[i] == "]":
                i += 1
            at_line_start = False
            continue
        at_line_start = False
        if c in "[{":
            depth += 1
            if depth > best:
                best = depth
                if best > limit:
                    return best, line
        elif c in "]}":
            depth = max(0, depth - 1)
        i += 1
    return best, 0


def _escaped(text: str, j: int) -> bool:
    k, b = j - 1, 0
    while k >= 0 and text[k] == "\\":
        b += 1
        k -= 1
    return b % 2 == 1


def check_values(data, source: str, errors: list[InputError]) -> None:
    """Walk parsed TOML iteratively: depth, integer range, finite floats, string length, count."""
    stack = [(data, "", 0)]
    count = 0
    while stack:
        node, path, depth = stack.pop()
        count += 1
        if count > MAX_ITEMS:
            errors.append(InputError(f"more than {MAX_ITEMS} values in one file", source))
            return
        if depth > MAX_DEPTH:
            errors.append(InputError(f"tables and arrays nested more than {MAX_DEPTH} deep",
                                     source, path or None))
            continue
        if isinstance(node, dict):
            for k, v in node.items():
                stack.append((v, f"{path}.{k}" if path else str(k), depth + 1))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                stack.append((v, f"{path}[{i}]", depth + 1))
        elif isinstance(node, bool):
            continue
        elif isinstance(node, int):
            if not -_INT64 - 1 <= node <= _INT64:
                errors.append(InputError("expected an integer that fits in 64 bits, got one of "
                                         f"{len(str(abs(node)))} digits", source, path))
        elif isinstance(node, float):
            if not math.isfinite(node):
                errors.append(InputError(f"expected a finite number, got {node!r}", source, path))
        elif isinstance(node, str):
            if len(node) > MAX_STRING:
                errors.append(InputError(f"string of {len(node)} characters (at most "
                                         f"{MAX_STRING})", source, path))


_PARSED: dict = {}       # (sha256 of the bytes) -> table, for files read again and again


def loads(raw: bytes, source: str) -> dict:
    """Parse the bytes of a TOML file, checked as described in the module docstring.

    Tables of bytes that parsed cleanly before are returned as fresh deep copies (the same robot
    file is read by every study that names it; the pure-Python parser costs ~30 ms a file).

    Raises
    ------
    InputErrors
        One line per problem, each naming ``source``.
    """
    key = hashlib.sha256(raw).digest() if len(raw) <= (1 << 20) else None
    hit = _PARSED.get(key) if key is not None else None
    if hit is not None:
        return copy.deepcopy(hit)
    data = _loads(raw, source)
    if key is not None:
        if len(_PARSED) >= 128:
            _PARSED.clear()
        _PARSED[key] = copy.deepcopy(data)
    return data


def _loads(raw: bytes, source: str) -> dict:
    try:
        text = decode(raw, source)
        depth, line = nesting_depth(text)
        if line:
            raise InputError(f"values nested more than {MAX_DEPTH} deep (line {line})", source)
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"invalid TOML: {exc}", source) from None
        except RecursionError:
            raise InputError(f"values nested too deep (at most {MAX_DEPTH})", source) from None
    except InputError as exc:
        raise InputErrors([exc]) from None
    errors: list[InputError] = []
    check_values(data, source, errors)
    if errors:
        raise InputErrors(errors)
    return data


def load(path: str | Path, source: str | None = None, what: str = "file") -> tuple[dict, bytes]:
    """Read and parse a TOML file. Returns (table, raw bytes); problems as InputErrors."""
    path = Path(path)
    source = source or str(path)
    try:
        if path.is_dir():
            raise InputError(f"is a folder, expected a {what}", source)
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise InputError(f"file too large: {size} bytes (at most {MAX_BYTES} bytes for a "
                             "robot or study file)", source)
        with open(path, "rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except InputError as exc:
        raise InputErrors([exc]) from None
    except OSError as exc:
        raise InputErrors([InputError(f"cannot read {what}: {exc.strerror or exc}",
                                      source)]) from None
    return loads(raw, source), raw
