"""The notebook edition and a chapter source in a real JupyterLab (headless Chromium, Selenium).

A JupyterLab server runs on 127.0.0.1 with the project's settings (``.jupyter/``) over a folder
holding the notebook edition and a copy of chapter 3's source. In the edition's chapter 3:
every solution folded in a closed ``<details>`` and its code collapsed, no raw MyST, *Run All*
without an error, a slider moved and its figure drawn again. The source ``03-crane.md`` opens
as a notebook from its path (the default viewer the project sets), and starting its kernel and
saving it leaves it byte for byte as it was.

Skipped when JupyterLab, Selenium, Chromium or chromedriver is missing; with
``FEMURBOOK_LAB_CHECK=1`` those are failures instead.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import nbformat
import pytest

from femurbook.pipeline import notebooks as nbk
from femurbook.pipeline.book import BOOK

REPO = BOOK.parent
REQUIRED = os.environ.get("FEMURBOOK_LAB_CHECK") == "1"
CHAPTER = "03-crane"
TOKEN = "femurbook-lab-test"
#: s for Run All of the chapter (as the cell time-out of the test run, pyproject.toml)
RUN_ALL_S = 900
#: the notebook in the tab in front (a tab behind it is hidden, not removed)
PANEL = ".jp-NotebookPanel:not(.lm-mod-hidden)"
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-sync",
                  "--disable-background-networking", "--disable-component-update", "--disable-dev-shm-usage",
                  "--window-size=1400,1000")


def _unavailable(reason):
    (pytest.fail if REQUIRED else pytest.skip)(reason)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def lab():
    """(base URL, Selenium driver, served folder): JupyterLab over the edition and chapter 3's source."""
    try:
        import jupyterlab  # noqa: F401
    except ImportError:
        _unavailable("JupyterLab is not installed (pip install -e '.[lab]')")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        _unavailable("selenium is not installed (pip install -e '.[docs]')")
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    if not (browser and driver_path):
        _unavailable("Debian's chromium and chromium-driver are needed (apt-get install chromium chromium-driver)")

    work = Path(tempfile.mkdtemp(prefix="femurbook-lab-"))
    root = work / "root"
    nbk.edition(root / "notebooks", log=lambda *a: None)
    (root / "book").mkdir()
    for name in (f"{CHAPTER}.md", "jupytext.toml"):
        shutil.copy(BOOK / name, root / "book" / name)
    # every cell in the page (JupyterLab 4 otherwise renders only the cells in view)
    tracker = work / "settings" / "@jupyterlab" / "notebook-extension" / "tracker.jupyterlab-settings"
    tracker.parent.mkdir(parents=True)
    tracker.write_text(json.dumps({"windowingMode": "none"}))
    env = dict(os.environ, JUPYTER_CONFIG_PATH=str(REPO / ".jupyter"), JUPYTERLAB_SETTINGS_DIR=str(work / "settings"),
               JUPYTERLAB_WORKSPACES_DIR=str(work / "workspaces"), JUPYTER_RUNTIME_DIR=str(work / "runtime"),
               PYTHONPATH=os.pathsep.join([str(REPO)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    env.pop("MPLBACKEND", None)   # the kernel's inline backend, as a student has it
    port = _free_port()
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", f"--port={port}", "--ip=127.0.0.1",
           f"--ServerApp.root_dir={root}", f"--IdentityProvider.token={TOKEN}",
           "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-root")
    log = open(work / "lab.log", "w")
    server = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    driver = None
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                urllib.request.urlopen(f"{base}/api/status?token={TOKEN}", timeout=5)
                break
            except OSError:
                if time.monotonic() > deadline or server.poll() is not None:
                    pytest.fail(f"JupyterLab did not start: {(work / 'lab.log').read_text()[-2000:]}")
                time.sleep(1)
        opts = webdriver.ChromeOptions()
        opts.binary_location = browser
        for flag in CHROMIUM_FLAGS + (f"--user-data-dir={work / 'chromium'}",):
            opts.add_argument(flag)
        os.environ.setdefault("SE_OFFLINE", "true")  # Selenium Manager must not look for drivers on the web
        driver = webdriver.Chrome(service=Service(executable_path=driver_path), options=opts)
        driver.set_page_load_timeout(120)
        yield base, driver, root
    finally:
        if driver is not None:
            driver.quit()
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
        log.close()
        shutil.rmtree(work, ignore_errors=True)


def _wait(driver, condition, timeout, what, seen=None):
    """Poll the page's JavaScript ``condition`` until it is true; on a time-out say what ``seen`` shows."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = driver.execute_script(condition)
        if value:
            return value
        time.sleep(1)
    shown = driver.execute_script(seen) if seen else None
    pytest.fail(f"timed out after {timeout} s waiting for {what}" + (f"; the page shows {shown}" if seen else ""))


def _open(driver, base, path):
    # a workspace of its own: JupyterLab restores no tab of an earlier page
    workspace = re.sub(r"\W", "-", path)
    driver.get(f"{base}/lab/workspaces/{workspace}/tree/{path}?token={TOKEN}")
    _wait(driver, f"return document.querySelectorAll('{PANEL} .jp-Cell').length > 10", 120,
          f"{path} to open as a notebook")
    # the kernel started and idle
    _wait(driver, f"const s = document.querySelector('{PANEL} .jp-Notebook-ExecutionIndicator');"
                  "return s && s.getAttribute('data-status') === 'idle';", 180, f"the kernel of {path}",
          "return Array.from(document.querySelectorAll('[data-status]')).map(e => e.className + '=' + "
          "e.getAttribute('data-status'));")


def _menu(driver, menu, item):
    from selenium.webdriver.common.by import By

    driver.find_element(By.XPATH, f"//li[contains(@class,'lm-MenuBar-item')][.//div[text()='{menu}']]").click()
    driver.find_element(By.XPATH, f"//li[contains(@class,'lm-Menu-item')][.//div[text()='{item}']]").click()


def _save(driver, path):
    """Save the open notebook (Ctrl+S) and wait for ``path`` to be written."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    mtime = path.stat().st_mtime_ns
    driver.execute_script(f"document.querySelector('{PANEL} .jp-Notebook').focus();")
    ActionChains(driver).key_down(Keys.CONTROL).send_keys("s").key_up(Keys.CONTROL).perform()
    deadline = time.monotonic() + 60
    while path.stat().st_mtime_ns == mtime:
        assert time.monotonic() < deadline, f"JupyterLab did not save {path.name}"
        time.sleep(0.5)
    time.sleep(1)


def test_the_edition_in_jupyterlab_folds_solutions_runs_and_its_slider_redraws(lab):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    base, driver, root = lab
    _open(driver, base, f"notebooks/{CHAPTER}.ipynb")
    source = (BOOK / f"{CHAPTER}.md").read_text(encoding="utf-8")
    text = driver.execute_script(
        "return Array.from(document.querySelectorAll('.jp-MarkdownCell .jp-RenderedMarkdown'))"
        ".map(e => e.textContent).join('\\n');")
    for raw in (":::{", "{cite", "{ref}", "{numref}"):
        assert raw not in text, f"raw MyST {raw!r} on the page"
    assert not re.search(r"^\(ch\d\d[\w-]*\)=\s*$", text, re.M)
    titles = re.findall(r"^:::\{dropdown\} (.*)$", source, re.M)
    deadline = time.monotonic() + 60      # the Markdown cells render one after another
    while True:
        details = driver.execute_script(
            "return Array.from(document.querySelectorAll('.jp-RenderedMarkdown details'))"
            ".map(d => [d.open, d.querySelector('summary').textContent]);")
        if len(details) >= len(titles) or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert [title for _, title in details] == titles
    text = driver.execute_script(           # every Markdown cell rendered now: no raw MyST in any
        "return Array.from(document.querySelectorAll('.jp-MarkdownCell .jp-RenderedMarkdown'))"
        ".map(e => e.textContent).join('\\n');")
    for raw in (":::{", "{cite", "{ref}", "{numref}"):
        assert raw not in text, f"raw MyST {raw!r} on the page"
    assert details and not any(is_open for is_open, _ in details), "a solution is open"
    collapsed = driver.execute_script("return document.querySelectorAll('.jp-Cell .jp-InputPlaceholder').length;")
    import jupytext

    hidden = [c for c in jupytext.reads(source, fmt="md:myst").cells
              if c.cell_type == "code" and "hide-cell" in c.metadata.get("tags", [])]
    assert collapsed == len(hidden)      # every solution's code cell, whatever form its tags take

    _menu(driver, "Run", "Run All Cells")
    # done: every shown prompt numbered (a collapsed cell shows none) and the kernel idle
    prompts = "Array.from(document.querySelectorAll('.jp-CodeCell .jp-InputPrompt')).map(e => e.textContent)"
    done = (f"const p = {prompts}.filter(t => t.trim() !== '');"
            f"const k = document.querySelector('{PANEL} .jp-Notebook-ExecutionIndicator');"
            "return p.length > 0 && p.every(t => /\\[\\d+\\]/.test(t)) && k.getAttribute('data-status') === 'idle';")
    _wait(driver, done, RUN_ALL_S, "Run All to finish", f"return {prompts};")
    # what ran, as JupyterLab saves it: every cell, the collapsed solutions too, without an error
    _save(driver, root / "notebooks" / f"{CHAPTER}.ipynb")
    saved = nbformat.read(root / "notebooks" / f"{CHAPTER}.ipynb", as_version=4)
    code = [c for c in saved.cells if c.cell_type == "code"]
    assert code and all(c.execution_count for c in code), [c.execution_count for c in code]
    errors = [o for c in code for o in c.outputs if o.output_type == "error"]
    assert not errors, errors[0]

    # the sliders: whole labels, and a move draws the figure again
    labels = driver.execute_script(
        "return Array.from(document.querySelectorAll('.widget-slider .widget-label'))"
        ".map(l => [l.textContent, l.scrollWidth <= l.clientWidth + 1]);")
    assert ["load angle (°)", True] in labels and ["target strain (µε)", True] in labels, labels
    box = driver.find_element(By.XPATH, "//div[contains(@class,'widget-vbox')]"
                                        "[.//*[contains(@class,'widget-label')"
                                        " and normalize-space(text())='load angle (°)']]")
    image = box.find_element(By.CSS_SELECTOR, ".widget-image")
    first = image.get_attribute("src")
    readout = box.find_element(By.CSS_SELECTOR, ".widget-slider .widget-readout")
    start = readout.text.strip()
    handle = box.find_element(By.CSS_SELECTOR, ".widget-slider .noUi-handle")
    handle.click()
    handle.send_keys(Keys.ARROW_RIGHT)
    deadline = time.monotonic() + 30
    while readout.text.strip() == start:
        assert time.monotonic() < deadline, "the load-angle slider did not move"
        time.sleep(0.5)
    deadline = time.monotonic() + 180
    while image.get_attribute("src") == first:
        assert time.monotonic() < deadline, "moving the load-angle slider did not draw the figure again"
        time.sleep(1)


def test_a_chapter_source_opens_as_a_notebook_and_saving_it_changes_no_byte(lab):
    base, driver, root = lab
    path = root / "book" / f"{CHAPTER}.md"
    before = path.read_bytes()
    _open(driver, base, f"book/{CHAPTER}.md")   # the default viewer: a notebook, not the text editor
    assert driver.execute_script("return document.querySelectorAll('.jp-FileEditor').length;") == 0
    front = driver.execute_script("return Array.from(document.querySelectorAll("
                                  "'#jp-main-dock-panel .lm-TabBar-tab.lm-mod-current')).map(t => t.textContent);")
    assert f"{CHAPTER}.md" in front, front
    _save(driver, path)
    assert path.read_bytes() == before, "opening and saving the chapter in JupyterLab changed it"
