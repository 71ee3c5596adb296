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

import os
import subprocess
import sys
import tempfile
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


def html_to_pdf(html_path: str | os.PathLike, pdf_path: str | os.PathLike, *,
                timeout: float = DEFAULT_TIMEOUT, notes: list | None = None) -> Path:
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

    Returns
    -------
    Path
        ``pdf_path``.

    Raises
    ------
    PdfUnavailable
        When QtWebEngine is missing, the child fails or times out; the message says why.
    """
    problem = pdf_engine_problem()
    if problem:
        raise PdfUnavailable(problem)
    html_path = Path(html_path).resolve()
    pdf_path = Path(pdf_path).resolve()
    env = dict(os.environ)
    env["QT_QPA_PLATFORM"] = "offscreen"
    env["WORKBENCH_PDF_PARENT"] = str(os.getpid())
    env.setdefault("QTWEBENGINE_CHROMIUM_FLAGS", "--disable-gpu --disable-logging")
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        env["QTWEBENGINE_DISABLE_SANDBOX"] = "1"
    fd, tmp = tempfile.mkstemp(prefix=".report-", suffix=".pdf.part", dir=pdf_path.parent)
    os.close(fd)
    try:
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "workbench.reporting.pdf", str(html_path), tmp],
                env=env, capture_output=True, text=True, timeout=timeout,
                preexec_fn=_dies_with_parent)
        except subprocess.TimeoutExpired:
            raise PdfUnavailable(f"QtWebEngine did not finish printing within {timeout:g} s "
                                 "(as root it needs QTWEBENGINE_DISABLE_SANDBOX=1)") from None
        if proc.returncode != 0 or os.path.getsize(tmp) == 0:
            lines = [ln for ln in (proc.stderr or "").strip().splitlines()
                     if ln.startswith("pdf:")] or (proc.stderr or "").strip().splitlines()[-3:]
            raise PdfUnavailable("QtWebEngine printToPdf failed: "
                                 + (" | ".join(lines) or f"exit code {proc.returncode}"))
        os.replace(tmp, pdf_path)
        tmp = None
        if notes is not None:
            notes.extend(ln[5:] for ln in (proc.stderr or "").splitlines()
                         if ln.startswith("pdf:") and "without" in ln)
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    return pdf_path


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
def stamp_page_numbers(pdf_file: str | os.PathLike, *, font_size: float = 8.0,
                       bottom_mm: float = 7.0, label: str = "") -> int:
    """Write "page i of n" centred at the foot of every page, in place.

    Uses pypdf to append a small content stream (Helvetica, a standard PDF font, so nothing
    is embedded). Returns the page count. Raises ImportError when pypdf is missing.
    """
    from pypdf import PdfReader, PdfWriter
    from pypdf.generic import (ContentStream, DictionaryObject, NameObject)

    reader = PdfReader(str(pdf_file))
    writer = PdfWriter(clone_from=reader)  # keeps the catalog: named destinations, outline
    n = len(writer.pages)
    font = DictionaryObject({
        NameObject("/Type"): NameObject("/Font"),
        NameObject("/Subtype"): NameObject("/Type1"),
        NameObject("/BaseFont"): NameObject("/Helvetica"),
        NameObject("/Encoding"): NameObject("/WinAnsiEncoding"),
    })
    font_ref = writer._add_object(font)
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
        res = page.get("/Resources")
        res = res.get_object() if res is not None else DictionaryObject()
        fonts = res.get("/Font")
        fonts = fonts.get_object() if fonts is not None else DictionaryObject()
        fonts[NameObject("/WbPageNo")] = font_ref
        res[NameObject("/Font")] = fonts
        page[NameObject("/Resources")] = res
        stream = ContentStream(None, writer)
        stream.set_data(ops)
        # wrap the existing content in q/Q so a dangling transform cannot move the stamp
        contents = page.get_contents()
        base = contents.get_data() if contents is not None else b""
        new = ContentStream(None, writer)
        new.set_data(b"q\n" + base + b"\nQ\n" + ops + b"\n")
        page.replace_contents(new)
    writer.add_metadata({"/Producer": "workbench (QtWebEngine, pypdf)"})
    tmp = str(pdf_file) + ".stamp"
    with open(tmp, "wb") as fh:
        writer.write(fh)
    os.replace(tmp, pdf_file)
    return n


def anchor_pages(pdf_file: str | os.PathLike) -> dict[str, int]:
    """``{anchor id: 1-based page}`` of the PDF's named destinations (HTML ids). Needs pypdf."""
    from pypdf import PdfReader

    reader = PdfReader(str(pdf_file))
    out = {}
    for name, dest in reader.named_destinations.items():
        try:
            out[str(name).lstrip("/")] = reader.get_destination_page_number(dest) + 1
        except Exception:  # pragma: no cover - malformed destination
            continue
    return out


#: fills ``<span class="toc-page" data-for="ID">`` with the page of ``#ID`` (second print)
_TOC_JS = """
(function (pages) {
  var n = 0;
  document.querySelectorAll('span.toc-page[data-for]').forEach(function (el) {
    var p = pages[el.getAttribute('data-for')];
    if (p) { el.textContent = String(p); n += 1; }
  });
  return n;
})(%s)
"""


def _child(html_file: str, pdf_file: str, timeout_ms: int = 90_000) -> int:
    """Run in the child process: load, print, number the contents, print again, stamp pages."""
    from PySide6.QtCore import QMarginsF, QTimer, QUrl
    from PySide6.QtGui import QPageLayout, QPageSize
    from PySide6.QtWidgets import QApplication
    from PySide6.QtWebEngineCore import QWebEnginePage

    app = QApplication.instance() or QApplication(["workbench-pdf"])
    page = QWebEnginePage()
    state = {"rc": 3, "msg": "timed out"}

    state["pass"] = 1

    def on_printed(path, ok):
        state["rc"], state["msg"] = (0, "ok") if ok else (1, "printToPdf returned failure")
        if ok and state["pass"] == 1:
            state["pass"] = 2
            try:  # second pass: page numbers in the table of contents
                import json

                pages = anchor_pages(pdf_file)
            except Exception as exc:  # pypdf missing: contents without page numbers
                print(f"pdf: contents without page numbers ({type(exc).__name__})",
                      file=sys.stderr)
                app.quit()
                return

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
        # give images and fonts one event-loop turn to settle
        QTimer.singleShot(200, lambda: page.printToPdf(pdf_file, layout))

    page.pdfPrintingFinished.connect(on_printed)
    page.loadFinished.connect(on_loaded)
    QTimer.singleShot(timeout_ms, app.quit)
    page.load(QUrl.fromLocalFile(os.path.abspath(html_file)))
    app.exec()
    if state["rc"] != 0:
        print(f"pdf: {state['msg']}", file=sys.stderr)
        return state["rc"]
    n = stamp_page_numbers(pdf_file)
    print(f"pdf: {n} pages, page numbers stamped", file=sys.stderr)
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print("usage: python -m workbench.reporting.pdf IN.html OUT.pdf", file=sys.stderr)
        sys.exit(2)
    if os.getpgid(0) == os.getpid():  # started by html_to_pdf: in a process group of its own
        _kill_group_on_sigterm(int(os.environ.get("WORKBENCH_PDF_PARENT", os.getppid())))
    sys.exit(_child(sys.argv[1], sys.argv[2]))
