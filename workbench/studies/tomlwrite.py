"""A small TOML writer for study files (the standard library only reads TOML).

Writes plain data (dict, list, str, int, float, bool) in a diff-friendly layout: scalars first,
then sub-tables as ``[a.b]`` headers, lists of tables as ``[[a]]``. Optional comments: a mapping
from a dotted key path to comment lines written above the key (or above a table header).
Floats are written with :func:`repr`, which round-trips exactly.
"""

from __future__ import annotations

import json
import math
import re
from typing import Mapping

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def key(k: str) -> str:
    return k if _BARE.match(k) else value(k)


def value(v) -> str:
    """One TOML value (inline)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        r = repr(v)
        return r if any(c in r for c in ".en") else r + ".0"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table_list(v) -> bool:
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, Mapping) for x in v)


def dumps(data: Mapping, comments: Mapping[str, list[str]] | None = None,
          header: list[str] | None = None) -> str:
    """TOML text of ``data``.

    Parameters
    ----------
    data : mapping
        Plain data; nested mappings become tables.
    comments : mapping of str to list of str, optional
        Comment lines (without ``#``) keyed by dotted path (``analyses.workspace.grid``);
        list-of-table entries use the path of the list (``robots``).
    header : list of str, optional
        Comment lines at the top of the file.
    """
    comments = comments or {}
    out: list[str] = [f"# {h}" if h else "#" for h in (header or [])]

    def com(path: str, indent="", quiet=False):
        if quiet:
            return
        for line in comments.get(path, ()):
            out.append(f"{indent}# {line}" if line else f"{indent}#")

    def table(d: Mapping, parts: tuple, quiet=False):
        for k, v in d.items():
            if isinstance(v, Mapping) or _is_table_list(v):
                continue
            com(".".join(parts + (k,)), quiet=quiet)
            out.append(f"{key(k)} = {value(v)}")
        for k, v in d.items():
            p = ".".join(parts + (k,))
            hdr = ".".join(key(x) for x in parts + (k,))
            if isinstance(v, Mapping):
                scalars = any(not isinstance(x, Mapping) and not _is_table_list(x) for x in v.values())
                if scalars or not v or p in comments:
                    out.append("")
                    com(p, quiet=quiet)
                    out.append(f"[{hdr}]")
                table(v, parts + (k,), quiet)
            elif _is_table_list(v):
                for i, item in enumerate(v):
                    out.append("")
                    com(p, quiet=quiet or i > 0)
                    out.append(f"[[{hdr}]]")
                    table(item, parts + (k,), quiet or i > 0)

    table(data, ())
    text = "\n".join(out).strip("\n") + "\n"
    return re.sub(r"\n{3,}", "\n\n", text)
