"""The lessons' widgets in a real browser: JupyterLab on localhost, driven by headless Chromium.

nbval proves that every lesson cell runs; it cannot see whether a slider moves a number. These
tests open a lesson in JupyterLab, run its set-up cell and its widget cell, drag a slider with the
mouse and read what the page shows. Each saves a screenshot under ``tests/artifacts/`` and prints
its path.

They need Chromium (Debian's ``chromium`` package, at ``/usr/bin/chromium`` or named by
``MERGELAB_CHROMIUM``) and Playwright for Python (``pip install playwright``; no browser download:
Playwright drives the system Chromium). Without either they are skipped, with the reason (they
fail instead when MERGELAB_REQUIRE_BROWSER=1, as in ``.ci/run``).
Run them alone with ``pytest -m browser tests/test_browser.py``.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import time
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
    lesson = "04_action_shield.ipynb"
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
