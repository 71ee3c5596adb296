"""``workbench run``, ``workbench validate`` and ``workbench new-study``.

* ``workbench run STUDY [-o DIR] [--format html,pdf]``: runs the study headless; progress on
  stderr (a bar on a terminal, plain lines otherwise); the last line on stdout is the path of the
  report written (or of results.json when no report was written). Exit 0 on success, 1 when a
  verification tolerance failed, 2 on invalid input, 3 when interrupted.
* ``workbench validate STUDY...``: every problem of every file, one line each; exit 2 if any.
* ``workbench new-study [PATH]``: a commented template with every setting (stdout without PATH).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from pathlib import Path

from workbench.errors import Cancelled, InputError, InputErrors
from workbench.fileio import write_atomic


def add_arguments(parser: argparse.ArgumentParser, name: str) -> None:
    if name == "run":
        parser.add_argument("study", help="study file (.toml)")
        parser.add_argument("-o", "--output", metavar="DIR",
                            help="results folder (default: results/<study name> in the current "
                                 "directory); replaced atomically at the end of the run")
        parser.add_argument("--format", metavar="FORMATS", default=None,
                            help="report formats, comma separated: html, pdf, or none "
                                 "(default: the study's [report] formats)")
        parser.add_argument("--quiet", "-q", action="store_true", help="no progress output")
        parser.add_argument("--progress", choices=("text", "json"), default="text",
                            help="progress on stderr: a bar or lines (text, the default), or "
                                 "one machine-readable line per update, '@progress {\"fraction\": "
                                 "F, \"message\": M}' (json; the desktop window reads these)")
    elif name == "validate":
        parser.add_argument("studies", nargs="+", metavar="STUDY", help="study files")
    elif name == "new-study":
        parser.add_argument("path", nargs="?", help="file to write (default: print the template)")
        parser.add_argument("--force", action="store_true", help="overwrite an existing file")


def _formats(text: str | None):
    if text is None:
        return None
    items = [s.strip() for s in text.split(",") if s.strip()]
    if items in ([], ["none"]):
        return ()
    bad = [s for s in items if s not in ("html", "pdf")]
    if bad:
        raise InputError(f"expected html, pdf or a comma-separated list of them, got {text!r}",
                         "--format")
    return tuple(dict.fromkeys(items))


class _ProgressPrinter:
    """A bar on a terminal (redrawn in place), plain lines when stderr is not a terminal."""

    def __init__(self, stream=None):
        # resolved at call time: sys.stderr may have been replaced since import
        self.stream = stream = sys.stderr if stream is None else stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.last_msg = None
        self.last_t = 0.0
        self.width = 30

    def __call__(self, fraction: float, message: str) -> None:
        pct = int(round(100 * fraction))
        if self.tty:
            now = time.monotonic()
            if now - self.last_t < 0.05 and fraction < 1.0:
                return
            self.last_t = now
            n = int(self.width * fraction)
            bar = "#" * n + "-" * (self.width - n)
            try:
                cols = os.get_terminal_size(self.stream.fileno()).columns
            except OSError:
                cols = 100
            cols = cols or 100
            line = f"[{bar}] {pct:3d}% {message}"[:max(20, cols - 1)]
            self.stream.write("\r\x1b[K" + line)
            if fraction >= 1.0:
                self.stream.write("\n")
            self.stream.flush()
        else:
            head = message.split(":")[0]
            if head == self.last_msg and fraction < 1.0:
                return
            self.last_msg = head
            self.stream.write(f"{pct:3d}% {head}\n")
            self.stream.flush()

    def finish(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


class _JsonProgress:
    """One ``@progress {...}`` line on stderr per update, at most every 50 ms (and always the
    last), for a program that shows the progress itself."""

    tty = False

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.last_t = 0.0

    def __call__(self, fraction: float, message: str) -> None:
        import json
        now = time.monotonic()
        if now - self.last_t < 0.05 and fraction < 1.0:
            return
        self.last_t = now
        self.stream.write("@progress " + json.dumps({"fraction": round(float(fraction), 4),
                                                     "message": str(message)[:200]}) + "\n")
        self.stream.flush()

    def finish(self):
        pass


def _terminate_as_interrupt() -> None:
    """SIGTERM (a CI job stopped, `kill PID`) unwinds like Ctrl-C, so the temporary results
    folder is removed; SIGKILL cannot be caught, the next run removes what it left."""
    import signal

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (tests, GUI): leave signals alone
        pass


@contextlib.contextmanager
def _c_stdout_to_stderr():
    """Send what C libraries print on file descriptor 1 (PyBullet's banners and warnings) to
    stderr while the study runs, so that stdout holds only the paths printed at the end."""
    try:
        fd_out = sys.stdout.fileno()
        fd_err = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # captured streams (tests): nothing to do
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd_out)
    try:
        os.dup2(fd_err, fd_out)
        yield
    finally:
        try:
            import ctypes
            ctypes.CDLL(None).fflush(None)
        except (OSError, AttributeError):
            pass
        sys.stdout.flush()
        os.dup2(saved, fd_out)
        os.close(saved)


def _run(args) -> int:
    from workbench.studies.runner import run_study
    from workbench.studies.study import load_study

    formats = _formats(args.format)
    study = load_study(args.study)
    out = Path(args.output) if args.output else Path.cwd() / "results" / Path(args.study).stem
    printer = (None if args.quiet else
               _JsonProgress() if getattr(args, "progress", "text") == "json" else _ProgressPrinter())
    _terminate_as_interrupt()
    t0 = time.perf_counter()
    try:
        with _c_stdout_to_stderr():
            result = run_study(study, out, progress=printer, formats=formats)
    except Cancelled:
        if printer:
            printer.finish()
        print("workbench run: cancelled; the results folder was left as it was", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        if printer:
            printer.finish()
        raise
    except (InputError, InputErrors):
        if printer and printer.tty:
            printer.finish()
        raise
    elapsed = time.perf_counter() - t0
    for m in result.messages:
        print(f"workbench run: {m}", file=sys.stderr)
    failed = [c for c in result.verification.get("checks", []) if not c.get("passed", True)]
    for c in failed:
        print(f"verification failed: {c['robot']}: {c['check']} = {c['value']!r} "
              f"(tolerance {c['tolerance']!r}{'; ' + c['reason'] if c.get('reason') else ''})",
              file=sys.stderr)
    n = len(result.verification.get("checks", []))
    print(f"workbench run: {study.source}: {len(study.robots)} robot(s), "
          f"{len(study.enabled_kinds())} analyses, {n - len(failed)}/{n} checks passed, "
          f"{elapsed:.1f} s (report {result.timings.get('report', 0.0):.1f} s)", file=sys.stderr)
    print(result.results_json)
    reports = [result.reports[f] for f in ("pdf", "html") if f in result.reports]
    # last line on stdout: the report written (html preferred: it is always complete)
    for p in sorted(reports, key=lambda p: p.suffix == ".html"):
        print(p)
    return 1 if failed else 0


def _validate(args) -> int:
    from workbench.studies.study import load_study

    problems: list[InputError] = []
    ok = []
    for path in args.studies:
        try:
            load_study(path)
            ok.append(path)
        except InputErrors as exc:
            problems.extend(exc.errors)
        except InputError as exc:
            problems.append(exc)
    for e in problems:
        print(e.one_line(), file=sys.stderr)
    for path in ok:
        print(f"{path}: valid")
    return 2 if problems else 0


def _new_study(args) -> int:
    from workbench.studies.study import template_text

    name = Path(args.path).stem if args.path else "my-study"
    text = template_text(name)
    if not args.path:
        sys.stdout.write(text)
        return 0
    path = Path(args.path)
    if path.exists() and not args.force:
        raise InputError("exists; use --force to overwrite it", source=str(path))
    if path.parent and not path.parent.exists():
        raise InputError(f"folder {str(path.parent)!r} does not exist", source=str(path))
    write_atomic(path, text)
    print(path)
    return 0


def run(args) -> int:
    if args.command == "run":
        return _run(args)
    if args.command == "validate":
        return _validate(args)
    if args.command == "new-study":
        return _new_study(args)
    raise InputError(f"unknown command {args.command!r}")
