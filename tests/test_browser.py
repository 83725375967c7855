"""The course where students use it: JupyterLab in a real headless browser (Chromium from the distribution's
packages, driven by Playwright). Notebook 03's augmentation explorer renders, responds to a slider moved by
keyboard, shows exactly one, current, figure and sends nothing to the log console; notebook 00's figures render.

Needs `playwright` (pip) and a Chromium executable (`chromium` from the distribution; `$TDCR_CHROMIUM` to point
elsewhere). Skipped with a one-line reason where either is missing, except when `$TDCR_BROWSER_TEST=1` (CI),
where a missing one fails. Run it alone with `.venv/bin/python -m pytest tests/test_browser.py`; the screenshot of
the explorer after the slider moved lands in build/explorer.png.
"""
from __future__ import annotations

import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from tdcr_lite.runtime import switch

ROOT = Path(__file__).resolve().parent.parent
REQUIRED = switch("TDCR_BROWSER_TEST")
CHROMIUM = os.environ.get("TDCR_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
BROWSER_ARGS = ["--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync"]
TIMEOUT_S = 240  # for the whole notebook to run; it takes about 10 s


def _missing() -> str | None:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install playwright; no browser download is needed)"
    if not CHROMIUM:
        return "no chromium executable (install the distribution's chromium, or set TDCR_CHROMIUM)"
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        return f"TDCR_CHROMIUM={CHROMIUM}: no executable there"
    return None


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """JupyterLab on a copy of the repository, on 127.0.0.1 and a free port, with a token and its own config,
    data, runtime and settings folders; the kernel imports the copy's tdcr_lite. Shut down through its API."""
    reason = _missing()
    if reason:
        if REQUIRED:
            pytest.fail(f"browser test required (TDCR_BROWSER_TEST=1) but {reason}")
        pytest.skip(reason)
    tmp = tmp_path_factory.mktemp("lab")
    copy = tmp / "repo"
    shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns(".git", ".venv", "build", "__pycache__", "*.egg-info",
                                                              ".ipynb_checkpoints", "*.last.pt"))
    settings = tmp / "settings" / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True)
    (settings / "notification.jupyterlab-settings").write_text(json.dumps({"fetchNews": "false",
                                                                         "checkForUpdates": False}))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    token = secrets.token_hex(16)
    env = {**os.environ, "JUPYTER_CONFIG_DIR": str(tmp / "config"), "JUPYTER_DATA_DIR": str(tmp / "data"),
           "JUPYTER_RUNTIME_DIR": str(tmp / "runtime"), "IPYTHONDIR": str(tmp / "ipython"), "PYTHONPATH": str(copy)}
    env.pop("MPLBACKEND", None)
    env.pop("TDCR_FAST", None)
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
           f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={copy}",
           f"--LabApp.user_settings_dir={tmp / 'settings'}", "--LabApp.news_url=",
           "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-root")
    log = open(tmp / "lab.log", "w")
    proc = subprocess.Popen(cmd, env=env, cwd=copy, stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 60
        while True:
            try:
                urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=2)
                break
            except OSError:
                if time.time() > deadline or proc.poll() is not None:
                    raise RuntimeError(f"JupyterLab did not start: {(tmp / 'lab.log').read_text()[-2000:]}")
                time.sleep(0.5)
        yield {"base": base, "token": token, "copy": copy}
    finally:
        try:
            request = urllib.request.Request(f"{base}/api/shutdown?token={token}", method="POST")
            urllib.request.urlopen(request, timeout=10)
            proc.wait(timeout=20)
        except (OSError, subprocess.TimeoutExpired):
            proc.kill()  # fall back to its own process id
            proc.wait(timeout=10)
        log.close()


@pytest.fixture(scope="module")
def browser(lab):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
        yield b
        b.close()


def _open_and_run_all(browser, lab, notebook: str):
    """A page with the notebook open, every output cleared, every cell run and its last output back."""
    page = browser.new_page(viewport={"width": 1600, "height": 1000})
    errors = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    workspace = notebook.split("_")[0]  # a fresh workspace per notebook: nothing else open in it
    page.goto(f"{lab['base']}/lab/workspaces/nb{workspace}/tree/notebooks/{notebook}?reset&token={lab['token']}")
    page.wait_for_selector(".jp-NotebookPanel .jp-CodeCell", timeout=60_000)
    page.get_by_text("| Idle").wait_for(timeout=90_000)  # the kernel is up (status bar)
    _menu(page, "Edit", "Clear Outputs of All Cells")
    assert page.locator(".jp-CodeCell .jp-OutputArea-output").count() == 0
    _menu(page, "Run", "Run All Cells")
    deadline, started = time.time() + TIMEOUT_S, time.time()
    while True:  # full text content: JupyterLab leaves the visible text of off-screen cells empty
        prompts = [p.strip() for p in page.locator(".jp-CodeCell .jp-InputPrompt").all_text_contents()]
        if prompts and all(p.startswith("[") and p[1:-2].isdigit() for p in prompts):
            break
        if all(p in ("[ ]:", "") for p in prompts) and time.time() - started > 15:  # the click came too early
            _menu(page, "Run", "Run All Cells")
            started = time.time()
        assert time.time() < deadline, f"{notebook}: not finished after {TIMEOUT_S} s: {prompts}"
        time.sleep(0.5)
    page.wait_for_selector(".jp-Notebook-ExecutionIndicator[data-status='idle']", timeout=60_000)
    return page, errors


def _menu(page, menu: str, item: str) -> None:
    page.locator(".lm-MenuBar-itemLabel", has_text=menu).click()
    page.get_by_role("menuitem", name=item, exact=True).click()


def _no_error_outputs(page, notebook):
    errors = page.locator(".jp-OutputArea-output[data-mime-type='application/vnd.jupyter.stderr']")
    tracebacks = [t for t in page.locator(".jp-OutputArea-output").all_text_contents() if "Traceback" in t]
    assert not tracebacks, f"{notebook}: {tracebacks[0][:500]}"
    return errors


def _log_count(page) -> int:
    """The number on the log console's status-bar badge (0 when it shows none)."""
    text = "".join(page.locator(".jp-LogConsoleStatusItem").all_text_contents())
    digits = "".join(ch for ch in text if ch.isdigit())
    return int(digits) if digits else 0


def test_the_augmentation_explorer_renders_responds_and_shows_one_current_figure(browser, lab):
    page, console_errors = _open_and_run_all(browser, lab, "03_reference_augmentation.ipynb")
    _no_error_outputs(page, "03")
    cells = page.locator(".jp-CodeCell")
    explorer = next(cells.nth(i) for i in range(cells.count()) if cells.nth(i).locator(".widget-slider").count())
    assert explorer.locator(".widget-slider").count() >= 10
    assert explorer.locator(".widget-checkbox").count() == 5
    assert explorer.locator(".widget-dropdown").count() == 1
    images = explorer.locator(".jp-OutputArea img")
    assert images.count() == 1, f"{images.count()} figures in the explorer's output (a stale copy below the widget?)"
    before, logs_before = images.first.get_attribute("src"), _log_count(page)
    handle = explorer.locator(".widget-slider", has_text="bias_mm").locator(".noUi-handle")
    handle.focus()
    for _ in range(10):  # 10 steps of 1 mm: bias_mm 20 -> 30
        handle.press("ArrowRight")
    explorer.locator(".widget-slider", has_text="bias_mm").locator(".widget-readout").wait_for()
    deadline = time.time() + 30
    while images.first.get_attribute("src") == before:
        assert time.time() < deadline, "the explorer's figure did not change after the slider moved"
        time.sleep(0.2)
    assert "30.000" in explorer.locator(".widget-slider", has_text="bias_mm").locator(".widget-readout").inner_text()
    time.sleep(1.0)  # let any stray image arrive
    assert images.count() == 1, "after the slider moved the explorer's output holds more than one figure"
    assert _log_count(page) == logs_before == 0, "images reached the log console"
    ROOT.joinpath("build").mkdir(exist_ok=True)
    explorer.scroll_into_view_if_needed()
    explorer.screenshot(path=str(ROOT / "build" / "explorer.png"))
    # the figure the widget now shows was drawn with the new value (asked of the kernel, in a new cell)
    page.locator(".lm-MenuBar-itemLabel", has_text="Edit").click()  # leave the slider: command mode
    page.keyboard.press("Escape")
    cells.last.click()
    page.keyboard.press("Escape")
    page.keyboard.press("b")
    page.keyboard.press("Enter")
    page.keyboard.type('print("TITLE:", explorer.last["figure"]._suptitle.get_text())')
    page.keyboard.press("Shift+Enter")
    title = page.locator(".jp-OutputArea-output", has_text="TITLE:")
    title.wait_for(timeout=30_000)
    assert "bias +-30 mm" in title.inner_text()
    assert not console_errors, f"browser console errors: {console_errors[:3]}"
    page.close()


def test_notebook_00_figures_render(browser, lab):
    page, console_errors = _open_and_run_all(browser, lab, "00_meet_the_robot.ipynb")
    _no_error_outputs(page, "00")
    assert page.locator(".jp-OutputArea-output img").count() >= 5
    assert not console_errors, f"browser console errors: {console_errors[:3]}"
    page.close()
