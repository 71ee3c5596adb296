"""HTML to PDF with QtWebEngine ``printToPdf``, run in a child process.

The parent (CLI, study runner, tests) calls :func:`html_to_pdf`, which starts
``python -m workbench.reporting.pdf IN.html OUT.pdf`` with ``QT_QPA_PLATFORM=offscreen``
and a timeout, so that Qt is never loaded in the calling process. The child loads the
file (``load()``, no 2 MB ``setHtml`` limit), prints it to A4 with 15 mm margins, then stamps
"page i of n" at the foot of every page with pypdf (QtWebEngine draws no CSS margin boxes)
and turns the table of contents' ``#anchor`` links into PDF links if printToPdf left them
out. The output is written to a temporary file and renamed into place.

Root needs ``QTWEBENGINE_DISABLE_SANDBOX=1`` (otherwise the renderer hangs, hence the
timeout): it is set for the child when the parent runs as root.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Seconds before the child process is killed.
DEFAULT_TIMEOUT = 120.0


class PdfUnavailable(RuntimeError):
    """The PDF engine could not run; the message says what is missing."""


def pdf_engine_problem() -> str | None:
    """Why the PDF engine cannot run here, or None when it looks available.

    Checks only that the modules exist (cheap, no Qt import in this process).
    """
    import importlib.util

    # find_spec of a submodule would import PySide6 itself: look for the file instead
    try:
        spec = importlib.util.find_spec("PySide6")
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.submodule_search_locations:
        return "PySide6 is not installed (pip install pyside6)"
    for folder in spec.submodule_search_locations:
        if any(Path(folder).glob("QtWebEngineCore.*")):
            return None
    return "PySide6.QtWebEngineCore is not installed (pip install pyside6-addons)"


def _child_env() -> dict:
    env = dict(os.environ)
    env["QT_QPA_PLATFORM"] = "offscreen"
    env["WORKBENCH_PDF_PARENT"] = str(os.getpid())
    env.setdefault("QTWEBENGINE_CHROMIUM_FLAGS", "--disable-gpu --disable-logging")
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        env["QTWEBENGINE_DISABLE_SANDBOX"] = "1"
    return env


class PdfEngine:
    """A QtWebEngine child process started ahead of time, waiting for one page to print.

    Starting Qt and Chromium takes about a second; a study run starts the engine with its
    analyses (:meth:`start`) and hands it the finished HTML (:meth:`print`), so that the start
    costs nothing on the way to the PDF. The child lives in a process group of its own, dies
    with its parent (``PR_SET_PDEATHSIG``) and is killed by :meth:`close` if it was not used.
    """

    def __init__(self, proc, err_file):
        self._proc = proc
        self._err = err_file

    @classmethod
    def start(cls) -> "PdfEngine":
        """Start the child; raises :class:`PdfUnavailable` when QtWebEngine is missing."""
        problem = pdf_engine_problem()
        if problem:
            raise PdfUnavailable(problem)
        err = tempfile.TemporaryFile(mode="w+", encoding="utf-8", errors="replace")
        proc = subprocess.Popen([sys.executable, "-m", "workbench.reporting.pdf", "--serve"],
                                env=_child_env(), stdin=subprocess.PIPE,
                                stdout=subprocess.DEVNULL, stderr=err, text=True,
                                preexec_fn=_dies_with_parent)
        return cls(proc, err)

    def print(self, html_path, pdf_path, *, timeout: float = DEFAULT_TIMEOUT,
              notes: list | None = None, while_printing=None) -> Path:
        """Print ``html_path`` to ``pdf_path`` (atomically) and end the child;
        ``while_printing()`` runs here while the child prints (its exceptions propagate).

        Raises
        ------
        PdfUnavailable
            The child failed, died or did not finish within ``timeout`` s.
        """
        html_path = Path(html_path).resolve()
        pdf_path = Path(pdf_path).resolve()
        fd, tmp = tempfile.mkstemp(prefix=".report-", suffix=".pdf.part", dir=pdf_path.parent)
        os.close(fd)
        try:
            try:
                self._proc.stdin.write(json.dumps({"html": str(html_path), "pdf": tmp}) + "\n")
                self._proc.stdin.close()
            except (BrokenPipeError, OSError):
                pass                          # the child died early: its stderr says why
            t_end = time.monotonic() + timeout
            if while_printing is not None:
                while_printing()
            try:
                rc = _wait_exit(self._proc, max(0.0, t_end - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.close()
                raise PdfUnavailable(f"QtWebEngine did not finish printing within {timeout:g} s "
                                     "(as root it needs QTWEBENGINE_DISABLE_SANDBOX=1)") from None
            self._err.seek(0)
            stderr = self._err.read()
            if rc != 0 or os.path.getsize(tmp) == 0:
                lines = [ln for ln in stderr.strip().splitlines()
                         if ln.startswith("pdf:")] or stderr.strip().splitlines()[-3:]
                raise PdfUnavailable("QtWebEngine printToPdf failed: "
                                     + (" | ".join(lines) or f"exit code {rc}"))
            os.replace(tmp, pdf_path)
            tmp = None
            if notes is not None:
                notes.extend(ln[5:] for ln in stderr.splitlines()
                             if ln.startswith("pdf:") and "without" in ln)
        finally:
            if tmp is not None and os.path.exists(tmp):
                os.unlink(tmp)
            self.close()
        return pdf_path

    def close(self) -> None:
        """End the child and its Chromium processes (no-op once it has exited)."""
        if self._proc.poll() is None:
            try:
                os.killpg(self._proc.pid, 9)
            except (ProcessLookupError, PermissionError):
                self._proc.kill()
            self._proc.wait()
        for f in (self._proc.stdin, self._err):
            try:
                f.close()
            except (OSError, ValueError):
                pass


def _wait_exit(proc, timeout: float) -> int:
    """``proc.wait(timeout)`` that returns as soon as the child exits: ``Popen.wait`` with a
    timeout polls, sleeping up to 50 ms between looks; a pidfd (Linux) is readable at the
    exit itself."""
    try:
        fd = os.pidfd_open(proc.pid)
    except (AttributeError, OSError):       # not Linux >= 5.3, or the child is gone
        return proc.wait(timeout=timeout)
    try:
        import select

        if not select.select([fd], [], [], timeout)[0]:
            raise subprocess.TimeoutExpired(proc.args, timeout)
    finally:
        os.close(fd)
    return proc.wait()


def html_to_pdf(html_path: str | os.PathLike, pdf_path: str | os.PathLike, *,
                timeout: float = DEFAULT_TIMEOUT, notes: list | None = None,
                engine: PdfEngine | None = None, while_printing=None) -> Path:
    """Print an HTML file to PDF in a headless QtWebEngine child process.

    Parameters
    ----------
    html_path : path
        The self-contained HTML file.
    pdf_path : path
        Where to write the PDF (atomically: temporary file in the same folder, then rename).
    timeout : float
        Seconds before the child is killed.
    notes : list, optional
        Receives what the PDF lacks and why (e.g. no page numbers without pypdf).
    engine : PdfEngine, optional
        A child started ahead of time (:meth:`PdfEngine.start`); used up by this call.
    while_printing : callable(), optional
        Run in this process while the child prints.

    Returns
    -------
    Path
        ``pdf_path``.

    Raises
    ------
    PdfUnavailable
        When QtWebEngine is missing, the child fails or times out; the message says why.
    """
    engine = engine if engine is not None else PdfEngine.start()
    return engine.print(html_path, pdf_path, timeout=timeout, notes=notes,
                        while_printing=while_printing)


def _dies_with_parent() -> None:
    """In the forked child before exec: a process group of its own (QtWebEngine's helper
    processes join it) and SIGTERM when the parent dies, even by SIGKILL (Linux
    ``PR_SET_PDEATHSIG``, kept across exec); :func:`_kill_group_on_sigterm` then ends the
    whole group. Elsewhere only the process group is set."""
    os.setpgid(0, 0)
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, 15, 0, 0, 0)  # PR_SET_PDEATHSIG = 1, SIGTERM = 15
    except (OSError, AttributeError):
        pass


def _kill_group_on_sigterm(parent: int) -> None:
    """In the child: SIGTERM (from a dying parent, or anyone) kills this process group, the
    QtWebEngine processes included. A thread waits for the signal, so it is acted on while
    Qt's event loop runs in C++; the parent may have died before the death signal was armed."""
    import signal
    import threading

    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})

    def wait():
        signal.sigwait({signal.SIGTERM})
        os.killpg(0, signal.SIGKILL)

    threading.Thread(target=wait, name="pdf-sigterm", daemon=True).start()
    if os.getppid() != parent:
        os.killpg(0, signal.SIGKILL)


# --- post-processing with pypdf (in the child) -----------------------------------------
def _helvetica(writer):
    """A Helvetica font object (a standard PDF font: nothing is embedded) added to ``writer``."""
    from pypdf.generic import DictionaryObject, NameObject

    return writer._add_object(DictionaryObject({
        NameObject("/Type"): NameObject("/Font"), NameObject("/Subtype"): NameObject("/Type1"),
        NameObject("/BaseFont"): NameObject("/Helvetica"),
        NameObject("/Encoding"): NameObject("/WinAnsiEncoding")}))


def _append_text(writer, page, font_key: str, font_ref, ops: bytes) -> None:
    """Draw ``ops`` (PDF text operators using ``/font_key``) over a page: the font goes into
    the page's resources and the existing content is wrapped in q/Q, so that a dangling
    transform cannot move the text."""
    from pypdf.generic import ContentStream, DictionaryObject, NameObject

    res = page.get("/Resources")
    res = res.get_object() if res is not None else DictionaryObject()
    fonts = res.get("/Font")
    fonts = fonts.get_object() if fonts is not None else DictionaryObject()
    fonts[NameObject(font_key)] = font_ref
    res[NameObject("/Font")] = fonts
    page[NameObject("/Resources")] = res
    contents = page.get_contents()
    base = contents.get_data() if contents is not None else b""
    new = ContentStream(None, writer)
    new.set_data(b"q\n" + base + b"\nQ\n" + ops + b"\n")
    page.replace_contents(new)


def _write_in_place(writer, pdf_file, suffix: str) -> None:
    tmp = str(pdf_file) + suffix
    with open(tmp, "wb") as fh:
        writer.write(fh)
    os.replace(tmp, pdf_file)


def _number_pages(writer, *, font_size: float = 8.0, bottom_mm: float = 7.0,
                  label: str = "") -> int:
    """Draw "page i of n" centred at the foot of every page of ``writer``; returns n."""
    n = len(writer.pages)
    font_ref = _helvetica(writer)
    for i, page in enumerate(writer.pages, start=1):
        w = float(page.mediabox.width)
        x0 = float(page.mediabox.left)
        y0 = float(page.mediabox.bottom)
        text = f"{label}page {i} of {n}".encode("latin-1", "replace")
        text = text.replace(b"\\", b"\\\\").replace(b"(", b"\\(").replace(b")", b"\\)")
        tw = 0.5 * font_size * len(text)  # Helvetica average glyph width ~0.5 em
        x = x0 + (w - tw) / 2.0
        y = y0 + bottom_mm / 25.4 * 72.0
        ops = (b"q 0.35 g BT /WbPageNo %.2f Tf %.2f %.2f Td (" % (font_size, x, y)
               + text + b") Tj ET Q")
        _append_text(writer, page, "/WbPageNo", font_ref, ops)
    writer.add_metadata({"/Producer": "workbench (QtWebEngine, pypdf)"})
    return n


def stamp_page_numbers(pdf_file: str | os.PathLike, *, font_size: float = 8.0,
                       bottom_mm: float = 7.0, label: str = "") -> int:
    """Write "page i of n" centred at the foot of every page, in place.

    Uses pypdf to append a small content stream (Helvetica, a standard PDF font, so nothing
    is embedded). Returns the page count. Raises ImportError when pypdf is missing.
    """
    from pypdf import PdfReader, PdfWriter

    writer = PdfWriter(clone_from=PdfReader(str(pdf_file)))  # keeps named destinations, outline
    n = _number_pages(writer, font_size=font_size, bottom_mm=bottom_mm, label=label)
    _write_in_place(writer, pdf_file, ".stamp")
    return n


def _number_contents(writer, pages: dict[str, int]) -> int:
    """Write the page numbers of the table of contents into ``writer``; returns how many.

    Each contents entry is two links to its section on one line: the title, then a blank
    placeholder (``a.toc-page``) where the number goes. The number of ``#ID``'s page is written
    right-aligned in the placeholder's link rectangle (Helvetica, the report's muted grey), so
    one print gives the numbered contents. 0: no contents links found (the caller then prints a
    second time with the numbers filled in)."""
    done = 0
    font_ref = None
    for page in writer.pages[:3]:
        rows: dict[tuple, list] = {}
        for ref in page.get("/Annots") or []:
            a = ref.get_object()
            dest = a.get("/Dest")
            if a.get("/Subtype") != "/Link" or dest is None:
                continue
            name = str(dest).lstrip("/")
            if name not in pages:
                continue
            x0, y0, x1, y1 = (float(v) for v in a["/Rect"])
            rows.setdefault((name, round(y0)), []).append((x0, y0, x1, y1))
        ops = []
        for (name, _), rects in sorted(rows.items()):
            if len(rects) != 2:
                continue
            x0, y0, x1, y1 = max(rects)              # the placeholder: right of the title
            h = y1 - y0
            size = 0.78 * h
            text = str(pages[name]).encode("latin-1")
            width = 0.556 * size * len(text)        # Helvetica digits: 556/1000 em
            ops.append(b"BT /WbTocNo %.2f Tf %.2f %.2f Td (%s) Tj ET"
                       % (size, x1 - width, y0 + 0.24 * h, text))
        if not ops:
            continue
        font_ref = font_ref or _helvetica(writer)
        _append_text(writer, page, "/WbTocNo", font_ref,
                     b"q 0.353 g\n" + b"\n".join(ops) + b"\nQ")
        done += len(ops)
    return done


def _destination_pages(reader) -> dict[str, int]:
    out = {}
    for name, dest in reader.named_destinations.items():
        try:
            out[str(name).lstrip("/")] = reader.get_destination_page_number(dest) + 1
        except Exception:  # pragma: no cover - malformed destination
            continue
    return out


def anchor_pages(pdf_file: str | os.PathLike) -> dict[str, int]:
    """``{anchor id: 1-based page}`` of the PDF's named destinations (HTML ids). Needs pypdf."""
    from pypdf import PdfReader

    return _destination_pages(PdfReader(str(pdf_file)))


def finish_print(pdf_file: str | os.PathLike) -> tuple[dict[str, int], int, int]:
    """The printed PDF read and written once: the contents' page numbers
    (:func:`_number_contents`) and "page i of n" (:func:`stamp_page_numbers`), in place.
    Returns ``(anchor pages, contents numbers written, page count)``; when no contents
    number could be written, the file is left as printed (the caller prints again with the
    numbers in the page, then stamps the page numbers)."""
    from pypdf import PdfReader, PdfWriter

    reader = PdfReader(str(pdf_file))
    pages = _destination_pages(reader)
    writer = PdfWriter(clone_from=reader)
    done = _number_contents(writer, pages)
    if not done:
        return pages, 0, len(writer.pages)
    n = _number_pages(writer)
    _write_in_place(writer, pdf_file, ".stamp")
    return pages, done, n


#: fills ``<a class="toc-page" data-for="ID">`` with the page of ``#ID`` (second print, when
#: :func:`_number_contents` found no place to write them)
_TOC_JS = """
(function (pages) {
  var n = 0;
  document.querySelectorAll('.toc-page[data-for]').forEach(function (el) {
    var p = pages[el.getAttribute('data-for')];
    if (p) { el.textContent = String(p); n += 1; }
  });
  return n;
})(%s)
"""


def _child(html_file: str, pdf_file: str, timeout_ms: int = 90_000, page=None) -> int:
    """Run in the child process: load, print, number the contents and the pages (one pypdf
    pass; a second print when the contents have no links to write into)."""
    from PySide6.QtCore import QMarginsF, QTimer, QUrl
    from PySide6.QtGui import QPageLayout, QPageSize
    from PySide6.QtWidgets import QApplication
    from PySide6.QtWebEngineCore import QWebEnginePage

    app = QApplication.instance() or QApplication(["workbench-pdf"])
    page = page if page is not None else QWebEnginePage()
    state = {"rc": 3, "msg": "timed out"}

    state["pass"] = 1

    def on_printed(path, ok):
        state["rc"], state["msg"] = (0, "ok") if ok else (1, "printToPdf returned failure")
        if ok and state["pass"] == 1:
            state["pass"] = 2
            try:  # the contents' and the pages' numbers: written into this print
                pages, done, n = finish_print(pdf_file)
                if done:
                    state["stamped"] = n
                    app.quit()
                    return
            except Exception as exc:  # pypdf missing: contents without page numbers
                print(f"pdf: contents without page numbers ({type(exc).__name__})",
                      file=sys.stderr)
                app.quit()
                return
            # no contents links in the print: a second pass with the numbers in the page

            def reprint(n):
                if n:
                    page.printToPdf(pdf_file, state["layout"])
                else:
                    app.quit()

            page.runJavaScript(_TOC_JS % json.dumps(pages), 0, reprint)
            return
        app.quit()

    def on_loaded(ok):
        if not ok:
            state["rc"], state["msg"] = 1, f"could not load {html_file}"
            app.quit()
            return
        layout = QPageLayout(QPageSize(QPageSize.A4), QPageLayout.Portrait,
                             QMarginsF(15, 14, 15, 16), QPageLayout.Millimeter)
        state["layout"] = layout
        # give images and fonts an event-loop turn to settle
        QTimer.singleShot(0, lambda: page.printToPdf(pdf_file, layout))

    page.pdfPrintingFinished.connect(on_printed)
    page.loadFinished.connect(on_loaded)
    QTimer.singleShot(timeout_ms, app.quit)
    page.load(QUrl.fromLocalFile(os.path.abspath(html_file)))
    app.exec()
    if state["rc"] != 0:
        print(f"pdf: {state['msg']}", file=sys.stderr)
        return state["rc"]
    n = state.get("stamped") or stamp_page_numbers(pdf_file)
    print(f"pdf: {n} pages, page numbers stamped", file=sys.stderr)
    return 0


def _serve() -> int:
    """``--serve``: start Qt and Chromium (one blank page loaded), then read one JSON line
    ``{"html": IN, "pdf": OUT}`` from stdin and print it (:class:`PdfEngine`). End of input
    without a line: exit 0."""
    from PySide6.QtCore import QEventLoop, QTimer
    from PySide6.QtWidgets import QApplication
    from PySide6.QtWebEngineCore import QWebEnginePage

    app = QApplication.instance() or QApplication(["workbench-pdf"])
    page = QWebEnginePage()
    loop = QEventLoop()
    page.loadFinished.connect(lambda ok: loop.quit())
    QTimer.singleShot(30_000, loop.quit)
    page.setHtml("<!doctype html><html><body></body></html>")
    loop.exec()                               # the renderer process is up
    page.loadFinished.disconnect()
    try:  # imported while the analyses run: after the print it cost 0.3 s on the way to the PDF
        import pypdf  # noqa: F401
    except ImportError:
        pass
    line = sys.stdin.readline()
    if not line.strip():
        return 0
    job = json.loads(line)
    return _child(job["html"], job["pdf"], page=page)


if __name__ == "__main__":
    serve = sys.argv[1:] == ["--serve"]
    if not serve and len(sys.argv) != 3:
        print("usage: python -m workbench.reporting.pdf IN.html OUT.pdf | --serve",
              file=sys.stderr)
        sys.exit(2)
    if os.getpgid(0) == os.getpid():  # started by PdfEngine: in a process group of its own
        _kill_group_on_sigterm(int(os.environ.get("WORKBENCH_PDF_PARENT", os.getppid())))
    sys.exit(_serve() if serve else _child(sys.argv[1], sys.argv[2]))
