"""The built web book, read in a real browser (headless Debian Chromium driven by Selenium).

Serves ``book/_build/html`` on 127.0.0.1 and opens every chapter page and the references:
no console errors, no request leaving localhost, every image loaded, every formula typeset
by the local MathJax without an error node, no raw MyST markup on the page, every internal
link pointing at a page and anchor that exist, dropdowns that open. At a phone's, a tablet's and a
desktop's width every figure is a numbered, captioned figure with alt text, shown large enough to
read, and the page leaks no markup (a literal ``$...$``, an object's repr, raw MyST, a citation
typed as text). A chapter page fills at most 15 screens of a 1400 x 900 px desktop window (the
chapters of ``LONG_PAGES``: their own budget). A screenshot of each page goes to
``book/_build/screenshots/``.

Skipped when the book has not been built (``python -m femurbook book``) or when Chromium,
chromedriver or Selenium is missing; with ``FEMURBOOK_BOOK_CHECK=1`` (set by ``.ci/run``)
those are failures instead.
"""
from __future__ import annotations

import base64
import functools
import os
import re
import shutil
import tempfile
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

from femurbook.pipeline.book import BACK_MATTER, BOOK, chapters

HTML = Path(os.environ.get("FEMURBOOK_BOOK_HTML", BOOK / "_build" / "html"))  # another build: for checking one
SHOTS = BOOK / "_build" / "screenshots"
REQUIRED = os.environ.get("FEMURBOOK_BOOK_CHECK") == "1"
PAGES = [p.stem + ".html" for p in chapters(BOOK)] + [Path(n).stem + ".html" for n in BACK_MATTER
                                                       if (BOOK / n).exists()]
#: MyST source that must never reach a reader: directives, roles, target labels.
#: (A role counts with its backtick: a code cell may well print an f-string's "{ref}".)
RAW_MYST = re.compile(r"```\{|:::\{|\{(?:ref|numref|eq|doc|cite(?::\w+)?|math|term)\}`|"
                      r"^\((?:ch\d\d[\w-]*)\)=\s*$", re.M)


def _unavailable(reason):
    (pytest.fail if REQUIRED else pytest.skip)(reason)


def _binary(*names):
    for n in names:
        path = shutil.which(n)
        if path:
            return path
    return None


@pytest.fixture(scope="module")
def site():
    """(base URL, Selenium driver) with the built book served on an ephemeral localhost port."""
    if not (HTML / "index.html").exists():
        _unavailable(f"the web book is not built ({HTML}/index.html missing): run `python -m femurbook book`")
    try:
        import selenium  # noqa: F401
    except ImportError:
        _unavailable("selenium is not installed (pip install -e '.[docs]')")
    browser, driver_path = _binary("chromium", "chromium-browser"), _binary("chromedriver")
    if not (browser and driver_path):
        _unavailable("Debian's chromium and chromium-driver are needed (apt-get install chromium chromium-driver)")

    from femurbook.pipeline.book import chromium, serve

    server = serve(HTML)
    profile = tempfile.mkdtemp(prefix="femurbook-chromium-")
    driver = chromium(browser, driver_path, profile, flags=("--window-size=1280,1000",),
                      capabilities={"goog:loggingPrefs": {"browser": "ALL", "performance": "ALL"}})
    driver.set_page_load_timeout(60)
    driver.set_script_timeout(60)
    SHOTS.mkdir(parents=True, exist_ok=True)
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/", driver
    finally:
        driver.quit()
        server.shutdown()
        server.server_close()
        shutil.rmtree(profile, ignore_errors=True)


@functools.lru_cache(maxsize=None)
def _ids(path: Path) -> frozenset:
    return frozenset(re.findall(r'\bid="([^"]+)"', path.read_text(errors="replace")))


def _broken_links(hrefs, base):
    broken = []
    for href in hrefs:
        if not href.startswith(base):
            continue
        parts = urlsplit(href)
        rel = unquote(parts.path)[1:] or "index.html"
        target = HTML / rel
        if target.is_dir():
            target = target / "index.html"
        if not target.is_file():
            broken.append(f"{href} (no such page)")
        elif parts.fragment and target.suffix == ".html" and unquote(parts.fragment) not in _ids(target):
            broken.append(f"{href} (no anchor #{parts.fragment})")
    return sorted(set(broken))


def _requests(driver):
    """URLs the page requested, from Chromium's performance log (network events)."""
    import json

    urls = []
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg.get("method") == "Network.requestWillBeSent":
            urls.append(msg["params"]["request"]["url"])
    return urls


def _screenshots(driver, page, tile=10000):
    """The whole page as PNGs of at most ``tile`` px height: NAME.png, NAME-2.png, ..."""
    height = int(driver.execute_script("return document.documentElement.scrollHeight"))
    stem = page.replace(".html", "")
    for old in SHOTS.glob(f"{stem}*.png"):
        old.unlink()
    for k, top in enumerate(range(0, height, tile), start=1):
        shot = driver.execute_cdp_cmd("Page.captureScreenshot", {
            "format": "png", "captureBeyondViewport": True,
            "clip": {"x": 0, "y": top, "width": 1280, "height": min(tile, height - top), "scale": 1}})
        (SHOTS / (f"{stem}.png" if k == 1 else f"{stem}-{k}.png")).write_bytes(base64.b64decode(shot["data"]))


WAIT_FOR_PAGE = """
const done = arguments[arguments.length - 1];
window.scrollTo(0, document.body.scrollHeight);  // wake any lazily loaded image
const images = Array.from(document.images).map(img => img.complete ? Promise.resolve() :
    new Promise(r => { img.addEventListener('load', r); img.addEventListener('error', r); }));
const math = (window.MathJax && MathJax.startup && MathJax.startup.promise) || Promise.resolve();
Promise.all([math, ...images]).then(() => { window.scrollTo(0, 0); done('ok'); }, e => done('error: ' + e));
"""

INSPECT = """
const main = document.querySelector('main') || document.body;
const mathNodes = Array.from(document.querySelectorAll('span.math, div.math'));
return {
  title: document.title,
  images: Array.from(document.images).map(i => [i.currentSrc.slice(0, 80), i.complete && i.naturalWidth > 0]),
  math: mathNodes.length,
  untypeset: mathNodes.filter(e => !e.querySelector('mjx-container')).map(e => e.textContent.slice(0, 60)),
  mathErrors: Array.from(document.querySelectorAll('mjx-merror, [data-mjx-error], .MathJax_Error'))
                .map(e => (e.getAttribute('data-mjx-error') || e.textContent).slice(0, 80)),
  mathjax: !!(window.MathJax && MathJax.version),
  text: main.innerText,
  prose: (() => { const c = main.cloneNode(true);
                  c.querySelectorAll('pre, .highlight, mjx-container').forEach(e => e.remove());
                  return c.textContent; })(),
  links: Array.from(document.querySelectorAll('a[href]')).map(a => a.href),
  searchBox: !!document.querySelector('form[action*="search"] input, input[name="q"]'),
  dropdowns: document.querySelectorAll('details.sd-dropdown, details.dropdown').length,
  hiddenCells: Array.from(document.querySelectorAll('.cell.tag_hide-cell')).map(
                 c => !!c.querySelector('details') && !c.querySelector('details').open),
};
"""


@pytest.mark.parametrize("page", PAGES)
def test_page_in_chromium(site, page):
    base, driver = site
    if not (HTML / page).exists():  # a chapter newer than the build, or a stale _toc.yml
        _unavailable(f"{page} is not in the built book: rebuild it (python -m femurbook book rewrites _toc.yml)")
    driver.get_log("browser"), driver.get_log("performance")  # start this page with empty logs
    driver.get(base + page)
    assert driver.execute_async_script(WAIT_FOR_PAGE) == "ok"
    info = driver.execute_script(INSPECT)

    _screenshots(driver, page)

    # the browser asks any server for /favicon.ico; the book has no icon, so that 404 is not the book's
    errors = [e["message"] for e in driver.get_log("browser")
              if e["level"] == "SEVERE" and not e["message"].startswith(base + "favicon.ico ")]
    assert not errors, f"console errors on {page}: {errors}"
    outside = [u for u in _requests(driver)  # the network, not the browser's own chrome:// pages
               if u.startswith(("http:", "https:", "ws:", "wss:", "ftp:")) and not u.startswith(base)]
    assert not outside, f"{page} requested resources outside the book: {outside[:5]}"
    failed = [src for src, ok in info["images"] if not ok]
    assert not failed, f"images that did not load on {page}: {failed}"
    source = (BOOK / page.replace(".html", ".md")).read_text()
    if page != "references.html" and re.search(r"\bplt\.|\bplots\.", source):
        assert info["images"], f"{page}: the chapter draws figures but the page shows none"
    if info["math"]:
        assert info["mathjax"], f"{page} has formulas but MathJax did not load"
        assert not info["untypeset"], f"formulas left untypeset on {page}: {info['untypeset'][:3]}"
    assert not info["mathErrors"], f"MathJax errors on {page}: {info['mathErrors'][:3]}"
    raw = sorted(set(m.group(0) for m in RAW_MYST.finditer(info["text"])))
    assert not raw, f"raw MyST markup visible on {page}: {raw}"
    # a Markdown table left as text: its rule row, "---" perhaps typeset as a dash
    tables = re.findall(r"\|\s*:?(?:-{3,}|[\u2013\u2014]+):?\s*\|", info["prose"])
    assert not tables, f"{page} shows a Markdown table as raw text"
    assert info["searchBox"], f"{page} has no search box"
    broken = _broken_links(info["links"], base)
    assert not broken, f"broken internal links on {page}: {broken}"
    assert all(info["hiddenCells"]), f"{page}: a hide-cell solution is not folded away"
    if info["dropdowns"]:  # a solution dropdown starts closed and opens on a click
        opened = driver.execute_script("""
            const d = document.querySelector('details.sd-dropdown, details.dropdown');
            const was = d.open; d.querySelector('summary').click(); return [was, d.open];""")
        assert opened == [False, True], f"{page}: the first dropdown does not open on a click"


#: Window widths a reader has: a phone, a tablet, a desktop (px).
WIDTHS = (400, 900, 1400)
#: A figure shown narrower than this share of its natural width is too small to read: its fonts,
#: drawn at 9 pt or more for a column about 750 px wide, would fall below about 6 pt.
SMALLEST_SCALE = 0.6
#: Pages not yet written to the figure and citation conventions (numbered, captioned figures with
#: alt text; citations through the bibliography). The integrator empties this set.
UNCONVERTED: set = set()   # pages exempt from the figure and citation checks: none


def _exempt(page):
    if page in UNCONVERTED:
        pytest.skip(f"{page} is not yet written to the book's figure and citation conventions (UNCONVERTED)")
#: an object's default repr, printed by a cell whose last line returns an object
OBJECT_REPR = re.compile(r"<[\w.]+ at 0x[0-9a-f]+>")
#: inline or display math that MathJax did not typeset: dollars around something formula-like
LITERAL_MATH = re.compile(r"\$[^$\s][^$\n]{0,300}?[^$\s]\$|\$\$")
#: MyST roles and directives that may appear without a backtick in prose (never in code: see RAW_MYST)
RAW_ROLE = re.compile(r"\{cite:[a-z]+\}|\{(?:ref|numref|eq|doc)\}")
#: a citation typed as text, not made by the bibliography: Frost (2003), Frost 2003,
#: Bergmann et al. 2001, (Bergmann et al., 2001), Smith and Jones (1999), (Frost, 2003)
_NAME = r"[A-Z][a-zà-ÿ'’-]+(?: [A-Z][a-zà-ÿ'’-]+)?"
PLAIN_CITATION = re.compile(
    rf"\b{_NAME} et al\.?,? \(?(?:1[6-9]|20)\d\d[a-z]?\b"                   # Bergmann et al. 2001
    rf"|\b{_NAME} (?:and|&) {_NAME},? \(?(?:1[6-9]|20)\d\d[a-z]?\b"          # Smith and Jones (1999)
    rf"|\b{_NAME},? \((?:1[6-9]|20)\d\d[a-z]?[,;)]"                           # Frost (2003)
    rf"|\(\s*{_NAME},? (?:1[6-9]|20)\d\d[a-z]?[,;)]")                         # (Frost, 2003)

FIGURES = """
const main = document.querySelector('main') || document.body;
const article = main.querySelector('article') || main;
return Array.from(article.querySelectorAll('img')).map(img => {
  const fig = img.closest('figure');
  const cap = fig && fig.querySelector('figcaption');
  const column = (img.closest('.cell_output, .output, figure') || article).parentElement.clientWidth;
  return {src: (img.getAttribute('src') || '').slice(0, 60), alt: img.getAttribute('alt') || '',
          shown: img.getBoundingClientRect().width, natural: img.naturalWidth, column: column,
          visible: img.getClientRects().length > 0 && !img.closest('details:not([open])'),
          number: cap ? (cap.querySelector('.caption-number') || {textContent: ''}).textContent.trim() : '',
          caption: cap ? (cap.querySelector('.caption-text') || {textContent: ''}).textContent.trim() : ''};
});
"""

#: the page's text a reader reads as prose: without code, formulas, links and the reference list
UNLINKED_PROSE = """
const c = (document.querySelector('main') || document.body).cloneNode(true);
c.querySelectorAll('pre, code, .highlight, mjx-container, a, .citation, .bibliography, nav, .toc')
 .forEach(e => e.remove());
return c.textContent.replace(/\\s+/g, ' ');
"""


def _open(driver, base, page, width):
    driver.set_window_size(width, 1000)
    driver.get(base + page)
    assert driver.execute_async_script(WAIT_FOR_PAGE) == "ok"


@pytest.mark.parametrize("width", WIDTHS)
@pytest.mark.parametrize("page", PAGES)
def test_figures_are_numbered_captioned_described_and_legible(site, page, width):
    """Every picture on the page is a numbered figure with a caption and alt text, and is shown at
    60 % of its natural width or more (on a phone, where no figure fits, it fills the column)."""
    base, driver = site
    _exempt(page)
    if not (HTML / page).exists():
        _unavailable(f"{page} is not in the built book: rebuild it (python -m femurbook book)")
    try:
        _open(driver, base, page, width)
        figures = driver.execute_script(FIGURES)
    finally:
        driver.set_window_size(1280, 1000)
    problems = []
    for f in figures:
        what = f"{f['number'] or 'an image'} ({f['src']})"
        if not re.fullmatch(r"Fig\. ?\d+(\.\d+)*", f["number"]):
            problems.append(f"{what} is not in a numbered figure")
        if len(f["caption"]) < 20:
            problems.append(f"{what} has no caption (a sentence on what to look at)")
        alt = f["alt"].strip()
        if len(alt) < 20 or re.fullmatch(r"\S+\.(?:png|jpe?g|gif|svg)|[\w./\\-]+", alt):
            problems.append(f"{what}: alt text {alt!r} does not describe the picture")
        if f["visible"] and f["natural"] > 0:
            fills_column = f["shown"] >= 0.95 * min(f["column"], f["natural"])
            if f["shown"] < SMALLEST_SCALE * f["natural"] and not (width < 600 and fills_column):
                problems.append(f"{what} shown at {f['shown']:.0f} px of its {f['natural']} px "
                                f"({f['shown'] / f['natural']:.0%}) at {width} px: too wide for the column")
    assert not problems, f"{page} at {width} px:\n  " + "\n  ".join(problems)


@pytest.mark.parametrize("page", PAGES)
def test_no_markup_leaks_into_the_page(site, page):
    """No literal $...$, no object repr (a cell's last line left without ``;``), no raw MyST role,
    no citation typed as text instead of made by the bibliography."""
    base, driver = site
    _exempt(page)
    if not (HTML / page).exists():
        _unavailable(f"{page} is not in the built book: rebuild it (python -m femurbook book)")
    _open(driver, base, page, 1280)
    info = driver.execute_script(INSPECT)
    prose = driver.execute_script(UNLINKED_PROSE)
    leaks = sorted(set(OBJECT_REPR.findall(info["text"])))
    leaks += sorted(set(LITERAL_MATH.findall(info["prose"])))
    leaks += sorted(set(RAW_ROLE.findall(info["prose"])))
    if page != "references.html":
        leaks += [f"plain-text citation {m!r}" for m in sorted(set(PLAIN_CITATION.findall(prose)))]
    assert not leaks, f"markup leaked into {page}: {leaks[:8]}"


def test_citations_are_one_link_each_and_the_reference_list_has_no_numbers(site):
    """A citation's link holds its author and year, Frost (2003), (Frost, 2003); the reference
    list shows no [1], [2], ... labels (author-year order is the order)."""
    base, driver = site
    for page in (p for p in PAGES if p not in UNCONVERTED and p != "references.html"):
        if not (HTML / page).exists():
            continue
        driver.get(base + page)
        cites = driver.execute_script("""return Array.from(document.querySelectorAll('.bibtex-citation'))
            .map(c => [c.textContent, Array.from(c.querySelectorAll('a')).map(a => a.textContent).join('')]);""")
        def bare(text):   # brackets, separators and spaces aside, the link text is the citation
            return re.sub(r"[()\[\];,\s]", "", text)
        partial = [whole for whole, linked in cites if bare(whole) != bare(linked)]
        assert not partial, f"{page}: citations linked only in part: {partial[:5]}"
    driver.get(base + "references.html")
    shown = driver.execute_script("""
        const entries = Array.from(document.querySelectorAll('div.citation, dl.citation > dt'));
        return [entries.length, entries.map(e => e.querySelector('.label')).filter(
            l => l && getComputedStyle(l).display !== 'none').map(l => l.textContent)];""")
    assert shown[0] >= 30, "the reference list is missing"
    assert not shown[1], f"the reference list is numbered: {shown[1][:5]}"


def test_search_finds_the_mechanostat(site):
    """The search box works offline: Sphinx's own index, searched in the page."""
    base, driver = site
    driver.get(base + "search.html?q=mechanostat")
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(driver, 30).until(
        lambda d: d.execute_script("return document.querySelectorAll('#search-results li').length") > 0)
    hits = driver.execute_script("return Array.from(document.querySelectorAll('#search-results li a'))"
                                 ".map(a => a.getAttribute('href'))")
    assert any("05-mechanostat" in h for h in hits), hits


#: is the element on screen: displayed, not hidden, and overlapping the viewport by a useful width
ON_SCREEN = """
const el = document.querySelector(arguments[0]);
if (!el) return 'missing';
const r = el.getBoundingClientRect(), cs = getComputedStyle(el);
return cs.display !== 'none' && cs.visibility !== 'hidden' && r.width > 100
       && Math.min(r.right, innerWidth) - Math.max(r.left, 0) > 100;
"""

#: click the first button matching the selector that the reader can see
CLICK_VISIBLE = """
const shown = Array.from(document.querySelectorAll(arguments[0])).filter(b => {
  const r = b.getBoundingClientRect(); return r.width > 0 && r.height > 0 && getComputedStyle(b).visibility !== 'hidden';
});
if (!shown.length) return false;
shown[0].click();
return true;
"""


@pytest.mark.parametrize("width", [400, 900])
@pytest.mark.parametrize("panel", [("primary", ".bd-sidebar-primary"), ("secondary", ".bd-sidebar-secondary")])
def test_the_chapter_drawer_and_the_page_contents_open_on_narrow_screens(site, width, panel):
    """On a phone (400 px) and a tablet (900 px) the chapter list and the page contents are either
    on the page already or open from the button a reader sees."""
    import time

    name, selector = panel
    base, driver = site
    driver.set_window_size(width, 900)
    try:
        driver.get(base + PAGES[1])
        if driver.execute_script(ON_SCREEN, selector) is True:
            return                                # shown beside the text at this width
        assert driver.execute_script(CLICK_VISIBLE, f".{name}-toggle"), f"no visible {name} toggle at {width} px"
        for _ in range(20):                       # the drawer slides in
            if driver.execute_script(ON_SCREEN, selector) is True:
                break
            time.sleep(0.1)
        assert driver.execute_script(ON_SCREEN, selector) is True, f"the {name} toggle opens nothing at {width} px"
    finally:
        driver.set_window_size(1280, 1000)


#: A desktop's window (px) and the most screens of it a chapter page may fill. Fifteen screens
#: is about a 20-minute read of prose and figures; a page longer than that has code or output a
#: reader scrolls past, to fold away (``hide-input``, ``hide-output``: opened on a click).
DESKTOP = (1400, 900)
MOST_SCREENS = 15
#: Chapters longer than that with their long code already folded, and the screens each may fill
#: (its height, folded, plus 5 %). Their prose, tables and exercises alone fill 10-14 screens
#: (chapters 5 and 6: 12,400 px, within the 3,500 words tests/test_prose.py allows) and their
#: figures 4-10 more, so only shorter prose, fewer figures or a chapter in two pages brings them
#: under MOST_SCREENS. Measured 1400 x 900 px, folded cells closed: chapter 3 21,568 px,
#: 4 20,850, 5 20,112, 6 23,847, 8 17,978.
LONG_PAGES = {"03-crane.html": 26, "04-femur-model.html": 25, "05-mechanostat.html": 24,
              "06-femur-optimisation.html": 28, "08-loads-and-supports.html": 21}


@pytest.mark.parametrize("page", [p for p in PAGES if p != "references.html"])
def test_chapter_pages_are_at_most_fifteen_desktop_screens_or_their_budget(site, page):
    """The page, folded cells closed, is no taller than ``MOST_SCREENS`` desktop windows (the
    chapters of ``LONG_PAGES``: no taller than they are)."""
    base, driver = site
    if not (HTML / page).exists():
        _unavailable(f"{page} is not in the built book: rebuild it (python -m femurbook book)")
    try:
        driver.set_window_size(*DESKTOP)
        driver.get(base + page)
        assert driver.execute_async_script(WAIT_FOR_PAGE) == "ok"
        height = driver.execute_script("return document.documentElement.scrollHeight")
    finally:
        driver.set_window_size(1280, 1000)
    most = LONG_PAGES.get(page, MOST_SCREENS)
    assert height <= most * DESKTOP[1], (
        f"{page} is {height:,} px long at {DESKTOP[0]} x {DESKTOP[1]} px ({height / DESKTOP[1]:.1f} screens): "
        f"more than {most}; fold long code or output cells (hide-input, hide-output)")
