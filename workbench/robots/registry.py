"""Architecture registry: stable ``kind`` strings to architecture classes.

Adding a robot family is one module and one line here; analyses, GUI and reports only use the
protocol of :class:`workbench.robots.base.ParallelRobot`.
"""

from __future__ import annotations


def _registry():
    from workbench.robots.orthoglide import Orthoglide
    from workbench.robots.prrr_2prpar import PRRR2PRPaR
    return {cls.KIND: cls for cls in (Orthoglide, PRRR2PRPaR)}


def architecture_for(kind: str):
    """The architecture class of a ``kind`` string; KeyError with a one-line message otherwise."""
    reg = _registry()
    if kind not in reg:
        raise KeyError(f"unknown architecture {kind!r} (expected one of: {', '.join(sorted(reg))})")
    return reg[kind]


def kinds() -> list[str]:
    return sorted(_registry())
