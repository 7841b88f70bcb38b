"""The lessons' widgets in a real browser: JupyterLab on localhost, driven by headless Chromium.

nbval proves that every lesson cell runs; it cannot see whether a slider moves a number. These
tests open a lesson in JupyterLab, run its set-up cell and its widget cell, drag a slider with the
mouse and read what the page shows. Each saves a screenshot under ``tests/artifacts/`` and prints
its path.

The ``book`` tests open the static book instead (served from a folder on 127.0.0.1, with every
request off loopback refused): its pages draw the widgets from the state saved when the lessons
ran, with JavaScript served from the site, so they must show with no network. They use the book
in MERGELAB_BOOK_HTML where that is set (``.ci/run`` sets it to book/_build/html once the whole
book is built, and runs them then), else they build a book of lesson 02 alone in a temporary folder
(half a minute: the lesson runs).

They need Chromium (Debian's ``chromium`` package, at ``/usr/bin/chromium`` or named by
``MERGELAB_CHROMIUM``) and Playwright for Python (``pip install playwright``; no browser download:
Playwright drives the system Chromium). Without either they are skipped, with the reason (they
fail instead when MERGELAB_REQUIRE_BROWSER=1, as in ``.ci/run``).
Run them alone with ``pytest -m browser tests/test_browser.py``.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
import urllib.request
from contextlib import contextmanager
from pathlib import Path

import pytest

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "tests" / "artifacts"
CHROMIUM = os.environ.get("MERGELAB_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
SERVER_START_S = 120
"""How long JupyterLab may take to answer its first request."""
CELL_TIMEOUT_MS = 300_000
"""How long the set-up and widget cells may take to run (a cold kernel imports torch and highway-env)."""


def _missing(reason: str):
    """Skip, or fail where the run says the browser must be there (``.ci/run`` sets MERGELAB_REQUIRE_BROWSER=1)."""
    if os.environ.get("MERGELAB_REQUIRE_BROWSER") == "1":
        pytest.fail(f"{reason}, and MERGELAB_REQUIRE_BROWSER=1")
    pytest.skip(reason)


def _playwright():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("Playwright for Python is not installed (pip install playwright)")
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        _missing(f"no Chromium at {CHROMIUM} (apt-get install chromium, or set MERGELAB_CHROMIUM)")
    return sync_playwright


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """JupyterLab on 127.0.0.1 (random free port, a token, no browser), rooted at a copy of the
    lessons and data, so that nothing the lab saves touches the repository."""
    root = tmp_path_factory.mktemp("lab")
    shutil.copytree(ROOT / "lessons", root / "lessons", ignore=shutil.ignore_patterns("_build", ".ipynb_checkpoints"))
    shutil.copytree(ROOT / "data", root / "data")
    port, token = _free_port(), secrets.token_hex(16)
    env = {**os.environ, "MERGELAB_FAST": "1", "SDL_VIDEODRIVER": "offscreen",
           "JUPYTER_CONFIG_DIR": str(root / ".jupyter"), "JUPYTER_RUNTIME_DIR": str(root / ".runtime")}
    env.pop("MPLBACKEND", None)  # figures through matplotlib's inline backend, as a learner sees them
    # no "get notified about Jupyter news?" prompt over the screenshots
    (root / ".jupyter" / "labconfig").mkdir(parents=True)
    (root / ".jupyter" / "labconfig" / "page_config.json").write_text(
        json.dumps({"disabledExtensions": {"@jupyterlab/apputils-extension:announcements": True}}))
    log = open(root / "lab.log", "w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "jupyterlab", "--no-browser", "--allow-root", "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}",
         "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root}",
         # the app object for the test to drive; no news feed, no update check (nothing from the internet)
         "--LabApp.expose_app_in_browser=True", "--LabApp.news_url=None",
         "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"],
        cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + SERVER_START_S
        while True:
            try:
                with urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=5) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                log.flush()
                pytest.fail(f"JupyterLab did not start:\n{(root / 'lab.log').read_text()[-3000:]}")
            time.sleep(0.5)
        yield {"base": base, "token": token, "root": root}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


@pytest.fixture(scope="module")
def browser():
    sync_playwright = _playwright()
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


def _cell_index(notebook: Path, needle: str) -> int:
    """Index of the first code cell whose source contains ``needle`` (cells are found by content,
    since lessons gain and lose cells)."""
    cells = json.loads(notebook.read_text())["cells"]
    for i, cell in enumerate(cells):
        if cell["cell_type"] == "code" and needle in "".join(cell["source"]):
            return i
    raise AssertionError(f"no code cell of {notebook.name} contains {needle!r}")


def _first_code_cell(notebook: Path) -> int:
    cells = json.loads(notebook.read_text())["cells"]
    return next(i for i, c in enumerate(cells) if c["cell_type"] == "code")


def _open_and_run(page, lab, lesson: str, cells: list[int]):
    """Open ``lessons/<lesson>`` in JupyterLab, run the cells (by index) one after another, waiting
    for each to finish, and return a locator of the last one."""
    page.goto(f"{lab['base']}/lab/tree/lessons/{lesson}?token={lab['token']}")
    page.wait_for_function("() => window.jupyterapp && window.jupyterapp.shell.currentWidget"
                           f" && window.jupyterapp.shell.currentWidget.context"
                           f" && window.jupyterapp.shell.currentWidget.context.path.endsWith({json.dumps(lesson)})",
                           timeout=120_000)
    errors = page.evaluate("""async (cells) => {
        const app = window.jupyterapp;
        const panel = app.shell.currentWidget;
        await panel.context.ready;
        await panel.sessionContext.ready;
        const nb = panel.content;
        const errors = [];
        for (const i of cells) {
            nb.activeCellIndex = i;
            await app.commands.execute('notebook:run-cell');
            const model = nb.widgets[i].model;
            for (let k = 0; k < model.outputs.length; k++) {
                const out = model.outputs.get(k);
                if (out.type === 'error') errors.push(`cell ${i}: ${out.toJSON().ename}: ${out.toJSON().evalue}`);
            }
        }
        // mark the last cell's node: the notebook renders only the cells in view, so its position
        // among the page's cells is not its index in the notebook
        const last = nb.widgets[cells[cells.length - 1]];
        last.node.setAttribute('data-mergelab-test', 'widget-cell');
        nb.scrollToItem(cells[cells.length - 1], 'start');
        return errors;
    }""", cells)
    assert not errors, f"{lesson}: {errors}"
    return page.locator("[data-mergelab-test=widget-cell]")


def _drag_slider(page, cell, label: str, fraction: float) -> None:
    """Drag the handle of the slider labelled ``label`` in ``cell`` to ``fraction`` of its track, with the mouse."""
    slider = cell.locator(".widget-slider").filter(has=page.locator("label", has_text=label)).first
    track = slider.locator(".slider-container")
    handle = slider.locator(".noUi-handle").first
    track.wait_for(state="visible", timeout=60_000)
    box, hbox = track.bounding_box(), handle.bounding_box()
    page.mouse.move(hbox["x"] + hbox["width"] / 2, hbox["y"] + hbox["height"] / 2)
    page.mouse.down()
    page.mouse.move(box["x"] + fraction * box["width"], hbox["y"] + hbox["height"] / 2, steps=12)
    page.mouse.up()


def _wait_for_text_change(locator, before: str, timeout_s: float = 120.0) -> str:
    deadline = time.monotonic() + timeout_s
    text = locator.inner_text()
    while text == before and time.monotonic() < deadline:
        time.sleep(0.25)
        text = locator.inner_text()
    return text


def _wait_for_new_picture(locator, before: str | None, timeout_s: float = 120.0) -> str | None:
    """The ``src`` of the picture once it differs from ``before`` (the redraw has arrived)."""
    deadline = time.monotonic() + timeout_s
    src = locator.get_attribute("src")
    while src == before and time.monotonic() < deadline:
        time.sleep(0.25)
        src = locator.get_attribute("src")
    return src


def _screenshot(page, name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / name
    page.screenshot(path=str(path), full_page=False)
    print(f"screenshot: {path}")
    return path


@contextmanager
def _failure_screenshot(page, stem: str):
    """On a failure, save what the page showed as ``<stem>_failure.png`` before re-raising."""
    try:
        yield
    except BaseException:
        _screenshot(page, f"{stem}_failure.png")
        raise


def _new_page(browser):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.set_default_timeout(CELL_TIMEOUT_MS)
    return page


def test_fuzzy_panel_risk_slider_changes_eta(browser, lab):
    lesson = "02_fuzzy_cost_limits.ipynb"
    nb = lab["root"] / "lessons" / lesson
    widget_cell = _cell_index(nb, "FuzzyPanel(")
    page = _new_page(browser)
    with _failure_screenshot(page, "fuzzy_panel"):
        cell = _open_and_run(page, lab, lesson, [_first_code_cell(nb), widget_cell])
        readout = cell.locator(".widget-html", has_text="eta =").first
        readout.wait_for(state="visible", timeout=120_000)
        before = readout.inner_text()
        eta_before = float(re.search(r"eta = ([0-9.]+)", before).group(1))
        assert abs(eta_before - 0.0595) < 5e-4, before  # the paper's worked example: density 0.57, risk 45 %
        figure = cell.locator(".jp-OutputArea img").first  # the clipped sets, their union and the centroid
        figure.wait_for(state="visible", timeout=120_000)
        src_before = figure.get_attribute("src")
        cell.scroll_into_view_if_needed()
        _screenshot(page, "fuzzy_panel_before.png")

        _drag_slider(page, cell, "risk", 0.9)
        after = _wait_for_text_change(readout, before)
        src_after = _wait_for_new_picture(figure, src_before)
        eta_after = float(re.search(r"eta = ([0-9.]+)", after).group(1))
        risk_shown = cell.locator(".widget-slider", has=page.locator("label", has_text="risk")).locator(
            ".widget-readout").first.inner_text()
        _screenshot(page, "fuzzy_panel_after.png")
        assert after != before, "moving the risk slider did not change the panel's readout"
        assert float(risk_shown) > 60, f"the risk slider shows {risk_shown} after being dragged to 90 % of its track"
        assert eta_after > eta_before, f"a riskier user should be given a larger cost limit: {before!r} -> {after!r}"
        assert src_after != src_before, "the aggregation picture was not redrawn"


def test_shield_explorer_step_slider_changes_the_state(browser, lab):
    lesson = "05_action_shield.ipynb"
    nb = lab["root"] / "lessons" / lesson
    widget_cell = _cell_index(nb, "ShieldExplorer(")
    page = _new_page(browser)
    with _failure_screenshot(page, "shield_explorer"):
        cell = _open_and_run(page, lab, lesson, [_first_code_cell(nb), widget_cell])
        readout = cell.locator(".widget-html", has_text="t = ").first
        readout.wait_for(state="visible", timeout=120_000)
        before = readout.inner_text()
        figure = cell.locator(".jp-OutputArea img").first
        figure.wait_for(state="visible", timeout=120_000)
        src_before = figure.get_attribute("src")
        cell.scroll_into_view_if_needed()
        _screenshot(page, "shield_explorer_before.png")

        _drag_slider(page, cell, "step", 0.05)
        after = _wait_for_text_change(readout, before)
        src_after = _wait_for_new_picture(figure, src_before)
        _screenshot(page, "shield_explorer_after.png")
        t_before = float(re.search(r"t = ([0-9.]+) s", before).group(1))
        t_after = float(re.search(r"t = ([0-9.]+) s", after).group(1))
        assert t_after < t_before, f"dragging the step slider back should show an earlier state: {before!r} -> {after!r}"
        assert src_after != src_before, "the picture of the state was not redrawn"


# -- the static book, with no network ------------------------------------------------------------

BOOK_LESSON = "lessons/02_fuzzy_cost_limits.html"
"""The page of the fuzzy panel, relative to the site's folder."""
BOOK_BUILD_S = 900
"""How long the one-lesson book may take to build (the lesson runs in a fresh kernel)."""
LOOPBACK = {"127.0.0.1", "localhost", "::1"}
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"


def _jupyter_book() -> str:
    found = shutil.which("jupyter-book", path=os.path.dirname(sys.executable)) or shutil.which("jupyter-book")
    if not found:
        _missing("jupyter-book is not installed (pip install -e '.[docs]')")
    return found


def _build_one_lesson_book(root: Path) -> Path:
    """Build, in ``root``, a book of lesson 02 alone with the book's own configuration and its
    widget JavaScript (book/widget-js; the copy already fetched into book/_build is reused), and
    return the site's folder. Warnings are not errors here: the lesson links to pages this book
    lacks."""
    (root / "book").mkdir()
    for name in ("_config.yml", "widget-js"):
        shutil.copy2(ROOT / "book" / name, root / "book" / name)
    shutil.copytree(ROOT / "book" / "_static", root / "book" / "_static")
    (root / "book" / "intro.md").write_text("# mergelab\n\nLesson 02 alone, built for the browser tests.\n")
    (root / "book" / "_toc.yml").write_text(
        "format: jb-book\nroot: book/intro\nchapters:\n  - file: lessons/02_fuzzy_cost_limits\n")
    shutil.copytree(ROOT / "lessons", root / "lessons",
                    ignore=shutil.ignore_patterns("_build", ".ipynb_checkpoints", "__pycache__"))
    (root / "data").symlink_to(ROOT / "data")
    fetched = ROOT / "book" / "_build" / "widget-js"
    if fetched.is_dir():
        shutil.copytree(fetched, root / "book" / "_build" / "widget-js")
    env = {**os.environ, "MERGELAB_FAST": "1", "SDL_VIDEODRIVER": "offscreen",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    env.pop("MPLBACKEND", None)  # figures through matplotlib's inline backend, as in book/build
    log = root / "build.log"
    with open(log, "w") as out:
        steps = [["bash", "book/widget-js"],
                 [_jupyter_book(), "build", ".", "--config", "book/_config.yml", "--toc", "book/_toc.yml",
                  "--path-output", "book", "--all", "--keep-going"]]
        for step in steps:
            rc = subprocess.run(step, check=False, cwd=root, env=env, stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, timeout=BOOK_BUILD_S).returncode
            if rc != 0:
                break
    site = root / "book" / "_build" / "html"
    if rc != 0 or not (site / BOOK_LESSON).is_file():
        pytest.fail(f"the one-lesson book did not build (exit {rc}):\n{log.read_text()[-3000:]}")
    return site


@pytest.fixture(scope="module")
def book_site(tmp_path_factory) -> Path:
    """The built book's folder: MERGELAB_BOOK_HTML where set, else a one-lesson book built here."""
    given = os.environ.get("MERGELAB_BOOK_HTML")
    if given:
        site = Path(given).resolve()
        assert (site / BOOK_LESSON).is_file(), f"MERGELAB_BOOK_HTML={given} holds no {BOOK_LESSON}"
        return site
    _playwright()  # skip before the half-minute build where there is no browser to open it in
    return _build_one_lesson_book(tmp_path_factory.mktemp("book"))


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):
        pass


@contextmanager
def _serve(folder: Path):
    """Serve ``folder`` on 127.0.0.1 (a free port) from a thread; yield its address."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                             functools.partial(_QuietHandler, directory=str(folder)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)


@contextmanager
def _offline_page(browser):
    """A page in a fresh browser context whose every request to a host other than loopback is
    refused. Yields the page and what it asked for: ``loopback`` (URLs served), ``refused`` (URLs
    off loopback, aborted), ``failed`` (loopback requests that failed or got an HTTP error) and
    ``errors`` (uncaught JavaScript errors)."""
    context = browser.new_context(viewport={"width": 1400, "height": 1000}, service_workers="block")
    seen = {"loopback": [], "refused": [], "failed": [], "errors": []}

    def route(r):
        url = r.request.url
        if urllib.parse.urlsplit(url).hostname in LOOPBACK:
            seen["loopback"].append(url)
            r.continue_()
        else:
            seen["refused"].append(url)
            r.abort("internetdisconnected")

    def failed(request):
        if urllib.parse.urlsplit(request.url).hostname in LOOPBACK:
            seen["failed"].append(f"{request.url}: {request.failure}")

    def response(resp):
        if resp.status >= 400:
            seen["failed"].append(f"{resp.url}: HTTP {resp.status}")

    context.route("**/*", route)
    page = context.new_page()
    page.set_default_timeout(60_000)
    page.on("requestfailed", failed)
    page.on("response", response)
    page.on("pageerror", lambda exc: seen["errors"].append(str(exc)))
    try:
        yield page, seen
    finally:
        context.close()


THEME_ERRORS = ("Identifier 'THEBE_JS_URL' has already been declared",)
"""JavaScript errors of every page of the book, widgets or not, and harmless: the theme writes
thebe's configuration script twice into each page's head (thebe is off: nothing reads it)."""


def _settle(page) -> None:
    """Wait until the page's fonts and pictures are in, and a second more, so that what it asks for
    late (web fonts, MathJax's fonts) has been asked for. (Chromium's "network idle" is not used:
    some of the book's pages never reach it, with no request outstanding.)"""
    page.wait_for_function("""() => document.fonts.status === 'loaded'
                                    && Array.from(document.images).every(i => i.complete || i.loading === 'lazy')""")
    page.wait_for_timeout(1000)


@contextmanager
def _explain_timeout(seen, page_url: str):
    """A wait for a widget that times out fails with what the page asked for off loopback."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    try:
        yield
    except PlaywrightTimeout as exc:
        pytest.fail(f"{page_url}: no widget drawn ({str(exc).splitlines()[0]}); {len(seen['refused'])} request(s)"
                    f" off loopback refused: {seen['refused']}; JavaScript errors: {seen['errors']}")


def _assert_stayed_offline(seen, page_url: str) -> None:
    assert not seen["refused"], f"{page_url} asked for {len(seen['refused'])} URL(s) off loopback: {seen['refused']}"
    assert not seen["failed"], f"{page_url}: requests on loopback failed: {seen['failed']}"
    errors = [e for e in seen["errors"] if e not in THEME_ERRORS]
    assert not errors, f"{page_url}: JavaScript errors: {errors}"
    assert any(urllib.parse.urlsplit(u).path.endswith("/_static/jupyter-widgets/embed.js") for u in seen["loopback"]), \
        f"{page_url} did not load the widget bundle from the site"


@pytest.mark.book
def test_book_fuzzy_panel_shows_offline(browser, book_site):
    """Lesson 02's page, with no network: the fuzzy panel is drawn from its saved state (its
    sliders at the paper's worked example, the readout's eta and the aggregation picture)."""
    with _serve(book_site) as base, _offline_page(browser) as (page, seen):
        url = f"{base}/{BOOK_LESSON}"
        with _failure_screenshot(page, "book_fuzzy_panel_offline"), _explain_timeout(seen, url):
            page.goto(url, wait_until="load")
            risk = page.locator(".widget-subarea .widget-slider").filter(
                has=page.locator("label", has_text="risk")).first
            risk.wait_for(state="visible")
            readout = page.locator(".widget-subarea .widget-html", has_text="eta =").first
            readout.wait_for(state="visible")
            figure = page.locator(".widget-subarea .widget-output img").first
            figure.wait_for(state="visible")
            risk.scroll_into_view_if_needed()
            _settle(page)
            _screenshot(page, "book_fuzzy_panel_offline.png")
            text = readout.inner_text()
            eta = float(re.search(r"eta = ([0-9.]+)", text).group(1))
            assert abs(eta - 0.0595) < 5e-4, text  # the paper's worked example: density 0.57, risk 45 %
            assert float(risk.locator(".widget-readout").first.inner_text()) == 45.0
            assert figure.evaluate("img => img.complete && img.naturalWidth > 0"), "the saved picture did not load"
        print(f"{url}: {len(seen['loopback'])} requests served on loopback, {len(seen['refused'])} refused")
        _assert_stayed_offline(seen, url)


@pytest.mark.book
def test_book_every_widget_shows_offline(browser, book_site):
    """Every page of the book that displays widgets, with no network: each widget view is drawn
    (none missing from the saved state, none an error). A screenshot of each page's first widget."""
    pages = sorted(p for p in book_site.rglob("*.html")
                   if "_static" not in p.parts and WIDGET_VIEW in p.read_text(errors="replace"))
    assert any(p.relative_to(book_site).as_posix() == BOOK_LESSON for p in pages), \
        f"{BOOK_LESSON} shows no widget: was the widget state saved when the lesson ran?"
    with _serve(book_site) as base:
        for path in pages:
            views = path.read_text(errors="replace").count(f'type="{WIDGET_VIEW}"')
            with _offline_page(browser) as (page, seen):
                url = f"{base}/{path.relative_to(book_site).as_posix()}"
                with _failure_screenshot(page, f"book_{path.stem}_offline"), _explain_timeout(seen, url):
                    page.goto(url, wait_until="load")
                    page.wait_for_function(
                        """(n) => { const areas = document.querySelectorAll('.widget-subarea');
                                    return areas.length >= n
                                        && Array.from(areas).every(a => a.querySelector('.jupyter-widgets')); }""",
                        arg=views)
                    _settle(page)
                    shown = page.locator(".widget-subarea").count()
                    broken = page.get_by_text("Error displaying widget").count()
                    page.locator(".widget-subarea").first.scroll_into_view_if_needed()
                    _screenshot(page, f"book_{path.stem}_offline.png")
                print(f"{url}: {shown} of {views} widget views drawn, {len(seen['loopback'])} requests on loopback,"
                      f" {len(seen['refused'])} refused")
                assert shown == views, f"{url}: {shown} widgets drawn for {views} views"
                assert broken == 0, f"{url}: {broken} widget(s) show an error"
                _assert_stayed_offline(seen, url)
