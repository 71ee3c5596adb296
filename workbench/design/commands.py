"""``workbench synthesize`` and ``workbench sweep``.

* ``workbench synthesize ROBOT --cube SIDE [--centre X Y Z] --psi MIN MAX [-o FILE]``: prints
  JSON ``{"geometry", "strokes", "cube", "psi_range", ...}`` on stdout; ``-o`` writes the robot
  file (atomically). Exit 1 when the fine-grid verification of the cube fails.
* ``workbench sweep STUDY [-o DIR] [--workers N] [--scheduler ADDRESS] [--progress json]``:
  runs the study's ``[sweep]``; the last line on stdout is the path of the table (sweep.csv).
  ``--progress json`` prints one line per finished task on stderr, ``@progress`` and a JSON
  object (``fraction``, ``message``, ``done``, ``total``, ``failed``, ``elapsed_s``, ``eta_s``),
  the format the desktop window reads.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from workbench.errors import Cancelled, InputError
from workbench.fileio import write_atomic
from workbench.studies.commands import finite_number


def add_arguments(parser: argparse.ArgumentParser, name: str) -> None:
    if name == "synthesize":
        parser.add_argument("robot", help="robot file path or bundled name: the architecture "
                                          "and everything but the dimensions")
        parser.add_argument("--cube", metavar="SIDE", type=finite_number, required=True,
                            help="side of the prescribed cubic workspace, m")
        parser.add_argument("--centre", "--center", metavar=("X", "Y", "Z"), nargs=3,
                            type=finite_number, help="cube centre, m (default: the best one)")
        parser.add_argument("--psi", metavar=("MIN", "MAX"), nargs=2, type=finite_number,
                            required=True, help="bounds of the velocity transmission factors")
        parser.add_argument("--method", choices=("auto", "closed-form", "numerical"),
                            default="auto", help="closed form where one exists (default)")
        parser.add_argument("-o", "--output", metavar="FILE", help="write the robot file here")
    else:
        parser.add_argument("study", help="study file (.toml) with a [sweep] table")
        parser.add_argument("-o", "--output", metavar="DIR",
                            help="output folder (default: results/<study name>-sweep); "
                                 "replaced atomically at the end")
        parser.add_argument("--workers", type=int, default=None,
                            help="local worker processes (default: [sweep] workers, 0 = cores)")
        parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                            help="address of an existing Dask distributed scheduler "
                                 "(default: [sweep] scheduler; empty = local processes; needs "
                                 "the [dask] extra: pip install 'workbench[dask]')")
        parser.add_argument("--progress", choices=("text", "json", "none"), default="text",
                            help="progress on stderr: a line per step, JSON lines, or nothing")


def _synthesize(args) -> int:
    from workbench.design.synthesis import robot_file_text, synthesize

    res = synthesize(args.robot, args.cube, tuple(args.psi), centre=args.centre,
                     method=args.method)
    out = res.to_json()
    if args.output:
        path = Path(args.output)
        if path.parent and not path.parent.exists():
            raise InputError(f"folder {str(path.parent)!r} does not exist", source=str(path))
        write_atomic(path, robot_file_text(res))
        out["robot_file"] = str(path)
    print(json.dumps(out, indent=1))
    if not res.verification["passed"]:
        print(f"workbench synthesize: {res.verification['failed']} of "
              f"{res.verification['points']} cube points miss the bounds", file=sys.stderr)
        return 1
    return 0


def _sweep(args) -> int:
    from workbench.design.sweep import run_sweep
    from workbench.studies.study import load_study

    study = load_study(args.study)
    out = (Path(args.output) if args.output else
           Path.cwd() / "results" / f"{Path(args.study).stem}-sweep")
    mode = args.progress
    last = {"t": 0.0}

    def on_event(ev):
        if mode == "json":       # the desktop window's progress line format
            eta = "" if ev["eta_s"] is None else f", ETA {ev['eta_s']:.0f} s"
            msg = f"{ev['done']}/{ev['total']} variants ({ev['failed']} failed){eta}"
            print("@progress " + json.dumps({"fraction": ev["fraction"], "message": msg, **ev}),
                  file=sys.stderr, flush=True)
        elif mode == "text":
            now = time.monotonic()
            if now - last["t"] >= 1.0 or ev["done"] == ev["total"]:
                last["t"] = now
                eta = "" if ev["eta_s"] is None else f", ETA {ev['eta_s']:.0f} s"
                print(f"{ev['done']}/{ev['total']} variants ({ev['failed']} failed)"
                      f"{eta}", file=sys.stderr, flush=True)

    # SIGTERM unwinds like Ctrl-C: the sweep stops its workers and removes its temporary folder
    import signal

    def _interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        res = run_sweep(study, out, on_event=on_event, workers=args.workers,
                        scheduler=args.scheduler)
    except (Cancelled, KeyboardInterrupt):
        print("workbench sweep: cancelled; the output folder was left as it was", file=sys.stderr)
        return 3
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(f"workbench sweep: {study.source}: {res.summary()}", file=sys.stderr)
    if res.report is not None:
        print(res.report)
    print(res.table_csv)
    return 0


def run(args) -> int:
    if args.command == "synthesize":
        return _synthesize(args)
    return _sweep(args)
