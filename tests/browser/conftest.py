"""Live dashboard for the browser tests: uvicorn (HTTP API + static front end) and viser in this process,
each on a free port, driven by the system Chromium through Playwright's sync API.

The DST agent is the shipped ``agents/dst-deadlines``; where it has not been trained (a fresh clone
before ``scripts/`` has produced it) a small DST family agent is trained into a temporary checkpoints
folder and loaded through ``POST /api/agents/load``, as a user would.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = Path(os.environ.get("MOCDQN_CHROMIUM", "/usr/bin/chromium"))
ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
SHIPPED_DST = "dst-deadlines"
FALLBACK_FAMILY = "dst-debt:debt=20,deadline=15..19"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    # WebGL without a GPU: SwiftShader, so that viser's three.js canvas renders headless.
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]

try:
    from playwright import sync_api as playwright_sync
except ImportError:  # the dev extra installs it; without it the browser tests skip rather than error
    playwright_sync = None


def _get_json(url: str, data: dict | None = None, timeout: float = 180.0):
    body = None if data is None else json.dumps(data).encode()
    request = urllib.request.Request(url, data=body, headers={"Content-Type": "application/json"},
                                     method="GET" if data is None else "POST")
    with urllib.request.urlopen(request, timeout=timeout) as response:
        return json.loads(response.read())


class LiveServer:
    """uvicorn in a daemon thread on a free port; ``url`` is its base, ``dst_agent`` the DST agent's id."""

    def __init__(self, checkpoints_dir: Path):
        import uvicorn
        import viser

        from app.main import create_app
        from app.settings import Settings

        self.checkpoints_dir = checkpoints_dir
        self.viser = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        settings = Settings(host="127.0.0.1", port=0, viser_port=0, checkpoints_dir=checkpoints_dir)
        app = create_app(settings, viser_server=self.viser)
        config = uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning", lifespan="on")
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, name="uvicorn-browser-tests", daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 60
        while not (self.server.started and self.server.servers):
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the dashboard did not start")
            time.sleep(0.05)
        port = self.server.servers[0].sockets[0].getsockname()[1]
        self.url = f"http://127.0.0.1:{port}"
        self.dst_agent: str | None = None

    def api(self, path: str, data: dict | None = None):
        return _get_json(self.url + path, data)

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=10)
        self.viser.stop()


@pytest.fixture(scope="session")
def live_server(tmp_path_factory):
    if playwright_sync is None:
        pytest.skip("playwright is not installed (pip install -e '.[dev]')")
    if not CHROMIUM.is_file():
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install -y chromium; .ci/run does it)")
    checkpoints = tmp_path_factory.mktemp("checkpoints")
    server = LiveServer(checkpoints)
    try:
        ids = [a["id"] for a in server.api("/api/agents")]
        if SHIPPED_DST in ids:
            server.dst_agent = SHIPPED_DST
        else:
            # Not trained yet in this checkout: a small family agent stands in (the tests check what the page
            # shows against what the API answers, not how well the agent learned).
            # Cached under artifacts/ (gitignored) so that reruns in one checkout do not retrain.
            cached = ARTIFACTS / "dst-fallback-agent"
            if not (cached / "config.json").is_file():
                subprocess.run([sys.executable, "-m", "mocdqn.cli", "train", "dst", "--family", FALLBACK_FAMILY,
                                "--steps", "200", "--eval-every", "100", "--eval-episodes", "1",
                                "--snapshot-every", "50", "--seed", "0", "--out", str(cached)],
                               check=True, cwd=REPO, capture_output=True, timeout=600)
            shutil.copytree(cached, checkpoints / "dst-small")
            server.dst_agent = server.api("/api/agents/load", {"path": "dst-small"})["id"]
        yield server
    finally:
        server.stop()


@pytest.fixture(scope="session")
def browser(live_server):
    with playwright_sync.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


class ConsoleLog:
    """Console errors and uncaught page errors of one page (the tests end by asserting there are none)."""

    def __init__(self, page):
        self.errors: list[str] = []
        page.on("console", lambda m: self.errors.append(f"console.{m.type}: {m.text}") if m.type == "error" else None)
        page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))


@pytest.fixture(scope="session")
def browser_context(browser):
    # One context for the session: its HTTP cache keeps plotly.js (4.6 MB) from being fetched per test.
    context = browser.new_context(viewport={"width": 1440, "height": 1000}, accept_downloads=True)
    yield context
    context.close()


@pytest.fixture
def page(browser_context):
    page = browser_context.new_page()
    page.console_log = ConsoleLog(page)
    # Generous: every wait is on one of the page's own ready signals (see test_dashboard.py), never on time,
    # and on a 2-core machine kept busy by a training run the same drawing can take several times as long.
    page.set_default_timeout(90_000)
    yield page
    page.close()


@pytest.fixture(scope="session")
def artifacts_dir():
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS
