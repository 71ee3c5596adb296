"""Work beside the window without sharing a lock with Qt.

Two kinds of job, with one interface (signals ``progressed``, ``succeeded``, ``failed``,
``was_cancelled``; ``start``, ``cancel``, ``isRunning``, ``wait``, ``outcome``, ``result``):

* :class:`ChildJob` runs a ``workbench`` command (a study run, a report export, a sweep) in a
  child process through :class:`QtCore.QProcess`, reading machine-readable progress lines from
  its stderr. The child has its own interpreter: numpy and figure work there can never
  share the GIL with the window, and Cancel ends the process (SIGTERM, then SIGKILL). The
  results folder is replaced atomically by the child, so a killed run leaves it as it was.
* :class:`Worker` runs short interactive work (surface meshes) in a plain Python thread that
  never calls Qt. A :class:`QtCore.QThread` whose Python code emits signals can deadlock with
  the main thread: the main thread holding the GIL while Qt's deletion of a widget tree waits
  for a Qt mutex, the worker holding that mutex (inside a signal emission) while it waits for
  the GIL. Here the thread only writes Python attributes; a timer in the GUI thread reads them
  and emits the signals, so no Qt lock is ever taken outside the GUI thread and that lock order
  cannot arise.
"""

from __future__ import annotations

import json
import sys
import threading
import time
import traceback

from PySide6 import QtCore

from workbench.errors import Cancelled, InputError, InputErrors

#: prefix of a progress line on a child's stderr (``workbench run --progress json``)
PROGRESS_PREFIX = "@progress "
#: how often the GUI thread looks at a worker thread (ms)
POLL_MS = 25
#: after Cancel, how long a child may take to stop on SIGTERM before it is killed (ms)
KILL_AFTER_MS = 1200


class _Job(QtCore.QObject):
    """The signals and state common to threads and child processes."""

    progressed = QtCore.Signal(float, str)
    succeeded = QtCore.Signal(object)
    failed = QtCore.Signal(str)
    was_cancelled = QtCore.Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.result = None
        self.outcome: str | None = None         # "ok", "failed", "cancelled"
        self.message = ""                       # the failure message

    def _emit_end(self):
        if self.outcome == "ok":
            self.succeeded.emit(self.result)
        elif self.outcome == "cancelled":
            self.was_cancelled.emit()
        else:
            self.failed.emit(self.message)


class Worker(_Job):
    """Run ``fn(*args, progress=cb, cancel=cb, **kwargs)`` in a Python thread that never
    touches Qt.

    ``progress(fraction, message)`` records the latest progress; the GUI thread emits it as
    :attr:`progressed` at most every :data:`POLL_MS`. :meth:`cancel` makes ``cancel()``
    return True; the computation is expected to raise :class:`workbench.errors.Cancelled` at
    its next check.
    """

    def __init__(self, fn, *args, parent=None, **kwargs):
        super().__init__(parent)
        self.fn, self.args, self.kwargs = fn, args, kwargs
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None
        self._latest = None                      # (fraction, message), written by the thread
        self._shown = None
        self._done = threading.Event()
        self._timer = QtCore.QTimer(self, interval=POLL_MS)
        self._timer.timeout.connect(self._poll)
        self.handled = False

    def start(self):
        self._thread = threading.Thread(target=self._run, name="workbench-worker", daemon=True)
        self._thread.start()
        self._timer.start()

    def cancel(self):
        self._cancel.set()

    def cancelled(self) -> bool:
        return self._cancel.is_set()

    def isRunning(self) -> bool:
        return self._thread is not None and not self._done.is_set()

    def isFinished(self) -> bool:
        return self._done.is_set()

    def wait(self, ms: int | None = None) -> bool:
        """Block until the thread has ended (at most ``ms``); True if it has."""
        if self._thread is None:
            return True
        self._thread.join(None if ms is None else ms / 1000.0)
        return self._done.is_set()

    # --- the thread (no Qt here) ---------------------------------------------------------
    def _run(self):
        try:
            out = self.fn(*self.args, progress=self._progress, cancel=self.cancelled,
                          **self.kwargs)
        except Cancelled:
            self.outcome = "cancelled"
        except InputErrors as exc:
            self.outcome, self.message = "failed", "\n".join(e.one_line() for e in exc.errors)
        except InputError as exc:
            self.outcome, self.message = "failed", exc.one_line()
        except Exception:
            if self._cancel.is_set():
                self.outcome = "cancelled"
            else:
                self.outcome, self.message = "failed", traceback.format_exc()
        else:
            self.result, self.outcome = out, "ok"
        finally:
            self._done.set()

    def _progress(self, fraction, message=""):
        self._latest = (float(fraction), str(message))

    # --- the GUI thread ------------------------------------------------------------------
    def _poll(self):
        latest = self._latest
        if latest is not None and latest != self._shown:
            self._shown = latest
            self.progressed.emit(*latest)
        if self._done.is_set():
            self._timer.stop()
            self._emit_end()


class ChildJob(_Job):
    """Run ``python -m workbench ARGS...`` in a child process.

    Parameters
    ----------
    args : list of str
        The command line after ``workbench`` (e.g. ``["run", study, "-o", out, "--progress",
        "json"]``).
    result : callable, optional
        ``result(stdout_text) -> object``, the value of :attr:`succeeded` (default: the last
        non-empty line of stdout).
    ok_codes : tuple of int
        Exit codes that count as success (``workbench run`` exits 1 when a verification
        tolerance failed: its results are still written).

    The child's stderr lines that are not progress lines are kept in :attr:`stderr_lines`
    (shown in the failure message); exit code 3 is a cancellation.
    """

    line = QtCore.Signal(str)

    def __init__(self, args, parent=None, result=None, ok_codes=(0,)):
        super().__init__(parent)
        self.args = [str(a) for a in args]
        self.ok_codes = tuple(ok_codes)
        self._result_fn = result
        self.exit_code: int | None = None
        self.stderr_lines: list[str] = []
        self._err_buf = b""
        self._cancelled = False
        self.proc = QtCore.QProcess(self)
        env = QtCore.QProcessEnvironment.systemEnvironment()
        env.insert("PYTHONUNBUFFERED", "1")
        env.insert("WORKBENCH_DIE_WITH_PARENT", "1")
        # the child is a CLI run: it must not try to open a window or load Qt's GUI platform
        env.remove("QT_QPA_PLATFORM")
        self.proc.setProcessEnvironment(env)
        self.proc.readyReadStandardError.connect(self._read_stderr)
        self.proc.finished.connect(self._finished)
        self.proc.errorOccurred.connect(self._error)
        self._kill_timer = QtCore.QTimer(self, singleShot=True, interval=KILL_AFTER_MS)
        self._kill_timer.timeout.connect(self._kill)
        self.started_at = None

    @property
    def command(self) -> list[str]:
        return [sys.executable, "-m", "workbench", *self.args]

    def start(self):
        self.started_at = time.monotonic()
        self.proc.start(sys.executable, ["-m", "workbench", *self.args])

    def cancel(self):
        """SIGTERM now (the child removes its temporary folder and exits 3), SIGKILL if it
        has not ended after :data:`KILL_AFTER_MS`."""
        if not self.isRunning():
            return
        self._cancelled = True
        self.proc.terminate()
        self._kill_timer.start()

    def _kill(self):
        if self.isRunning():
            self.proc.kill()

    def isRunning(self) -> bool:
        return self.proc.state() != QtCore.QProcess.ProcessState.NotRunning

    def wait(self, ms: int = 30000) -> bool:
        """Block until the child has ended (at most ``ms``; its end signals are then
        delivered); True if it has."""
        if not self.isRunning():
            return True
        return bool(self.proc.waitForFinished(int(ms)))

    def stop_now(self, grace_ms: int = 800) -> None:
        """End the child within about ``grace_ms`` (used when the window closes)."""
        if not self.isRunning():
            return
        self._cancelled = True
        self.proc.terminate()
        if not self.proc.waitForFinished(int(grace_ms)):
            self.proc.kill()
            self.proc.waitForFinished(1000)

    # --- output --------------------------------------------------------------------------
    def _read_stderr(self):
        self._err_buf += bytes(self.proc.readAllStandardError())
        *lines, self._err_buf = self._err_buf.split(b"\n")
        for raw in lines:
            self._line(raw.decode("utf-8", "replace").rstrip("\r"))

    def _line(self, text: str):
        if text.startswith(PROGRESS_PREFIX):
            try:
                d = json.loads(text[len(PROGRESS_PREFIX):])
                self.progressed.emit(float(d["fraction"]), str(d.get("message", "")))
                return
            except (ValueError, KeyError, TypeError):
                pass
        if text.strip():
            self.stderr_lines.append(text)
            self.line.emit(text)

    def _finished(self, code, status):
        self._kill_timer.stop()
        self._read_stderr()
        if self._err_buf:
            self._line(self._err_buf.decode("utf-8", "replace"))
            self._err_buf = b""
        crashed = status == QtCore.QProcess.ExitStatus.CrashExit
        self.exit_code = None if crashed else int(code)
        out = bytes(self.proc.readAllStandardOutput()).decode("utf-8", "replace")
        # a child that ended normally although cancel was asked had already finished its work
        # (its results folder is in place): that is a success, not a cancellation
        if self.exit_code == 3 or (self._cancelled and self.exit_code not in self.ok_codes):
            self.outcome = "cancelled"
        elif self.exit_code in self.ok_codes:
            try:
                self.result = (self._result_fn(out) if self._result_fn is not None else
                               ([ln for ln in out.splitlines() if ln.strip()] or [""])[-1])
                self.outcome = "ok"
            except Exception as exc:          # noqa: BLE001 - shown to the user
                self.outcome, self.message = "failed", f"unreadable output of the run: {exc}"
        else:
            why = ("crashed" if crashed else f"exit code {self.exit_code}")
            detail = "\n".join(self.stderr_lines[-20:])
            self.outcome = "failed"
            self.message = f"{detail}\n(workbench {self.args[0]} {why})".strip()
        self._emit_end()

    def _error(self, err):
        if err == QtCore.QProcess.ProcessError.FailedToStart:
            self.outcome = "failed"
            self.message = f"cannot start {sys.executable}: {self.proc.errorString()}"
            self._emit_end()

