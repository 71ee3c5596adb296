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
import functools
from pathlib import Path

from workbench.errors import InputError, InputErrors

BUNDLED = ("orthoglide", "1prrr-2prpar")


def default_study(robots=BUNDLED) -> dict:
    """A new study comparing ``robots`` with every analysis at its defaults (a copy of the
    table built once per robot list: the window and its study panel each start from it, and
    building it parses and checks the study, about 0.12 s)."""
    return copy.deepcopy(_default_table(tuple(robots)))


@functools.lru_cache(maxsize=8)
def _default_table(robots: tuple) -> dict:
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


def save_study_table(table: dict, path, original: tuple[str, dict] | None = None
                     ) -> tuple[Path, str]:
    """Write a study table to ``path`` atomically (a temporary file renamed into place).

    Parameters
    ----------
    table : dict
        The study as the panels hold it.
    path : str or Path
    original : (str, dict), optional
        The text of the study file as it was read (or last saved) and the table the panels
        held then. Given, the file is that text with only the values edited since changed
        (:func:`workbench.studies.tomlwrite.edit`): the engineer's comments, order and layout
        stay, and settings the file does not write keep taking their defaults. A valid study
        is read back and must give the same study, else it is written in full.

    Returns
    -------
    path : Path
    how : str
        ``"edited"`` (in place), ``"unchanged"`` (nothing edited: the text as it was),
        ``"full"`` (a valid study with every field, defaults included, and its documentation
        in comments, as ``workbench new-study`` writes: a new study, or a file of an older
        schema version, which is migrated), ``"as is"`` (an invalid study without a file
        behind it: its table as it is; the panel shows its problems).
    """
    import tomllib

    from workbench.fileio import write_atomic
    from workbench.studies import tomlwrite
    from workbench.studies.migrations import STUDY_SCHEMA_VERSION
    from workbench.studies.study import dumps_study

    path = Path(path)
    base = path.resolve().parent
    try:
        study = parse_study(table, str(path), base)
    except (InputError, InputErrors):
        study = None
    text = None
    if original is not None:
        src, old = original
        try:
            version = tomllib.loads(src).get("schema_version")
        except tomllib.TOMLDecodeError:
            version = None
        if version == STUDY_SCHEMA_VERSION:
            from tomlkit.exceptions import TOMLKitError
            try:
                text = tomlwrite.edit(src, old, table)
            except (tomlwrite.CannotEdit, TOMLKitError, KeyError, TypeError, ValueError):
                text = None                    # a text tomlkit cannot edit: written in full
            if text is not None and study is not None and not _reads_back(text, study, path):
                text = None
    if text is not None:
        how = "unchanged" if text == original[0] else "edited"
    elif study is not None:
        text, how = dumps_study(study), "full"
    else:
        text, how = dumps_table(table), "as is"
    write_atomic(path, text)
    return path, how


def _reads_back(text: str, study, path: Path) -> bool:
    """Whether a study text validates to the same study (every field) as ``study``."""
    import tomllib

    from workbench.studies import tomlwrite
    from workbench.studies.study import parse_study as _parse
    try:
        again = _parse(tomllib.loads(text), str(path), path.resolve().parent,
                       check_reachability=False)
    except (InputError, InputErrors, tomllib.TOMLDecodeError):
        return False
    return tomlwrite.same(again.to_dict(), study.to_dict())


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
    if kind == "report":
        from workbench.studies.study import ReportSettings
        return ReportSettings
    if kind == "limits":
        from workbench.studies.budget import LimitsSettings
        return LimitsSettings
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


#: the top-level study tables that are settings sections (with defaults)
SECTIONS = ("report", "limits", "mass_matching")


def section_defaults(section: tuple) -> dict | None:
    """The default settings (file layout) of a settings section, ``("analyses", kind)`` or
    ``("report",)``, ``("limits",)``, ``("mass_matching",)``; None for anything else."""
    section = tuple(section)
    if len(section) == 2 and section[0] == "analyses":
        cls = _section_class(section[1]) if section[1] != "mass_matching" else None
    elif len(section) == 1 and section[0] in SECTIONS:
        cls = _section_class(section[0])
    else:
        return None
    if cls is None:
        return None
    from workbench.settings import defaults_table
    return defaults_table(cls)


def resettable(path) -> bool:
    """Whether a key path can be taken back to its default: a setting of an analysis (not its
    ``enabled`` flag) or of the report, limits and mass matching sections (the default then
    applies), or a robot's override (the robot file's value then applies)."""
    p = tuple(path)
    if len(p) >= 5 and p[0] == "robots" and p[2] == "overrides":
        return True
    if len(p) == 3 and p[0] == "analyses" and p[2] != "enabled":
        d = section_defaults(p[:2])
        return d is not None and p[2] in d
    if len(p) == 2 and p[0] in SECTIONS:
        d = section_defaults(p[:1])
        return d is not None and p[1] in d
    return False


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
