"""Fixtures of the console tests: Debian's Chromium driven by Playwright, against a real
uvicorn (``tests/reliability/live.py``'s server, the lab building and a locate key).

Without /usr/bin/chromium (or the playwright package) the tests skip locally, naming what is
missing, and fail under CI (``CI=true``), where ``.ci/run`` installs Chromium.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest

from tests.reliability.live import Live, live_server

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
#: Screenshots of every view, to look at (runs/ is not committed).
SHOTS = ROOT / "runs" / "console-screenshots"
DESKTOP = {"width": 1366, "height": 900}
PHONE = {"width": 390, "height": 844}


def _missing(what: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{what} is required under CI (.ci/run installs it)")
    pytest.skip(f"{what} is not available: apt-get install -y chromium; pip install playwright")


# Package scope, not session: Playwright's sync API keeps an event loop running in the main
# thread while it is open, and later tests that call asyncio.run() (the CLI's) would fail.
@pytest.fixture(scope="package")
def browser() -> Iterator[Any]:
    if not CHROMIUM.exists():
        _missing(f"Chromium at {CHROMIUM}")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("The playwright package")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, headless=True)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    with live_server(tmp_path_factory.mktemp("console-server")) as server:
        yield server


@dataclass
class Tab:
    """A page in its own browser context (its own sessionStorage), watched: console errors,
    uncaught exceptions, requests to any other host (aborted), and every request URL."""

    page: Any
    context: Any
    origin: str
    errors: list[str] = field(default_factory=list)
    foreign: list[str] = field(default_factory=list)
    urls: list[str] = field(default_factory=list)

    def open(self, fragment: str = "") -> None:
        self.page.goto(f"{self.origin}/console/{fragment}")

    def sign_in(self, key: str) -> None:
        self.open()
        self.page.fill("#signin-key", key)
        self.page.click("#signin-form button[type=submit]")
        self.page.wait_for_selector("#view-buildings:not([hidden])")

    def shot(self, name: str) -> Path:
        SHOTS.mkdir(parents=True, exist_ok=True)
        path = SHOTS / f"{name}.png"
        self.page.screenshot(path=str(path), full_page=True)
        return path

    def assert_clean(self, allowed_statuses: tuple[int, ...] = ()) -> None:
        """No request left for another host; no console error but the browser's own line for
        each API refusal the test provoked on purpose (the statuses it names)."""
        assert not self.foreign, self.foreign
        unexpected = [
            e for e in self.errors if not any(f"status of {s} " in e for s in allowed_statuses)
        ]
        assert not unexpected, unexpected


@pytest.fixture
def tabs(browser: Any, live: Live) -> Iterator[Any]:
    """A factory of watched tabs at a viewport (desktop by default); closed after the test."""
    made: list[Tab] = []
    host = urlsplit(live.url).netloc

    def new(viewport: dict[str, int] = DESKTOP, scale: float = 1.0) -> Tab:
        context = browser.new_context(viewport=viewport, device_scale_factor=scale)
        page = context.new_page()
        tab = Tab(page, context, live.url)

        def route(r: Any) -> None:
            url = r.request.url
            tab.urls.append(url)
            if urlsplit(url).scheme in ("http", "https", "ws", "wss") and (
                urlsplit(url).netloc != host
            ):
                tab.foreign.append(url)
                r.abort()
            else:
                r.continue_()

        context.route("**/*", route)
        page.on("console", lambda m: m.type == "error" and tab.errors.append(m.text))
        page.on("pageerror", lambda exc: tab.errors.append(f"uncaught: {exc}"))
        made.append(tab)
        return tab

    yield new
    for tab in made:
        tab.context.close()
