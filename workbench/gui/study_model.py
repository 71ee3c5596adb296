"""Qt-free glue between the GUI and study files: load, validate, save, build the robots.

The GUI edits a study as a plain table in the file layout (schema version 1)::

    {"schema_version": 1, "name": ..., "robots": [{"key", "robot", "overrides"}],
     "analyses": {"workspace": {...}, "maps": {...}, "trajectory": {...}, ...}, "report": {...}}

and hands it to :mod:`workbench.studies` (the same code as the CLI) for validation, saving and
running. The studies package is imported when used, so the GUI keeps working (with
robot-level validation only) in an installation where it is missing.
"""

from __future__ import annotations

import copy
from pathlib import Path

from workbench.errors import InputError, InputErrors

BUNDLED = ("orthoglide", "1prrr-2prpar")


def default_study(robots=BUNDLED) -> dict:
    """A new study comparing ``robots`` with every analysis at its defaults."""
    from workbench.studies.study import default_study as _default
    return _default(list(robots), name="comparison").to_dict()


def load_study_table(path) -> tuple[dict, list[InputError]]:
    """Read a study file into its table, and every problem found.

    A valid file comes back complete (every setting, defaults included, migrated to the current
    schema); an invalid one comes back as written, with its problems, so that the panel can
    show the problems next to the values.
    """
    from workbench.studies.study import load_study, read_study_table

    path = Path(path)
    try:
        return load_study(path).to_dict(), []
    except InputErrors as exc:
        errors = list(exc.errors)
    except InputError as exc:
        errors = [exc]
    try:
        table, _, _ = read_study_table(path)
    except InputError as exc:
        raise InputErrors([exc]) from None
    return table, errors


def parse_study(table: dict, source: str = "<gui>", base_dir=None):
    """Validated :class:`workbench.studies.study.Study` from a table (raises InputErrors)."""
    from workbench.studies.study import parse_study as _parse
    return _parse(copy.deepcopy(table), source=source,
                  base_dir=Path(base_dir) if base_dir is not None else None)


def validate_table(table: dict, source: str = "<gui>", base_dir=None) -> list[InputError]:
    """Every problem of a study table, as one-line :class:`InputError` (empty when valid)."""
    try:
        parse_study(table, source, base_dir)
    except InputErrors as exc:
        return list(exc.errors)
    except InputError as exc:
        return [exc]
    return []


def build_robots(table: dict, base_dir=None):
    """The robots of a study table with their overrides.

    Returns
    -------
    robots : list of (key, ParallelRobot)
    errors : list of InputError
        Robots that failed are left out; their problems are here, keyed ``robots[i]...``.
    """
    from workbench.robots import build_robot, load_description

    matching = None
    if isinstance(table.get("mass_matching"), dict):    # the robots a run of it would have
        try:
            from workbench.studies import mass_matching
        except ImportError:
            mass_matching = None
        if mass_matching is not None:
            matching, _ = mass_matching.parse(table["mass_matching"], "study")
    robots, errors = [], []
    for i, entry in enumerate(table.get("robots", [])):
        if not isinstance(entry, dict) or "robot" not in entry:
            errors.append(InputError("expected a table with 'robot'", "study", f"robots[{i}]"))
            continue
        try:
            d = load_description(entry["robot"], entry.get("overrides") or None,
                                base_dir=base_dir)
            if matching is not None:
                scaled, problems = mass_matching.match_mass(d, matching.total, "study",
                                                            str(entry.get("key", f"r{i}")))
                if problems:          # shown as described; validation names the key
                    errors.extend(problems)
                else:
                    d = scaled
            r = build_robot(d)
        except InputErrors as exc:
            errors += [InputError(e.message, e.source, f"robots[{i}].{e.key}" if e.key else
                                  f"robots[{i}]") for e in exc.errors]
            continue
        except InputError as exc:
            errors.append(InputError(exc.message, exc.source,
                                     f"robots[{i}].{exc.key}" if exc.key else f"robots[{i}]"))
            continue
        robots.append((entry.get("key", f"r{i}"), r))
    return robots, errors


def dumps_table(table: dict) -> str:
    """TOML text of a study table: written by the studies package as the CLI writes it (every
    field, documented) when the table is valid, else as it is (the panel shows its problems)."""
    from workbench.studies.study import dumps_study
    from workbench.studies.tomlwrite import dumps
    try:
        return dumps_study(parse_study(table))
    except (InputError, InputErrors):
        return dumps(table)


def save_study_table(table: dict, path) -> Path:
    """Write a study table to ``path`` atomically: a valid study by
    :func:`workbench.studies.study.save_study`, an invalid one as it is."""
    from workbench.fileio import write_atomic
    from workbench.studies.study import save_study

    path = Path(path)
    try:
        return save_study(parse_study(table, str(path), path.resolve().parent), path)
    except (InputError, InputErrors):
        write_atomic(path, dumps_table(table))
        return path


#: what the study panel calls the top-level keys and the analyses
WORDS = {"schema_version": "file format version", "kind": "file kind", "name": "study name",
         "description": "description", "report": "report", "robots": "robots",
         "analyses": "analyses", "workspace": "workspace", "maps": "conditioning maps",
         "trajectory": "trajectory", "dynamics": "dynamics (closed form)",
         "pinocchio": "check with Pinocchio", "pybullet": "check with PyBullet",
         "enabled": "enabled", "formats": "report formats", "mass_matching": "mass matching"}


def _section_class(kind: str):
    """The settings dataclass of an analysis kind, or of a top-level study section."""
    if kind == "mass_matching":
        from workbench.studies.mass_matching import MassMatchingSettings
        return MassMatchingSettings
    from workbench.studies.registry import ANALYSES

    a = ANALYSES.get(kind)
    return None if a is None else a.settings_class()


def setting_words(kind: str) -> dict:
    """``{setting: (label in words with its unit, the setting's one-sentence doc)}`` of an
    analysis kind (or of the ``mass_matching`` section), from its settings dataclass (the same
    metadata as the templates and the schema)."""
    from workbench.settings import settings_docs

    cls = _section_class(kind)
    if cls is None:
        return {}
    out = {}
    for name, doc, unit, _ in settings_docs(cls):
        words = name.replace("_", " ")
        out[name] = (f"{words} ({unit})" if unit not in ("", "1") else words, doc)
    return out


def write_child_study(table: dict, folder, base_dir=None, stem: str = "study") -> Path:
    """Write a study table for a child ``workbench run``: robot files named by a path
    relative to the study's folder are made absolute (the child reads the file from
    ``folder``), bundled names stay as they are. Returns the file written."""
    from workbench.robots.description import resolve_robot_path

    table = copy.deepcopy(table)
    for entry in table.get("robots", []) or []:
        if not isinstance(entry, dict) or not isinstance(entry.get("robot"), str):
            continue
        ref = entry["robot"]
        try:
            p = resolve_robot_path(ref, Path(base_dir) if base_dir is not None else None)
        except InputError:
            continue                           # the child reports it, as the CLI would
        if ("/" in ref or ref.endswith(".toml")) or not Path(ref).name == ref:
            entry["robot"] = str(p.resolve())
        elif base_dir is not None and (Path(base_dir) / ref).is_file():
            entry["robot"] = str(p.resolve())
    path = Path(folder) / f"{stem}.toml"
    path.write_text(dumps_table(table), encoding="utf-8")
    return path
