"""Memory and time a study will need, estimated from its settings before anything is allocated.

Every analysis' cost grows with a count its settings decide: grid points (workspace ``step``
and search box, maps ``resolution`` and ``grid_resolution``), trajectory samples (``duration``
after time scaling, ``time_step``, ``samples``), solver iterations (Pinocchio ``max_iter``),
simulator steps (PyBullet ``time_step``, ``solver_iterations``), picture pixels and the
points of the synthesis' cube checks (``verify_grid``, plus the psi cube search of its
numerical path on a grid of the robot's own proportions). The
estimate multiplies each count by a per-item cost measured on the bundled robots (peak resident
memory and wall time of the analysis on a busy 2-core machine, rounded up: see :data:`COSTS`)
and sums over robots: results stay in memory until they are saved.

A study is refused (exit 2) when the estimate passes the limit; the message gives the estimate,
the limit and how to raise it: ``--max-memory`` / ``--max-time`` on the command line or
``[limits] max_memory`` / ``max_time`` in the study file. The default memory limit is 3/4 of
the machine's memory, or of what ``RLIMIT_AS`` leaves to the process when that is lower; the
default time limit is :data:`DEFAULT_MAX_TIME`.

A few settings also have fixed bounds that no limit raises, because past them a library fails
outright rather than running slowly (:data:`HARD_BOUNDS`: TinyRenderer pictures beyond
8192 px a side crash PyBullet).
"""

from __future__ import annotations

import math
import os
import resource
from dataclasses import dataclass, field

from workbench.errors import InputError

#: Time limit when neither the study nor the command line sets one, s.
DEFAULT_MAX_TIME = 4 * 3600.0

#: Per-item costs: (bytes per item kept after the analysis, peak bytes per item while it runs,
#: seconds per item). Measured with ``tests/test_abuse.py::test_estimates_bound_measured``'s
#: method (ru_maxrss of a fresh process, wall time), then rounded up by about 1.5.
COSTS = {
    "workspace": (40.0, 120.0, 1.2e-5),         # per grid node
    "maps_slice": (150.0, 420.0, 2.0e-5),       # per slice node
    "maps_grid": (150.0, 750.0, 4.0e-5),        # per 3D grid node
    "trajectory": (700.0, 950.0, 3.0e-5),       # per sample
    "dynamics": (500.0, 1900.0, 5.0e-5),        # per sample
    "pinocchio": (200.0, 400.0, 2.0e-3),        # per sample and 20 proximal iterations
    "pybullet": (300.0, 3000.0, 1.5e-3),        # per simulator step and 100 solver iterations
    "picture": (4.0, 60.0, 3.0e-7),             # per pixel
    "synthesis_check": (0.0, 160.0, 2.5e-6),    # per point of a fine-grid check of the cube
}
#: Fixed memory of a run (interpreter, libraries, report), bytes.
BASE_MEMORY = 400e6

#: (analysis kind, setting) -> (largest value, why).
HARD_BOUNDS = {
    ("pybullet", "image_width"): (8192, "TinyRenderer pictures larger than this crash PyBullet"),
    ("pybullet", "image_height"): (8192, "TinyRenderer pictures larger than this crash PyBullet"),
}


@dataclass(frozen=True)
class LimitsSettings:
    """Resource limits of a study run (study file table ``[limits]``)."""

    max_memory: float | None = field(default=None, metadata={
        "doc": "largest estimated memory a run may need, bytes; 'none' = 3/4 of the machine's "
               "memory (or of the address space RLIMIT_AS leaves); the command line option "
               "--max-memory overrides it", "unit": "B", "positive": True})
    max_time: float | None = field(default=None, metadata={
        "doc": f"largest estimated run time, s; 'none' = {DEFAULT_MAX_TIME:g} s; the command "
               "line option --max-time overrides it", "unit": "s", "positive": True})


def _meminfo_total() -> float | None:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemTotal:"):
                    return float(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def _address_space_left() -> float | None:
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    used = 0.0
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    used = float(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    # libraries loaded later (scipy, pinocchio, pybullet, Qt for the PDF) take address space
    return max(0.0, soft - used - 1.0e9)


def default_max_memory() -> float:
    """3/4 of the machine's memory, or of the address space left under RLIMIT_AS, bytes."""
    cands = [v for v in (_meminfo_total(), _address_space_left()) if v is not None]
    return 0.75 * min(cands) if cands else 4e9


def resolve_limits(limits: LimitsSettings | None, max_memory: float | None = None,
                   max_time: float | None = None) -> tuple[float, float, str, str]:
    """(memory bytes, time s, where each came from) after command line > study > default."""
    lim = limits or LimitsSettings()
    if max_memory is not None:
        mem, msrc = float(max_memory), "--max-memory"
    elif lim.max_memory is not None:
        mem, msrc = float(lim.max_memory), "limits.max_memory"
    else:
        mem, msrc = default_max_memory(), "default"
    if max_time is not None:
        tim, tsrc = float(max_time), "--max-time"
    elif lim.max_time is not None:
        tim, tsrc = float(lim.max_time), "limits.max_time"
    else:
        tim, tsrc = DEFAULT_MAX_TIME, "default"
    return mem, tim, msrc, tsrc


def parse_size(text: str) -> float:
    """``"8e9"``, ``"8GB"``, ``"512 MiB"``, ``"4G"`` -> bytes (ValueError when not a size)."""
    s = str(text).strip().replace(" ", "").upper()
    mult = 1.0
    for suffix, m in (("KIB", 2 ** 10), ("MIB", 2 ** 20), ("GIB", 2 ** 30), ("TIB", 2 ** 40),
                      ("KB", 1e3), ("MB", 1e6), ("GB", 1e9), ("TB", 1e12),
                      ("K", 2 ** 10), ("M", 2 ** 20), ("G", 2 ** 30), ("T", 2 ** 40), ("B", 1)):
        if s.endswith(suffix):
            s, mult = s[:-len(suffix)], float(m)
            break
    v = float(s) * mult
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"expected a positive size, got {text!r}")
    return v


def human_bytes(b: float) -> str:
    if not math.isfinite(b):
        return "an unbounded amount"
    for unit, m in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if b >= m:
            return f"{b / m:.3g} {unit}"
    return f"{b:.0f} B"


def human_seconds(t: float) -> str:
    if not math.isfinite(t):
        return "an unbounded time"
    if t >= 86400 * 365:
        return f"{t / (86400 * 365):.3g} years"
    if t >= 86400:
        return f"{t / 86400:.3g} days"
    if t >= 3600:
        return f"{t / 3600:.3g} h"
    if t >= 60:
        return f"{t / 60:.3g} min"
    return f"{t:.3g} s"


# --- counts ------------------------------------------------------------------------------------
@dataclass
class Item:
    """One cost line: which analysis (and robot), the count, what it counts, its key path."""

    kind: str
    robot: str
    key: str
    count: float
    what: str
    kept: float
    peak: float
    seconds: float


def _g(settings, name, default=None):
    return getattr(settings, name, default)


def _workspace_nodes(settings, robot) -> float:
    step = float(_g(settings, "step", 0.01))
    box = _g(settings, "box")
    if box is None:
        # cheap upper bound first (the scanned cube); the derived box only when it matters
        legs = robot.legs
        links = max(getattr(leg, "l4", 0.0) + getattr(leg, "l3", 0.0) for leg in legs)
        l7 = max(abs(getattr(leg, "l7", 0.0)) for leg in legs)
        R = float(max(abs(x) for x in robot.strokes.ravel())) + links + l7
        ext = [2 * R] * 3
        if _nodes(ext, step) * COSTS["workspace"][1] > 2e8:
            from workbench.analysis.workspace import default_box
            b = default_box(robot)
            ext = [float(hi - lo) for lo, hi in b]
    else:
        ext = [float(hi - lo) for lo, hi in box]
    return _nodes(ext, step)


def _nodes(ext, step) -> float:
    n = 1.0
    for e in ext:
        n *= max(math.ceil(e / step - 1e-9), 1) + 1.0
    return n


def trajectory_duration(settings, robot) -> float:
    """Duration of the planned motion after time scaling to the actuator limits, s."""
    T = float(_g(settings, "duration", 0.6))
    vmax = _g(settings, "max_actuator_velocity", 0.0) or 0.0
    amax = _g(settings, "max_actuator_acceleration", 0.0) or 0.0
    if robot is not None and (vmax > 0 or amax > 0):
        from workbench.analysis.trajectory import minimum_duration
        try:
            Tm = float(minimum_duration(robot, settings, samples=401))
        except Exception:  # noqa: BLE001 - an unreachable path is reported by its own check
            return T
        T = Tm if _g(settings, "time_scaling", "extend") == "minimum" else max(T, Tm)
    return T


def trajectory_samples(settings, robot=None) -> float:
    """Number of trajectory samples the run will allocate (as ``trajectory._time_grid``)."""
    n = _g(settings, "samples", 0) or 0
    if n:
        return float(n)
    T = trajectory_duration(settings, robot)
    dt = float(_g(settings, "time_step", 1e-3))
    v = T / dt
    return max(2.0, math.floor(v + 0.5) + 1.0) if math.isfinite(v) else math.inf


def _item(kind, robot, key, count, what, cost, scale=1.0) -> Item:
    kept, peak, sec = COSTS[cost]
    return Item(kind, robot, key, count, what, kept * count, peak * count, sec * count * scale)


def estimate(analyses: dict, robots: list) -> list[Item]:
    """Cost lines of every enabled analysis for every robot.

    Parameters
    ----------
    analyses : dict of str to AnalysisEntry
    robots : list of (key, ParallelRobot)
    """
    items: list[Item] = []
    on = {k: a.settings for k, a in analyses.items() if a.enabled}
    for rkey, robot in robots:
        if "workspace" in on:
            s = on["workspace"]
            items.append(_item("workspace", rkey, "analyses.workspace.step",
                               _workspace_nodes(s, robot), "grid nodes", "workspace"))
        if "maps" in on:
            s = on["maps"]
            res = float(_g(s, "resolution", 121))
            ns = len(_g(s, "slices", ()) or ())
            items.append(_item("maps", rkey, "analyses.maps.resolution", ns * res * res,
                               "slice nodes", "maps_slice"))
            g = float(_g(s, "grid_resolution", 0) or 0)
            if g:
                items.append(_item("maps", rkey, "analyses.maps.grid_resolution", g ** 3,
                                   "3D grid nodes", "maps_grid"))
        n = None
        if "trajectory" in on:
            s = on["trajectory"]
            n = trajectory_samples(s, robot)
            key = ("analyses.trajectory.samples" if _g(s, "samples", 0) else
                   "analyses.trajectory.time_step")
            items.append(_item("trajectory", rkey, key, n, "trajectory samples", "trajectory"))
            if "dynamics" in on:
                items.append(_item("dynamics", rkey, key, n, "trajectory samples", "dynamics"))
        if n is not None and "pinocchio" in on:
            s = on["pinocchio"]
            m = math.ceil(n / max(1, int(_g(s, "stride", 1))))
            it = max(1.0, float(_g(s, "max_iter", 20)))
            rt = 2.0 if _g(s, "round_trip", True) else 1.0
            items.append(_item("pinocchio", rkey, "analyses.pinocchio.max_iter", m,
                               f"samples x {it:g} proximal iterations", "pinocchio",
                               scale=rt * max(1.0, it / 20.0)))
        if n is not None and "pybullet" in on:
            s = on["pybullet"]
            T = trajectory_duration(on["trajectory"], robot)
            dt = float(_g(s, "time_step", 1e-3))
            steps = 2.0 * (T / dt + 1.0)     # the feed-forward and the tracking runs
            its = max(1.0, float(_g(s, "solver_iterations", 100)))
            items.append(_item("pybullet", rkey, "analyses.pybullet.time_step", steps,
                               f"simulator steps x {its:g} solver iterations", "pybullet",
                               scale=max(0.2, its / 100.0)))
            if _g(s, "render", False):
                px = float(_g(s, "image_width", 640)) * float(_g(s, "image_height", 480))
                items.append(_item("pybullet", rkey, "analyses.pybullet.image_width", px,
                                   "picture pixels", "picture"))
        if "synthesis" in on:
            items.extend(_synthesis_items(on["synthesis"], rkey, robot))
    return items


#: Feasibility checks of the bisection on the scale with a prescribed centre (60 to bracket,
#: 40 to bisect, at most) and the points of each (a 15^3 lattice and six 31^2 faces).
SYNTHESIS_BISECTION = (100, 15 ** 3 + 6 * 31 ** 2)
#: Verification-lattice checks of the free-centre numerical path's scale: the workspace
#: cube's, a few growth steps (one on the bundled PRRR robots) and 15 bisection steps.
SYNTHESIS_SCALE_CHECKS = 20


def _synthesis_items(s, rkey, robot) -> list[Item]:
    """The synthesis: its fine-grid check of the synthesised robot and of the current one
    (``verify_grid``), and, unless the closed form is forced, the numerical path's search
    (the workspace grid of the robot with released strokes, step 1/25 of its longest length,
    and the lattice checks of the scale; or the bisection's checks with a prescribed
    centre)."""
    from workbench.design.synthesis_analysis import verification_points

    g = int(_g(s, "verify_grid", 41))
    key = "analyses.synthesis.verify_grid"
    n = float(verification_points(g))
    # the checks run one after the other: memory of one, time of all (``scale``)
    out = [_item("synthesis", rkey, key, n, "cube check points, twice (synthesised and "
                 "current robot)", "synthesis_check", scale=2.0)]
    if _g(s, "method", "auto") == "closed-form" or getattr(robot, "description", None) is None:
        return out
    if _g(s, "centre") is not None:
        k, pts = SYNTHESIS_BISECTION
        out.append(_item("synthesis", rkey, "analyses.synthesis.centre", float(pts),
                         f"cube check points, {k} times (the bisection on the scale)",
                         "synthesis_check", scale=float(k)))
        return out
    from workbench.analysis.workspace import default_box
    from workbench.design.synthesis import _is_length, _scaled_description
    from workbench.robots import build_robot

    d = robot.description
    try:
        base = build_robot(_scaled_description(d, build_robot, 1.0, release=True))
        step = max(abs(float(v)) for k, v in d.geometry.items() if _is_length(k)) / 25
        nodes = _nodes([float(hi - lo) for lo, hi in default_box(base)], step)
    except Exception:  # noqa: BLE001 - a robot the search cannot start from: the run says why
        return out
    out.append(_item("synthesis", rkey, "analyses.synthesis.method", nodes,
                     "grid nodes of the psi cube search", "workspace"))
    out.append(_item("synthesis", rkey, key, n, f"cube check points, up to "
                     f"{SYNTHESIS_SCALE_CHECKS} times (the scale search)", "synthesis_check",
                     scale=float(SYNTHESIS_SCALE_CHECKS)))
    return out


def totals(items: list[Item]) -> tuple[float, float]:
    """(memory, time): results kept by every analysis plus the largest transient peak."""
    kept = sum(i.kept for i in items)
    transient = max((i.peak - i.kept for i in items), default=0.0)
    return BASE_MEMORY + kept + max(0.0, transient), sum(i.seconds for i in items)


def hard_bound_errors(analyses: dict, source: str) -> list[InputError]:
    out = []
    for (kind, name), (hi, why) in HARD_BOUNDS.items():
        a = analyses.get(kind)
        if a is None:
            continue
        v = getattr(a.settings, name, None)
        if isinstance(v, (int, float)) and v > hi:
            out.append(InputError(f"expected at most {hi} ({why}), got {v!r}", source,
                                  f"analyses.{kind}.{name}"))
    return out


def check(analyses: dict, robots: list, source: str, limits: LimitsSettings | None = None,
          max_memory: float | None = None, max_time: float | None = None) -> list[InputError]:
    """Problems of a study's resource needs: hard bounds, then the memory and time estimates.

    Returns one InputError per limit passed, keyed on the setting with the largest share.
    """
    errors = hard_bound_errors(analyses, source)
    if errors:
        return errors
    items = estimate(analyses, robots)
    if not items:
        return []
    mem, tim = totals(items)
    lim_m, lim_t, src_m, src_t = resolve_limits(limits, max_memory, max_time)
    if mem > lim_m:
        top = max(items, key=lambda i: i.peak)
        errors.append(InputError(
            f"the run would need about {human_bytes(mem)} of memory (largest share: "
            f"{top.count:.3g} {top.what} of {top.kind} for robot {top.robot!r}), more than the "
            f"limit of {human_bytes(lim_m)} ({_source_words(src_m)}); reduce it or raise the "
            "limit with --max-memory or [limits] max_memory", source, top.key))
    if tim > lim_t:
        top = max(items, key=lambda i: i.seconds)
        errors.append(InputError(
            f"the run would take about {human_seconds(tim)} (largest share: {top.count:.3g} "
            f"{top.what} of {top.kind} for robot {top.robot!r}), more than the limit of "
            f"{human_seconds(lim_t)} ({_source_words(src_t)}); reduce it or raise the limit "
            "with --max-time or [limits] max_time", source, top.key))
    return errors


def _source_words(src: str) -> str:
    return {"default": "the default"}.get(src, f"set by {src}")
