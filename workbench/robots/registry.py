"""Leg types: stable type names (as written in robot files' ``kind`` lists) to leg classes.

A robot is a list of legs (:class:`workbench.robots.base.ParallelRobot` builds any of them);
there is no class per architecture. Adding a leg type is one class in
:mod:`workbench.robots.legs` and one entry here; analyses, GUI and reports only use the protocol.
"""

from __future__ import annotations


def _registry():
    from workbench.robots.legs import PRPaRLeg, PRRRLeg
    return {cls.type_name: cls for cls in (PRPaRLeg, PRRRLeg)}


def leg_type(name: str):
    """The leg class of a type name; KeyError with a one-line message otherwise."""
    reg = _registry()
    if name not in reg:
        raise KeyError(f"unknown leg type {name!r} (expected one of: {', '.join(sorted(reg))})")
    return reg[name]


def leg_types() -> list[str]:
    """Every known leg type name."""
    return sorted(_registry())
