"""Leg types: stable type names (as written in robot files' ``kind`` lists) to leg classes.

A robot is a list of legs (:class:`workbench.robots.base.ParallelRobot` builds any of them);
there is no class per architecture. A leg type is one declaration file in
:mod:`workbench.robots.legtypes` (a :class:`workbench.robots.legs.Leg` subclass with its
``CHAIN``); every module of that package is scanned, so adding a file adds the type. Analyses,
GUI and reports only use the protocol.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil


@functools.lru_cache(maxsize=None)
def _registry() -> dict:
    from workbench.robots import legtypes
    from workbench.robots.legs import Leg

    out = {}
    for info in sorted(pkgutil.iter_modules(legtypes.__path__), key=lambda m: m.name):
        mod = importlib.import_module(f"{legtypes.__name__}.{info.name}")
        for obj in vars(mod).values():
            if (isinstance(obj, type) and issubclass(obj, Leg) and obj.__module__ == mod.__name__
                    and obj.__dict__.get("CHAIN") is not None):
                first = out.setdefault(obj.type_name, obj)
                if first is not obj:
                    raise RuntimeError(f"leg type {obj.type_name!r} declared twice "
                                       f"({first.__module__}, {mod.__name__})")
    return out


def leg_type(name: str):
    """The leg class of a type name; KeyError with a one-line message otherwise."""
    reg = _registry()
    if name not in reg:
        raise KeyError(f"unknown leg type {name!r} (expected one of: {', '.join(sorted(reg))})")
    return reg[name]


def leg_types() -> list[str]:
    """Every known leg type name."""
    return sorted(_registry())
