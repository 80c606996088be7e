"""Real-browser fixtures: Debian's chromium driven by Playwright, a live viewer on 127.0.0.1.

Chromium comes from apt (installed here when missing; we run as root in CI). We
never run ``playwright install`` and never download a browser.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator

import pytest

CHROMIUM = "/usr/bin/chromium"
LAUNCH_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--enable-unsafe-swiftshader",
]
VIEWPORT = {"width": 1280, "height": 800}
LOCAL = ("http://127.0.0.1", "ws://127.0.0.1", "blob:", "data:", "about:")


def _ensure_chromium() -> str:
    if not os.path.exists(CHROMIUM):
        apt = shutil.which("apt-get")
        assert apt is not None, f"{CHROMIUM} is missing and apt-get is not available to install Debian's chromium"
        env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
        subprocess.run([apt, "update"], check=True, env=env, timeout=600)
        subprocess.run([apt, "install", "-y", "chromium"], check=True, env=env, timeout=900)
    assert os.path.exists(CHROMIUM), f"{CHROMIUM} still missing after apt-get install chromium"
    return CHROMIUM


@pytest.fixture(scope="session")
def browser() -> Iterator[object]:
    from playwright.sync_api import sync_playwright

    path = _ensure_chromium()
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=path, headless=True, args=LAUNCH_ARGS, timeout=30_000)
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    """The module's store directory (shared by the viewer and the API in the tests)."""
    return tmp_path_factory.mktemp("data")


@pytest.fixture(scope="module")
def viewer(data_dir):
    """A live viewer on a free 127.0.0.1 port, with the default robot and presets, its store in ``data_dir``."""
    from app.viewer.run import start_viewer

    running = start_viewer(host="127.0.0.1", port=0, data_dir=data_dir)
    yield running
    running.stop()


@pytest.fixture(scope="module")
def tab(browser, viewer):
    """One connected tab shared by a module's tests (opening a tab costs seconds under SwiftShader)."""
    page, client = open_viewer(browser, viewer)
    yield page, client
    page.close()


def wait_until(page, predicate: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    """Poll ``predicate`` while letting Playwright pump its events (``page.wait_for_timeout``)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        page.wait_for_timeout(50)
    return predicate()


def open_viewer(browser, viewer):
    """A new tab on the viewer, connected and with the GUI built; returns ``(page, client_handle)``."""
    before = set(viewer.server.get_clients())
    page = browser.new_page(viewport=VIEWPORT)
    page.set_default_timeout(15_000)
    page.external_requests = []  # anything not on 127.0.0.1: the viewer must run offline
    page.on("request", lambda r: None if r.url.startswith(LOCAL) else page.external_requests.append(r.url))
    page.goto(viewer.url)
    page.get_by_text("Connected", exact=True).wait_for(timeout=30_000)
    page.locator("label", has_text="α [deg]").first.wait_for()
    assert wait_until(page, lambda: set(viewer.server.get_clients()) - before), "viewer never saw the tab connect"
    (client_id,) = set(viewer.server.get_clients()) - before
    return page, viewer.server.get_clients()[client_id]


def slider_parts(page, label: str):
    """``(root, thumb, number input)`` of the viser slider labelled ``label`` (Mantine DOM)."""
    uuid = page.locator("label", has_text=label).first.get_attribute("for")
    root = page.locator(f'[id="{uuid}"]')
    thumb = root.locator('[role="slider"]')
    number = root.locator("xpath=..").locator("input.mantine-NumberInput-input")
    return root, thumb, number


_SLIDER_VALUES_JS = """labels => labels.map(text => {
    const label = [...document.querySelectorAll('label')].find(l => l.textContent.trim().startsWith(text));
    const thumb = label && document.getElementById(label.htmlFor)?.querySelector('[role=slider]');
    return thumb ? parseFloat(thumb.getAttribute('aria-valuenow')) : null;
})"""


def slider_values(page, labels: list[str]) -> list[float | None]:
    """The values the page's sliders show (``aria-valuenow``), one browser round trip for all labels."""
    return page.evaluate(_SLIDER_VALUES_JS, labels)


def slider_value(page, label: str) -> float | None:
    return slider_values(page, [label])[0]
