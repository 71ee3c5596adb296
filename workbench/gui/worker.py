"""Long computations off the GUI thread: a QThread running ``fn(progress=..., cancel=...)``."""

from __future__ import annotations

import threading
import traceback

from PySide6 import QtCore

from workbench.errors import Cancelled, InputError, InputErrors


class Worker(QtCore.QThread):
    """Run ``fn(*args, progress=cb, cancel=cb, **kwargs)`` in a thread.

    ``progress(fraction, message)`` calls become :attr:`progressed` signals (queued to the GUI
    thread); :meth:`cancel` makes ``cancel()`` return True, and the computation is expected to
    raise :class:`workbench.errors.Cancelled` at its next check.

    Signals
    -------
    progressed(float, str)
    succeeded(object)
        The return value.
    failed(str)
        One-line message (input errors) or the traceback (bugs).
    was_cancelled()
    """

    progressed = QtCore.Signal(float, str)
    succeeded = QtCore.Signal(object)
    failed = QtCore.Signal(str)
    was_cancelled = QtCore.Signal()

    def __init__(self, fn, *args, parent=None, **kwargs):
        super().__init__(parent)
        self.fn, self.args, self.kwargs = fn, args, kwargs
        self._cancel = threading.Event()
        self.result = None
        self.outcome = None        # "ok", "failed", "cancelled"

    def cancel(self):
        self._cancel.set()

    def cancelled(self) -> bool:
        return self._cancel.is_set()

    def run(self):
        try:
            out = self.fn(*self.args, progress=self._progress, cancel=self.cancelled, **self.kwargs)
        except Cancelled:
            self.outcome = "cancelled"
            self.was_cancelled.emit()
            return
        except InputErrors as exc:
            self.outcome = "failed"
            self.failed.emit("\n".join(e.one_line() for e in exc.errors))
            return
        except InputError as exc:
            self.outcome = "failed"
            self.failed.emit(exc.one_line())
            return
        except Exception:
            if self._cancel.is_set():
                self.outcome = "cancelled"
                self.was_cancelled.emit()
                return
            self.outcome = "failed"
            self.failed.emit(traceback.format_exc())
            return
        self.result = out
        self.outcome = "ok"
        self.succeeded.emit(out)

    def _progress(self, fraction, message=""):
        try:
            self.progressed.emit(float(fraction), str(message))
        except RuntimeError:     # the receiver is gone
            pass
