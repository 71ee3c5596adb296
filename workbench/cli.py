"""Command line: ``workbench SUBCOMMAND ...`` (also ``python -m workbench``).

Exit codes: 0 success, 1 a verification tolerance failed, 2 invalid input (one line per problem
on stderr, no traceback), 3 cancelled or interrupted.

Subcommands live in the modules named in :data:`COMMANDS`; each provides
``add_arguments(parser)`` and ``run(args) -> int`` and is imported only when used, so that the
CLI never loads Qt unless ``gui`` is asked for.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys

from workbench.errors import InputError, InputErrors, WorkbenchError, cut, escape_text
from workbench.studies.commands import finite_number

#: subcommand -> (module, one-line help)
COMMANDS = {
    "ik": ("workbench.cli", "inverse kinematics of one pose: q, J_h, J_h^-1, condition number"),
    "fk": ("workbench.cli", "forward kinematics of one actuator position"),
    "run": ("workbench.studies.commands", "run a study file headless and write its results and report"),
    "validate": ("workbench.studies.commands", "check study files and report every problem"),
    "new-study": ("workbench.studies.commands", "write a commented study template"),
    "report": ("workbench.studies.report_commands", "re-render the report of saved results"),
    "export": ("workbench.studies.report_commands", "write every saved array as CSV with names and units"),
    "export-urdf": ("workbench.verify.commands", "write a robot's URDF and its loop-closure side file"),
    "synthesize": ("workbench.design.commands", "leg lengths and strokes for a prescribed cube and psi bounds"),
    "sweep": ("workbench.design.commands", "run a study's [sweep]: variants, table, Pareto front, report"),
    "serve": ("workbench.serve.commands", "serve a study's robots live in a web page (viser)"),
    "gui": ("workbench.gui.commands", "open the desktop workbench"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


# --- ik / fk -------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser, name: str) -> None:
    parser.add_argument("robot", help="robot file path or bundled name (see robots/: orthoglide, 1prrr-2prpar, ...)")
    if name == "ik":
        for c in "XYZ":
            parser.add_argument(c.lower(), metavar=c, type=finite_number, help=f"platform {c}, m")
    else:
        for c in ("Q1", "Q2", "Q3"):
            parser.add_argument(c.lower(), metavar=c, type=finite_number,
                                help=f"actuator {c}, m, or rad for a rotary actuator (within "
                                     "its stroke)")


def run(args) -> int:
    import numpy as np

    # far-away or degenerate poses overflow inside the vectorised models; the masks say so
    with np.errstate(all="ignore"):
        return _run_kinematics(args)


def _run_kinematics(args) -> int:
    import numpy as np

    from workbench.robots import load_robot

    robot = load_robot(args.robot)
    if args.command == "ik":
        P = np.array([[args.x, args.y, args.z]])
        q = robot.inverse_kinematics(P)
        if np.ma.is_masked(q):
            lim = robot.within_limits(P)
            why = ("the inverse geometric model has no real solution" if not lim["igm"][0] else
                   "an actuator would leave its stroke" if not lim["stroke"][0] else
                   "a passive joint would leave its limits" if not lim["passive"][0] else
                   "it lies beyond a parallel singularity (det A of the other sign than at "
                   "the home pose)")
            raise InputError(f"pose ({args.x}, {args.y}, {args.z}) m is unreachable: {why}",
                             source=robot.description.source)
        Jinv = robot.inverse_jacobian(P)[0].data
        J = robot.jacobian(P)
        if np.ma.is_masked(J):
            raise InputError(f"pose ({args.x}, {args.y}, {args.z}) m is singular (det J_h^-1 = 0)",
                             source=robot.description.source)
        out = {"q": q[0].data.tolist(), "jacobian": J[0].data.tolist(),
               "inverse_jacobian": Jinv.tolist(),
               "condition_number": float(robot.condition_number(P)[0]),
               "units": _units(robot)}
    else:
        import math

        Q = np.array([[args.q1, args.q2, args.q3]])
        src = robot.description.source
        qu = robot.actuator_units("q")
        bad = [f"actuator q{k + 1} = {Q[0, k]:g} {qu[k]} is outside its stroke "
               f"[{lo:g}, {hi:g}] {qu[k]}"
               + (f" ([{math.degrees(lo):g}, {math.degrees(hi):g}] degrees)"
                  if qu[k] == "rad" else "")
               for k, (lo, hi) in enumerate(robot.strokes) if not lo <= Q[0, k] <= hi]
        if bad:
            raise InputErrors([InputError(b, source=src) for b in bad])
        P = robot.forward_kinematics(Q)
        if np.ma.is_masked(P):
            raise InputError(f"actuator position ({args.q1}, {args.q2}, {args.q3}) m has no "
                             "assembly in the reference working mode", source=src)
        theta, _ = robot.joint_coordinates(P.data)
        passive = robot.passive_joint_values(theta)
        out_of = [f"passive joint {k} = {math.degrees(v):.6g} deg is outside its limits "
                  f"[{math.degrees(robot.joint_limits[k][0]):g}, "
                  f"{math.degrees(robot.joint_limits[k][1]):g}] deg"
                  for k, v in passive.items() if k in robot.joint_limits
                  and not robot.joint_limits[k][0] <= v <= robot.joint_limits[k][1]]
        if out_of:
            raise InputErrors([InputError(b, source=src) for b in out_of])
        out = {"position": P[0].data.tolist(),
               "passive_joints": {k: float(v) for k, v in passive.items()},
               "condition_number": float(robot.condition_number(P.data)[0]),
               "units": _units(robot)}
    print(json.dumps(out))
    return 0


def _units(robot) -> dict:
    """The units of the ``ik`` / ``fk`` JSON: they follow each actuator's kind (m or rad)."""
    qu = list(robot.actuator_units("q"))
    ratio = [("1" if u == "m" else f"m/{u}") for u in qu]
    return {"position": "m", "q": qu, "passive_joints": "rad",
            "jacobian_columns": ratio,          # v = J_h qdot: column j in m per unit of q_j
            "inverse_jacobian_rows": [("1" if u == "m" else f"{u}/m") for u in qu],
            "condition_number": "1 (of the dimensionless J_h: a rotary actuator's column per "
                                "unit of its lever's arc)"}


def build_parser() -> argparse.ArgumentParser:
    from workbench import __version__

    parser = _Parser(prog="workbench", description="Parallel robot design workbench.")
    parser.add_argument("--version", action="version", version=f"workbench {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, (module, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        p.set_defaults(_module=module)
        importlib.import_module(module).add_arguments(p, name)
    return parser


def _die_with_parent() -> None:
    """In a child started by the desktop window (``WORKBENCH_DIE_WITH_PARENT=1``): ask Linux
    to send SIGTERM when the parent dies (``prctl(PR_SET_PDEATHSIG)``), so that no run
    outlives a killed window. Elsewhere a no-op."""
    import os
    import signal
    if not os.environ.get("WORKBENCH_DIE_WITH_PARENT") or not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        parent = os.getppid()
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)      # 1 = PR_SET_PDEATHSIG
        if os.getppid() != parent:                  # the parent died before the call
            os.kill(os.getpid(), signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def _numbers_are_positional(argv: list[str]) -> list[str]:
    """``ik ROBOT X Y Z`` and ``fk ROBOT Q1 Q2 Q3`` take no options: a ``--`` after the command
    makes argparse read ``-inf`` or ``-1e-3`` as a value, not as an unknown option."""
    if (argv and argv[0] in ("ik", "fk") and "--" not in argv
            and not any(a in ("-h", "--help") for a in argv[1:])):
        return [argv[0], "--", *argv[1:]]
    return argv


def main(argv: list[str] | None = None) -> int:
    _die_with_parent()
    argv = _numbers_are_positional(list(sys.argv[1:] if argv is None else argv))
    if argv[:1] == ["run"]:  # SIGTERM / SIGINT caught from the start (see studies.commands)
        from workbench.studies.commands import INTERRUPT
        INTERRUPT.install()
        try:
            return _main(argv)
        finally:
            INTERRUPT.restore()
    return _main(argv)


def _main(argv: list[str]) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command != "new-study":     # every other command imports scipy
        from workbench.startup import prepare_process

        prepare_process()
    mod = importlib.import_module(args._module)
    try:
        return int(mod.run(args) or 0)
    except InputErrors as exc:
        for line in exc.lines():
            print(line, file=sys.stderr)
        return 2
    except InputError as exc:
        print(exc.one_line(), file=sys.stderr)
        return 2
    except WorkbenchError as exc:
        print(escape_text(cut(str(exc), 2000)), file=sys.stderr)
        return 2
    except MemoryError:
        print(f"workbench {args.command}: ran out of memory; lower the settings (see "
              "`workbench validate --max-memory`)", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f" ({escape_text(cut(str(exc.filename), 200))})" if exc.filename else ""
        print(f"workbench {args.command}: {escape_text(cut(exc.strerror or str(exc), 200))}"
              f"{where}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("workbench: interrupted", file=sys.stderr)
        return 3


def console() -> None:
    """The ``workbench`` command: :func:`main`, then the exit functions (``atexit``: temporary
    files, child processes) and the process ends without the interpreter's teardown, which
    spends a third of a second freeing the modules of a study run one object at a time (the
    ordinary exit when other threads still run)."""
    rc = main()
    import threading

    if threading.active_count() > 1:  # threads still running: the interpreter's exit joins them
        sys.exit(rc)
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (BrokenPipeError, ValueError, OSError):
        rc = rc or 120                # what the interpreter returns when it cannot flush
    import atexit

    atexit._run_exitfuncs()
    os._exit(rc)


if __name__ == "__main__":
    console()
