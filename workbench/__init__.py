"""Parallel robot design workbench.

Scripting API::

    import workbench
    robot = workbench.load_robot("orthoglide")
    q = robot.inverse_kinematics([[0.0, 0.0, 0.0]])
"""


def __getattr__(name):
    # the scripting API is imported on first use: child processes that only need one module
    # (the PDF printer, the report's drawing workers) do not load the robots and kernels
    if name in ("load_robot", "load_description", "build_robot", "bundled_names"):
        from workbench import robots

        return getattr(robots, name)
    raise AttributeError(f"module 'workbench' has no attribute {name!r}")


__version__ = "0.1.0"
__all__ = ["load_robot", "load_description", "build_robot", "bundled_names", "__version__"]
