"""Study file schema versions: step-by-step migration of older files, refusal of newer ones.

``MIGRATIONS[n]`` turns a version-``n`` table into a version-``n + 1`` table. A file is read by
applying every step from its version up to :data:`STUDY_SCHEMA_VERSION`; the result is then
validated like any current file. Add a step (and bump the version) whenever the format changes
in a way older files would not satisfy; never edit an existing step.
"""

from __future__ import annotations

import copy
from typing import Callable

from workbench.errors import InputError

#: The newest study file schema this version reads and writes.
STUDY_SCHEMA_VERSION = 1

#: The analysis tables of version 0 (they lived at the top level).
_V0_ANALYSES = ("workspace", "maps", "trajectory", "dynamics", "pinocchio", "pybullet")


def _v0_to_v1(data: dict) -> dict:
    """Version 0 (early drafts): ``[[robot]]`` with ``id``/``file``, analyses at the top level.

    Version 0 wrote::

        schema_version = 0
        [[robot]]
        id = "og"
        file = "orthoglide"
        [workspace]
        grid = 0.01

    Version 1 names the list ``robots`` (``key``, ``robot``, ``overrides``) and nests the analysis
    tables under ``[analyses]``.
    """
    out = {k: v for k, v in data.items() if k not in ("robot",) + _V0_ANALYSES}
    robots = []
    for r in data.get("robot", []):
        if isinstance(r, dict):
            r = dict(r)
            entry = {}
            if "id" in r:
                entry["key"] = r.pop("id")
            if "file" in r:
                entry["robot"] = r.pop("file")
            entry.update(r)
            robots.append(entry)
        else:
            robots.append(r)
    if "robot" in data:
        out["robots"] = robots
    analyses = {k: data[k] for k in _V0_ANALYSES if k in data}
    if analyses:
        out["analyses"] = analyses
    out["schema_version"] = 1
    return out


MIGRATIONS: dict[int, Callable[[dict], dict]] = {0: _v0_to_v1}


def migrate(data: dict, source: str | None = None) -> tuple[dict, list[InputError]]:
    """Bring a parsed study table to :data:`STUDY_SCHEMA_VERSION`.

    Returns
    -------
    data : dict
        The migrated table (a copy; the input is not modified).
    errors : list of InputError
        A missing, malformed or newer ``schema_version`` (then ``data`` is returned unchanged).
    """
    sv = data.get("schema_version")
    if sv is None:
        return data, [InputError(f"missing (expected an integer, at most {STUDY_SCHEMA_VERSION})",
                                 source, "schema_version")]
    if isinstance(sv, bool) or not isinstance(sv, int):
        return data, [InputError(f"expected an integer, got {sv!r}", source, "schema_version")]
    if sv > STUDY_SCHEMA_VERSION:
        return data, [InputError(
            f"study file version {sv} is newer than this workbench reads "
            f"(at most {STUDY_SCHEMA_VERSION}); upgrade the workbench", source, "schema_version")]
    if sv < min(MIGRATIONS, default=STUDY_SCHEMA_VERSION):
        return data, [InputError(f"unsupported old version {sv} (oldest readable: "
                                 f"{min(MIGRATIONS)})", source, "schema_version")]
    out = copy.deepcopy(data)
    for v in range(sv, STUDY_SCHEMA_VERSION):
        out = MIGRATIONS[v](out)
        out["schema_version"] = v + 1
    return out, []
