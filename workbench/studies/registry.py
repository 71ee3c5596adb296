"""The analyses a study can ask for: stable ``kind`` strings to the modules that implement them.

A study file names analyses by these kind strings (``[analyses.workspace]``), never by Python
class paths, so modules can move without breaking saved studies. Each module publishes one
:class:`workbench.analysis.contract.Analysis` named ``ANALYSIS`` (settings class, needed kinds,
``run``, ``declare``, result class); modules are imported only when used.
"""

from __future__ import annotations

import dataclasses
import importlib


@dataclasses.dataclass(frozen=True)
class AnalysisKind:
    """One analysis a study can run.

    Attributes
    ----------
    kind : str
        Stable name used in study files and result files.
    module : str
        Module whose ``ANALYSIS`` implements it.
    """

    kind: str
    module: str

    def protocol(self):
        """The module's :class:`~workbench.analysis.contract.Analysis`."""
        a = importlib.import_module(self.module).ANALYSIS
        if a.kind != self.kind:
            raise RuntimeError(f"{self.module}.ANALYSIS is {a.kind!r}, registered as {self.kind!r}")
        return a

    def settings_class(self):
        return self.protocol().settings

    @property
    def requires(self) -> tuple[str, ...]:
        """Kinds whose results this analysis needs (they must be enabled too)."""
        return tuple(self.protocol().needs)

    @property
    def title(self) -> str:
        return self.protocol().title

    def available(self) -> None:
        """Always None: every analysis ships with the workbench (kept for callers that ask)."""
        return None


#: In the order they run for each robot (an analysis after the ones it needs).
ANALYSES: dict[str, AnalysisKind] = {a.kind: a for a in (
    AnalysisKind("workspace", "workbench.analysis.workspace"),
    AnalysisKind("maps", "workbench.analysis.maps"),
    AnalysisKind("trajectory", "workbench.analysis.trajectory"),
    AnalysisKind("dynamics", "workbench.analysis.dynamics"),
    AnalysisKind("pinocchio", "workbench.verify.pinocchio_model"),
    AnalysisKind("pybullet", "workbench.verify.pybullet_sim"),
    AnalysisKind("synthesis", "workbench.design.synthesis_analysis"),
)}


def analysis_kinds() -> list[str]:
    return list(ANALYSES)
