"""Leg type declarations, one file each; :mod:`workbench.robots.registry` finds every
:class:`workbench.robots.legs.Leg` subclass defined in a module of this package (adding a file
adds the type)."""
