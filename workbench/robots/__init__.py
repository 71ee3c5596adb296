"""Robot descriptions and architecture models."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

from workbench.robots.base import ParallelRobot
from workbench.robots.description import (BodyInertia, RobotDescription, bundled_names,
                                          merge_overrides, parse_robot, read_toml,
                                          resolve_robot_path)
from workbench.robots.physical import check_description
from workbench.robots.registry import leg_type, leg_types


def load_description(path_or_name: str | Path, overrides: Mapping | None = None,
                     base_dir: Path | None = None) -> RobotDescription:
    """Read and validate a robot file (path or bundled name), with optional overrides: key by
    key (:func:`~workbench.robots.description.parse_robot`), then for physical plausibility
    (:func:`~workbench.robots.physical.check_description`, which builds the robot).

    Parameters
    ----------
    path_or_name : str or Path
        A path to a ``.toml`` robot file or a bundled name (``orthoglide``, ``1prrr-2prpar``).
    overrides : mapping, optional
        Tables merged into the file before validation, e.g. ``{"geometry": {"l4a": 0.35}}``.
    base_dir : Path, optional
        Folder that relative paths are resolved against (a study file's folder).
    """
    path = resolve_robot_path(path_or_name, base_dir)
    data = read_toml(path)
    if overrides:
        data = merge_overrides(data, overrides)
    try:
        src = str(path.relative_to(Path.cwd()))
    except ValueError:
        src = str(path)
    return check_description(parse_robot(data, source=src))


def build_robot(description: RobotDescription) -> ParallelRobot:
    """The robot model of a validated description (any list of legs)."""
    return ParallelRobot(description)


def load_robot(path_or_name: str | Path, overrides: Mapping | None = None,
               base_dir: Path | None = None) -> ParallelRobot:
    """Load a robot file (path, or bundled name ``orthoglide`` / ``1prrr-2prpar``) and build it.

    Parameters
    ----------
    path_or_name : str or Path
    overrides : mapping, optional
        Merged into the file before validation, e.g. ``{"geometry": {"l4a": 0.35}}``.
    base_dir : Path, optional
        Folder for relative paths.

    Raises
    ------
    workbench.errors.InputError, workbench.errors.InputErrors
        With one-line messages naming the file and key.
    """
    return build_robot(load_description(path_or_name, overrides, base_dir))


__all__ = ["BodyInertia", "ParallelRobot", "RobotDescription", "build_robot", "bundled_names",
           "leg_type", "leg_types", "load_description", "load_robot", "parse_robot"]
