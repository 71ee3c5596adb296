"""The robots' colours, one per robot in study order, shared by every figure of the report,
the interactive figures and the tables (a module without plotting code: the parts of the report
that only need the colours do not import it).

First robot blue, second orange, then the tab10 cycle; red stays free for warnings and failed
checks (the GUI uses it for limits).
"""

from __future__ import annotations

ROBOT_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def robot_colour(index: int) -> str:
    """The colour of the robot at position ``index`` of the study."""
    return ROBOT_COLOURS[index % len(ROBOT_COLOURS)]
