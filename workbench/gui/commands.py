"""``workbench gui [STUDY]``: open the desktop workbench (Qt is imported only when run)."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser, name: str = "gui") -> None:
    parser.add_argument("study", nargs="?", help="study file to open (a new comparison otherwise)")
    parser.add_argument("--no-gl", action="store_true",
                        help="do not use OpenGL (the 3D view is replaced by a note)")
    parser.add_argument("--screenshot", metavar="PNG",
                        help="open, save a screenshot of the window to PNG and quit")


def run(args) -> int:
    from workbench.gui.app import launch
    return launch(args)
