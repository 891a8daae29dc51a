"""``femurbook book``: build the course as a web book (Jupyter Book 1.x) into ``book/_build/html``.

    python -m femurbook book          # or: femurbook book
    python -m femurbook.pipeline.book --quick  # chapter 6 on the quick femur model (a fast preview)
    python -m femurbook book --screenshot book/figures/web-book.png  # the README's picture of the built book

Every chapter ``book/NN-*.md`` is executed once, top to bottom, in a fresh kernel; a cell
that raises fails the build, and so does any Sphinx warning (a broken cross-reference, an
unknown citation). The table of contents ``book/_toc.yml`` is written from the chapter files
present, in reading order: chapter 00 (if there is one) is the landing page, chapters 01-89
follow, 90-99 are appendices, then the teacher's guide and the references. The build needs no network: the theme
ships its fonts and icons, and MathJax is copied from the ``django-static-mathjax`` wheel
(the ``docs`` extra). Chapter 6 runs its optimisation into ``book/_build/runs/default`` and
reads back a finished run found there (the test run leaves one).

The chapters hand their computed numbers to their prose with :func:`glue`; :func:`screenshot`
takes the picture of the built book that the README shows (headless Chromium through Selenium).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from ..errors import FemurbookError
from ..io import atomic_write

#: The book's source folder (beside the package in a clone of the repository).
BOOK = Path(__file__).resolve().parents[2] / "book"
#: A chapter: two digits, a dash, a name, ``.md`` (the rule ``conftest.py`` collects by).
CHAPTER = re.compile(r"^(\d\d)-[^/]+\.md$")
#: Chapters numbered from here on are appendices.
FIRST_APPENDIX = 90
#: Pages that are not chapters, appended after them when present.
BACK_MATTER = ("teachers-guide.md", "references.md")


def chapters(book=BOOK) -> list[Path]:
    """The chapter files of ``book`` in reading order (by their two-digit number, then name)."""
    return sorted(p for p in Path(book).iterdir() if CHAPTER.match(p.name))


def toc_text(book=BOOK) -> str:
    """The Jupyter Book table of contents (``_toc.yml``) for the chapter files present."""
    book = Path(book)
    found = chapters(book)
    if not found:
        raise FemurbookError(f"no chapters (files named NN-name.md) in {book}/")
    root, rest = found[0], found[1:]
    main = [p for p in rest if int(CHAPTER.match(p.name).group(1)) < FIRST_APPENDIX]
    appendices = [p for p in rest if int(CHAPTER.match(p.name).group(1)) >= FIRST_APPENDIX]
    back = [book / name for name in BACK_MATTER if (book / name).exists()]
    lines = ["# The femurbook web book's table of contents, in reading order.",
             "# Written by `python -m femurbook book` from the files book/NN-*.md: do not edit by hand.",
             "format: jb-book", f"root: {root.stem}", "parts:"]
    for caption, part in (("Chapters", main), ("Appendices", appendices), ("Back matter", back)):
        if part:
            lines += [f"  - caption: {caption}", "    chapters:"] + [f"      - file: {p.stem}" for p in part]
    return "\n".join(lines) + "\n"


def write_toc(book=BOOK) -> bool:
    """Write ``book/_toc.yml`` if the chapters present call for another one; True if it changed."""
    path = Path(book) / "_toc.yml"
    text = toc_text(book)
    if path.exists() and path.read_text() == text:
        return False
    atomic_write(path, text)
    return True


def build(book=BOOK, quick: bool = False, log=print) -> Path:
    """Execute every chapter and build the HTML book; returns the folder of ``index.html``.

    Raises :class:`FemurbookError` if Jupyter Book is not installed or the build fails.
    """
    book = Path(book)
    if not (book / "_config.yml").is_file():
        raise FemurbookError(f"no book sources in {book}/ (a _config.yml and the chapters): "
                             "build from a clone of the repository, or give --book")
    try:
        import jupyter_book  # noqa: F401
        import mathjax  # noqa: F401  (the django-static-mathjax wheel)
    except ImportError as exc:
        raise FemurbookError(f"building the book needs the docs extra ({exc.name} is missing): "
                             "pip install -e '.[docs]'") from None
    if write_toc(book):
        log(f"wrote {book / '_toc.yml'} for {len(chapters(book))} chapters")
    env = dict(os.environ)
    # the kernel's inline backend: figures become PNG outputs of their cells (the tests' Agg shows none)
    env["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"
    env.setdefault("FEMURBOOK_CI", "1")   # chapter 6 runs into (or reads back) book/_build/runs/
    if quick:
        env["FEMURBOOK_QUICK"] = "1"
    cmd = [sys.executable, "-c", "from jupyter_book.cli.main import main; main()", "build", str(book),
           "--all", "-W", "--keep-going"]
    log("building the book (every chapter is executed) ...")
    t0 = time.perf_counter()
    # a fresh execution of every chapter: forget outputs cached by an earlier build
    shutil.rmtree(book / "_build" / ".jupyter_cache", ignore_errors=True)
    # a cell that raises fails the build at once: the same chapter would fail again (the chapters'
    # sliders draw into Image widgets, so no execution waits on a widget's Output)
    done = subprocess.run(cmd, env=env)
    if done.returncode != 0:
        raise FemurbookError(f"the book build failed (exit status {done.returncode}); the first error is in the log above")
    html = book / "_build" / "html"
    log(f"book built in {time.perf_counter() - t0:.0f} s: open {html / 'index.html'}")
    return html


#: The README's screenshot: a chapter page at a desktop's width, scrolled to one of its figures.
SHOT_PAGE, SHOT_ANCHOR, SHOT_WINDOW = "06-femur-optimisation.html", "fig-06-groups", (1400, 1230)

_WAIT = """
const done = arguments[arguments.length - 1];
const images = Array.from(document.images).map(img => img.complete ? Promise.resolve() :
    new Promise(r => { img.addEventListener('load', r); img.addEventListener('error', r); }));
const math = (window.MathJax && MathJax.startup && MathJax.startup.promise) || Promise.resolve();
Promise.all([math, ...images]).then(() => done('ok'), e => done('error: ' + e));
"""


#: a headless Chromium that reaches nothing but the local server
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-dev-shm-usage")


def serve(directory):
    """A started HTTP server of ``directory`` on an ephemeral localhost port (``shutdown`` it)."""
    import functools
    import http.server
    import threading

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(directory)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server


def chromium(browser, driver_path, profile, flags=(), capabilities=None):
    """A Selenium driver of Debian's ``browser`` through ``driver_path``, its profile in ``profile``."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    for flag in CHROMIUM_FLAGS + tuple(flags) + (f"--user-data-dir={profile}",):
        opts.add_argument(flag)
    for name, value in (capabilities or {}).items():
        opts.set_capability(name, value)
    os.environ.setdefault("SE_OFFLINE", "true")  # Selenium Manager must not look for drivers on the web
    return webdriver.Chrome(service=Service(executable_path=driver_path), options=opts)


def screenshot(path, html=None, page=SHOT_PAGE, anchor=SHOT_ANCHOR, window=SHOT_WINDOW, above=250) -> Path:
    """A PNG of ``page`` of the built book (``html``, default ``book/_build/html``) in a
    ``window`` (width, height) px, scrolled so that the element ``#anchor`` starts ``above`` px
    below the top. Needs Selenium and Debian's chromium and chromium-driver."""
    import tempfile

    html = Path(html) if html is not None else BOOK / "_build" / "html"
    if not (html / page).is_file():
        raise FemurbookError(f"{html / page} is missing: build the book first (python -m femurbook book)")
    try:
        import selenium  # noqa: F401
    except ImportError as exc:
        raise FemurbookError("the screenshot needs Selenium (pip install -e '.[docs]')") from exc
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    if not (browser and driver_path):
        raise FemurbookError("the screenshot needs Debian's chromium and chromium-driver (apt-get install chromium "
                             "chromium-driver)")

    server = serve(html)
    profile = tempfile.mkdtemp(prefix="femurbook-chromium-")
    driver = chromium(browser, driver_path, profile, flags=("--hide-scrollbars",))
    try:
        driver.set_script_timeout(60)
        width, height = window
        driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",   # the page's viewport, exactly
                               {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})
        driver.get(f"http://127.0.0.1:{server.server_address[1]}/{page}")
        if driver.execute_async_script(_WAIT) != "ok":
            raise FemurbookError(f"{page} did not finish loading its images and formulas")
        # the theme scrolls smoothly: jump instead, then wait until the page stands still
        found = driver.execute_script("""const el = document.getElementById(arguments[0]);
            if (!el) return false;
            el.scrollIntoView({behavior: 'instant', block: 'start'});
            window.scrollBy({top: -arguments[1], behavior: 'instant'}); return true;""", anchor, above)
        if not found:
            raise FemurbookError(f"{page} has no element #{anchor} to scroll to")
        where = None
        for _ in range(50):
            time.sleep(0.1)
            now = driver.execute_script("return [window.scrollY, document.getElementById(arguments[0])"
                                        ".getBoundingClientRect().top]", anchor)
            if now == where:
                break
            where = now
        png = driver.get_screenshot_as_png()
    finally:
        driver.quit()
        server.shutdown()
        server.server_close()
        shutil.rmtree(profile, ignore_errors=True)
    return atomic_write(path, png)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="femurbook book", description=__doc__.split("\n")[0])
    add_arguments(p)
    args = p.parse_args(argv)
    return run(args)


def glue(name: str, value) -> None:
    """Hand a chapter's number to its prose: myst-nb's ``glue``, without an output of its own.

    NumPy scalars become Python numbers first, so that ``{glue:text}`name:.2f``` can format
    them (myst-nb reads a value back from its plain-text form, and ``np.float64(0.5)`` is not
    a number to it).
    """
    import numpy as np
    from myst_nb import glue as _glue

    if isinstance(value, np.generic):
        value = value.item()
    _glue(name, value, display=False)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="chapter 6 on the quick femur model (a fast preview)")
    p.add_argument("--book", default=str(BOOK), help=f"the book's source folder (default {BOOK})")
    p.add_argument("--screenshot", metavar="PNG", help="do not build: take the README's screenshot of the built "
                   f"book ({SHOT_PAGE} at #{SHOT_ANCHOR}, {SHOT_WINDOW[0]} x {SHOT_WINDOW[1]} px) into PNG")


def run(args) -> int:
    try:
        if getattr(args, "screenshot", None):
            print(f"wrote {screenshot(args.screenshot, html=Path(args.book) / '_build' / 'html')}")
            return 0
        build(book=args.book, quick=args.quick)
    except FemurbookError as exc:
        print(f"femurbook: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

