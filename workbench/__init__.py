"""Parallel robot design workbench.

Scripting API::

    import workbench
    robot = workbench.load_robot("orthoglide")
    q = robot.inverse_kinematics([[0.0, 0.0, 0.0]])
"""

from workbench.robots import load_robot, load_description, build_robot, bundled_names

__version__ = "0.1.0"
__all__ = ["load_robot", "load_description", "build_robot", "bundled_names", "__version__"]
