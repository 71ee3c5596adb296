"""TOML for study files: a writer of whole files and an editor of files people wrote.

:func:`dumps` writes plain data (dict, list, str, int, float, bool) in a diff-friendly layout:
scalars first, then sub-tables as ``[a.b]`` headers, lists of tables as ``[[a]]``. Optional
comments: a mapping from a dotted key path to comment lines written above the key (or above a
table header). Floats are written with :func:`repr`, which round-trips exactly. It writes new
files: templates, a new study with every setting documented.

:func:`edit` changes a file someone wrote: only the values that differ between two tables,
through tomlkit, so that the file's comments, order and layout stay as written.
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


# --- editing a file in place ---------------------------------------------------------------------
class CannotEdit(ValueError):
    """The text does not match the table it was read into (so a change cannot be placed)."""


_MISSING = object()


def same(a, b) -> bool:
    """Whether two plain values are the same setting: numbers by value (``1 == 1.0``), a bool
    only equal to a bool, sequences and mappings element by element, NaN equal to NaN."""
    if isinstance(a, bool) or isinstance(b, bool):
        return isinstance(a, bool) and isinstance(b, bool) and a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return a == b or (a != a and b != b)
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def edit(text: str, old: Mapping, new: Mapping, list_keys: Mapping[str, str] | None = None) -> str:
    """TOML text ``text`` (read into the table ``old``) with the changes from ``old`` to ``new``,
    and nothing else changed: comments, order, layout and the values not edited stay as
    written (tomlkit keeps them).

    - A changed value is replaced where it stands (its comment at the end of the line stays).
    - A key that ``old`` has but the text does not (a default filled in when the file was read)
      is written only when its value changed; a new table then holds only the changed keys.
    - A new key goes into its table after the table's last key (before comments that introduce
      what follows after a blank line); a new table after the last table of its parent; a new
      element of an array of tables after its last element.
    - A key that ``new`` no longer has is removed with its own comment lines: those directly
      above it (unless they open its table, which they then describe) and those continuing its
      end-of-line comment below it; a table whose last key is removed that way goes too.
    - Arrays of tables are matched element by element through the field named in
      ``list_keys`` (``{"robots": "key"}``) when every element has a distinct one (an element
      whose key changed stays where it is), else by position; new elements come last.

    Raises
    ------
    CannotEdit
        An array of tables of ``old`` has another length than in the text, or ``new`` reorders
        its elements or puts one between others.
    """
    import tomlkit

    doc = tomlkit.parse(text)
    _edit_table(doc, old, new, dict(list_keys or {"robots": "key"}), root=True)
    return doc.as_string()


def _container(tbl):
    """The tomlkit Container of a document or table (None for inline tables and proxies)."""
    from tomlkit.container import Container
    from tomlkit.items import Table
    if isinstance(tbl, Container):
        return tbl
    if isinstance(tbl, Table):
        return tbl.value
    return None


def _is_subtable(item) -> bool:
    from tomlkit.items import AoT, Table
    return isinstance(item, (Table, AoT))


def _edit_table(tbl, old: Mapping, new: Mapping, list_keys, root=False) -> None:
    from tomlkit.items import AoT, InlineTable, Table
    for k, nv in new.items():
        ov = old.get(k, _MISSING) if isinstance(old, Mapping) else _MISSING
        if ov is not _MISSING and same(ov, nv):
            continue
        if k in tbl:
            cur = tbl[k]
            if isinstance(nv, Mapping) and isinstance(cur, (Table, InlineTable, Mapping)) \
                    and not isinstance(cur, AoT):
                _edit_table(cur, ov if isinstance(ov, Mapping) else {}, nv, list_keys)
                if not nv and isinstance(ov, Mapping) and ov and not len(cur):
                    _remove(tbl, k, root)          # its last key removed: the table goes
            elif _is_table_list(nv) and isinstance(cur, AoT):
                _edit_aot(cur, ov if _is_table_list(ov) else [], nv, list_keys.get(k))
            else:
                _set(tbl, k, nv)
        else:
            value = _changes(ov, nv) if isinstance(ov, Mapping) and isinstance(nv, Mapping) \
                else _without_empty(nv)
            if value is not _MISSING:
                _add(tbl, k, value)
    if isinstance(old, Mapping):
        for k in old:
            if k not in new and k in tbl:
                _remove(tbl, k, root)


def _changes(old: Mapping, new: Mapping):
    """The part of ``new`` that differs from ``old`` (nested tables: their changed keys only);
    ``_MISSING`` when nothing differs."""
    out = {}
    for k, v in new.items():
        o = old.get(k, _MISSING)
        if o is not _MISSING and same(o, v):
            continue
        c = _changes(o, v) if isinstance(o, Mapping) and isinstance(v, Mapping) else _without_empty(v)
        if c is not _MISSING:
            out[k] = c
    return out if out else _MISSING


def _without_empty(v):
    """``v`` without its empty tables (an empty ``overrides`` says nothing); ``_MISSING``
    for an empty table."""
    if isinstance(v, Mapping):
        out = {k: x for k, x in ((k, _without_empty(x)) for k, x in v.items()) if x is not _MISSING}
        return out if out else _MISSING
    if _is_table_list(v):
        return [x if x is not _MISSING else {} for x in (_without_empty(t) for t in v)]
    return v


def _item(value):
    import tomlkit
    if isinstance(value, tuple):
        value = list(value)
    if isinstance(value, list) and value and all(isinstance(x, (list, tuple)) for x in value):
        value = [list(x) for x in value]
    return tomlkit.item(value)


def _set(tbl, k, value) -> None:
    """Replace a value where it stands (tomlkit keeps its indent and end-of-line comment); the
    comment stays in its column when the new value leaves room for it."""
    old = tbl[k]
    tbl[k] = _item(value)
    trivia_old, new = getattr(old, "trivia", None), tbl[k]
    trivia_new = getattr(new, "trivia", None)
    if trivia_old is not None and trivia_new is not None and trivia_old.comment:
        col = len(old.as_string()) + len(trivia_old.comment_ws)
        trivia_new.comment_ws = " " * max(1, col - len(new.as_string()))


def _index(container, k) -> int:
    for i, (key, _) in enumerate(container.body):
        if key is not None and key.key == k:
            return i
    raise KeyError(k)


def _is_comment(item) -> bool:
    from tomlkit.items import Comment
    return isinstance(item, Comment)


def _is_blank(item) -> bool:
    from tomlkit.items import Null, Whitespace
    return isinstance(item, (Whitespace, Null))


def _continuation_end(body, i) -> int:
    """Index after key ``i`` and the indented comment lines that continue its comment."""
    j = i + 1
    while j < len(body) and body[j][0] is None and _is_comment(body[j][1]) \
            and body[j][1].trivia.indent.strip(" \t") == "" and body[j][1].trivia.indent:
        j += 1
    return j


def _tail_start(body) -> int:
    """Where a container's trailing comments begin: after its last key (and the comment lines
    continuing it), at the first blank line. ``len(body)`` when there is none."""
    last = max((i for i, (k, _) in enumerate(body) if k is not None), default=-1)
    j = _continuation_end(body, last) if last >= 0 else 0
    while j < len(body) and body[j][0] is None and not _is_blank(body[j][1]):
        j += 1
    return j


def _add(tbl, k, value) -> None:
    """Add a key (a value, a table or an array of tables) where a person would write it."""
    from tomlkit.items import AoT, Table
    c = _container(tbl)
    if c is None:                                  # inline table, out-of-order table
        tbl[k] = _item(value)
        return
    body = c.body
    if isinstance(value, Mapping) or _is_table_list(value):
        item = _table_item(value)
        if isinstance(item, Table):
            item.trivia.indent = "\n"
        elif isinstance(item, AoT) and len(item.body):
            item.body[0].trivia.indent = "\n"
        # after the last table of this parent; the comments that end the table before it
        # (after a blank line: they introduce what follows) move after the new one
        prev = [it for key, it in body if key is not None and _is_subtable(it)]
        tail = _take_tail(_deepest_last(prev[-1]) if prev else tbl)
        c.append(k, item)
        dest = _container(_deepest_last(item))
        for t in tail:
            dest.append(None, t)
        return
    item = _item(value)
    subs = [i for i, (key, it) in enumerate(body) if key is not None and _is_subtable(it)]
    plain = [i for i, (key, it) in enumerate(body) if key is not None and not _is_subtable(it)
             and (not subs or i < subs[0])]
    if plain:
        at = _continuation_end(body, plain[-1])
    elif subs:
        at = subs[0]
    else:
        at = _tail_start(body)
    if at >= len(body):
        c.append(k, item)
    else:
        c._insert_at(at, k, item)          # tomlkit's positional insert (private, pinned 0.15)


def _table_item(value):
    """A tomlkit table (or array of tables) of plain data, sub-tables as ``[a.b]`` headers."""
    import tomlkit
    if _is_table_list(value):
        aot = tomlkit.aot()
        for t in value:
            aot.append(_table_item(t))
        return aot
    only_tables = value and all(isinstance(v, Mapping) for v in value.values())
    t = tomlkit.table(is_super_table=bool(only_tables))
    for k, v in value.items():
        t.append(k, _table_item(v) if isinstance(v, Mapping) or _is_table_list(v) else _item(v))
    return t


def _deepest_last(item):
    """The table whose body is rendered last in ``item`` (its last sub-table, recursively)."""
    from tomlkit.items import AoT
    while True:
        if isinstance(item, AoT):
            if not len(item.body):
                return item
            item = item.body[-1]
            continue
        c = _container(item)
        if c is None:
            return item
        subs = [it for key, it in c.body if key is not None and _is_subtable(it)]
        if not subs:
            return item
        item = subs[-1]


def _take_tail(tbl) -> list:
    """Remove and return the trailing comments of a table (see :func:`_tail_start`)."""
    from tomlkit.items import Null
    c = _container(tbl)
    if c is None:
        return []
    body = c.body
    start = _tail_start(body)
    out = [it for _, it in body[start:] if not isinstance(it, Null)]
    for i in range(start, len(body)):
        body[i] = (None, Null())
    return out


def _remove(tbl, k, root=False) -> None:
    """Remove a key with its own comment lines (those directly above it, unless they open
    its table, and those continuing its end-of-line comment)."""
    from tomlkit.items import Null
    c = _container(tbl)
    if c is None:
        del tbl[k]
        return
    body = c.body
    i = _index(c, k)
    if not _is_subtable(body[i][1]):
        end = _continuation_end(body, i)
        for j in range(i + 1, end):
            body[j] = (None, Null())
        # the comment lines directly above it are its own, unless they open the table (or
        # the file): those describe the table
        j = i - 1
        while j >= 0 and body[j][0] is None and _is_comment(body[j][1]):
            j -= 1
        if j >= 0 and not root:
            for m in range(j + 1, i):
                body[m] = (None, Null())
    c.remove(k)


def _edit_aot(aot, old: list, new: list, key_field: str | None) -> None:
    """Edit an array of tables: elements matched by ``key_field`` (else by position), edited
    in place, removed, or appended after the last one."""
    if len(aot.body) != len(old):
        raise CannotEdit(f"the file has {len(aot.body)} tables where {len(old)} were read")

    def keys(lst):
        ks = [t.get(key_field) if isinstance(t, Mapping) else None for t in lst]
        return ks if key_field and None not in ks and len(set(ks)) == len(ks) else None

    ko, kn = keys(old), keys(new)
    if ko is not None and kn is not None:
        pairs = [(ko.index(k), j) for j, k in enumerate(kn) if k in ko]
        # an element whose key changed stays where it is
        left_old = {i for i in range(len(old))} - {i for i, _ in pairs}
        left_new = {j for j in range(len(new))} - {j for _, j in pairs}
        pairs = sorted(pairs + [(i, i) for i in left_old & left_new], key=lambda p: p[1])
    else:
        pairs = [(i, i) for i in range(min(len(old), len(new)))]
    if [i for i, _ in pairs] != sorted(i for i, _ in pairs) or \
            any(j != n for n, (_, j) in enumerate(pairs)):
        raise CannotEdit("the tables were reordered or inserted between others")
    kept = {i for i, _ in pairs}
    for i, j in pairs:
        _edit_table(aot.body[i], old[i], new[j], {})
    for i in sorted(set(range(len(old))) - kept, reverse=True):
        del aot[i]
    matched = {j for _, j in pairs}
    for j, t in enumerate(new):
        if j in matched:
            continue
        tail = _take_tail(_deepest_last(aot.body[-1])) if len(aot.body) else []
        v = _without_empty(t)
        item = _table_item(v if v is not _MISSING else {})
        item.trivia.indent = "\n"
        aot.append(item)
        dest = _container(_deepest_last(aot.body[-1]))
        for x in tail:
            dest.append(None, x)
