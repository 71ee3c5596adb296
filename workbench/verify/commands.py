"""``workbench export-urdf ROBOT [-o DIR]``: write a robot's URDF and its loop-closure side file."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser, name: str) -> None:
    parser.add_argument("robot", help="robot file path or bundled name (see robots/: orthoglide, 1prrr-2prpar, ...)")
    parser.add_argument("-o", "--output", default=".", metavar="DIR",
                        help="folder to write <robot>.urdf and <robot>.closures.json (default: .)")


def run(args) -> int:
    from workbench.robots import load_robot
    from workbench.verify.urdf import write_urdf

    robot = load_robot(args.robot)
    urdf_path, closures_path = write_urdf(robot, args.output)
    print(urdf_path)
    print(closures_path)
    print("note: URDF holds only the kinematic tree; it cannot describe the closed loops "
          "(parallelograms, the legs meeting the platform). The loop closures are in the side "
          f"file {closures_path.name}; zero joint values are its reference pose.")
    return 0
