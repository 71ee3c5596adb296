"""The analyses a study can ask for: stable ``kind`` strings to settings classes and run functions.

A study file names analyses by these kind strings (``[analyses.workspace]``), never by Python
class paths, so modules can move without breaking saved studies. Each entry names the module,
its settings dataclass and its ``run_*`` function; modules are imported only when used.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Callable


@dataclasses.dataclass(frozen=True)
class AnalysisKind:
    """One analysis a study can run.

    Attributes
    ----------
    kind : str
        Stable name used in study files and result files.
    module : str
        Module holding the settings class and the run function.
    settings : tuple of str
        Candidate names of the settings dataclass (the first that exists is used).
    run : tuple of str
        Candidate names of the run function.
    requires : tuple of str
        Kinds whose results this analysis needs (they must be enabled too).
    title : str
        One-line description for templates and the schema.
    """

    kind: str
    module: str
    settings: tuple[str, ...]
    run: tuple[str, ...]
    requires: tuple[str, ...] = ()
    title: str = ""

    def load_module(self):
        return importlib.import_module(self.module)

    def settings_class(self):
        mod = self.load_module()
        for name in self.settings:
            if hasattr(mod, name):
                return getattr(mod, name)
        raise ImportError(f"{self.module} has no settings class {' or '.join(self.settings)}")

    def run_function(self) -> Callable:
        mod = self.load_module()
        for name in self.run:
            if hasattr(mod, name):
                return getattr(mod, name)
        raise ImportError(f"{self.module} has no function {' or '.join(self.run)}")

    def available(self) -> str | None:
        """None when usable, else why not (one line)."""
        try:
            self.settings_class()
        except ImportError as exc:
            return str(exc)
        return None


#: In the order they run for each robot.
ANALYSES: dict[str, AnalysisKind] = {a.kind: a for a in (
    AnalysisKind("workspace", "workbench.analysis.workspace", ("WorkspaceSettings",),
                 ("run_workspace",), (),
                 "reachable workspace on a 3D grid, volume, largest cube within the psi bounds"),
    AnalysisKind("maps", "workbench.analysis.maps", ("MapsSettings",), ("run_maps",), (),
                 "conditioning, transmission and singularity maps over planar slices"),
    AnalysisKind("trajectory", "workbench.analysis.trajectory", ("TrajectorySettings",),
                 ("run_trajectory",), (),
                 "platform trajectory and the joint motion it needs"),
    AnalysisKind("dynamics", "workbench.analysis.dynamics", ("DynamicsSettings",),
                 ("run_dynamics",), ("trajectory",),
                 "closed-form inverse dynamics (Lagrange multipliers) along the trajectory"),
    AnalysisKind("pinocchio", "workbench.verify.pinocchio_model",
                 ("PinocchioSettings", "PinocchioCheckSettings", "CrossCheckSettings"),
                 ("run_pinocchio", "run_pinocchio_check", "run_cross_check"),
                 ("trajectory", "dynamics"),
                 "cross-check of the driving forces with Pinocchio constrained dynamics"),
    AnalysisKind("pybullet", "workbench.verify.pybullet_sim",
                 ("PyBulletSettings", "PybulletSettings"),
                 ("run_pybullet", "run_pybullet_verification", "run_verification"),
                 ("trajectory", "dynamics"),
                 "PyBullet simulation of the trajectory (feed-forward and tracking)"),
)}


def analysis_kinds() -> list[str]:
    return list(ANALYSES)
