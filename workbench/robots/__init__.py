"""Robot descriptions and architecture models."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

from workbench.robots.base import ParallelRobot
from workbench.robots.description import (BodyInertia, RobotDescription, bundled_names,
                                          load_description, parse_robot)
from workbench.robots.registry import leg_type, leg_types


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
