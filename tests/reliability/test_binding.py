"""Issue #6.6, exposure: ``mocdqn serve`` binds 127.0.0.1 by default (HTTP and the viser 3-D view),
binding elsewhere prints a warning, and CORS is off unless configured.

Real ``mocdqn serve`` processes (two, started together): one with the defaults, one with
``--host 0.0.0.0`` and ``MOCDQN_CORS_ORIGINS`` set; where each listens is read from the kernel's socket
table (/proc/net/tcp, tcp6), not from what the server says. tests/app/test_server.py checks the banner
text and a clean Ctrl-C.
"""
from __future__ import annotations

import ipaddress
import json
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

ALLOWED_ORIGIN = "http://localhost:5173"
OTHER_ORIGIN = "http://evil.example"
BANNER = re.compile(r"mocdqn dashboard: http://\S+?:(\d+)/.*\n3-D view \(viser\): http://\S+?:(\d+)/.*\n(.*)\n")

pytestmark = pytest.mark.skipif(not Path("/proc/net/tcp").is_file(), reason="reads Linux's /proc/net/tcp")


def listening_addresses(port: int, timeout: float = 30.0) -> set[str]:
    """The local addresses of the sockets listening on ``port``, once there are any (viser binds from its
    own thread, maybe just after the banner names its port)."""
    deadline = time.monotonic() + timeout
    while not (found := _listening(port)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return found


def _listening(port: int) -> set[str]:
    """State 0A (LISTEN) rows of /proc/net/tcp and tcp6 for ``port``."""
    found = set()
    for table in ("tcp", "tcp6"):
        path = Path("/proc/net") / table
        if not path.is_file():
            continue
        for line in path.read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, port_hex = local.split(":")
            if state == "0A" and int(port_hex, 16) == port:
                raw = bytes.fromhex(address)     # 32-bit words in host (little-endian) order
                found.add(str(ipaddress.ip_address(b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4)))))
    return found


@dataclass
class Served:
    process: subprocess.Popen
    banner: str
    http_port: int
    viser_port: int
    notice: str           # the line after the URLs: the SSH forwarding hint, or the warning

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"


def _start(args: list[str], env: dict, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mocdqn.cli", "serve", "--port", "0", "--viser-port", "0",
                             "--checkpoints", str(cwd), *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env, cwd=cwd)


def _banner(process: subprocess.Popen, timeout: float = 120.0) -> Served:
    text, deadline = "", time.monotonic() + timeout
    while not BANNER.search(text) and time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        text += line
    found = BANNER.search(text)
    assert found, text
    return Served(process, text, int(found.group(1)), int(found.group(2)), found.group(3))


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """``default``: ``mocdqn serve`` as installed; ``everywhere``: ``--host 0.0.0.0`` with CORS configured."""
    empty = tmp_path_factory.mktemp("no-agents")             # nothing to load: the servers start fast
    env = {k: v for k, v in os.environ.items() if not k.startswith("MOCDQN_")}
    env.update(MOCDQN_AGENTS_DIR=str(empty), MOCDQN_MAX_STEPS="1")
    processes = {
        "default": _start([], env, tmp_path_factory.mktemp("default")),
        "everywhere": _start(["--host", "0.0.0.0"], {**env, "MOCDQN_CORS_ORIGINS": json.dumps([ALLOWED_ORIGIN])},
                             tmp_path_factory.mktemp("everywhere")),
    }
    try:
        yield {name: _banner(p) for name, p in processes.items()}
    finally:
        for p in processes.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_default_settings_are_loopback_without_cors():
    from app.settings import Settings

    settings = Settings()
    assert settings.host == "127.0.0.1" and settings.cors_origins == []


def test_serve_binds_only_loopback_by_default(served):
    s = served["default"]
    assert "WARNING" not in s.banner and s.notice.startswith("from another machine, forward both ports: ssh -L")
    for port in (s.http_port, s.viser_port):
        addresses = listening_addresses(port)
        assert addresses and all(ipaddress.ip_address(a).is_loopback for a in addresses), (port, addresses)
    assert httpx.get(f"{s.url}/healthz", timeout=30).json()["status"] == "ok"


def test_cors_is_off_unless_configured(served):
    s = served["default"]
    simple = httpx.get(f"{s.url}/api/agents", headers={"Origin": OTHER_ORIGIN}, timeout=30)
    assert simple.status_code == 200 and "access-control-allow-origin" not in simple.headers
    preflight = httpx.options(f"{s.url}/api/runs", headers={"Origin": ALLOWED_ORIGIN,
                                                            "Access-Control-Request-Method": "POST"}, timeout=30)
    assert not any(h.startswith("access-control-") for h in preflight.headers), preflight.headers


def test_serve_elsewhere_warns(served):
    s = served["everywhere"]
    assert s.notice.startswith("WARNING: bound to 0.0.0.0, not loopback"), s.banner
    assert listening_addresses(s.http_port) == {"0.0.0.0"}
    assert listening_addresses(s.viser_port) == {"0.0.0.0"}


def test_cors_when_configured_allows_only_those_origins(served):
    s = served["everywhere"]
    preflight = httpx.options(f"{s.url}/api/runs", headers={"Origin": ALLOWED_ORIGIN,
                                                            "Access-Control-Request-Method": "POST"}, timeout=30)
    assert preflight.status_code == 200 and preflight.headers["access-control-allow-origin"] == ALLOWED_ORIGIN
    allowed = httpx.get(f"{s.url}/api/agents", headers={"Origin": ALLOWED_ORIGIN}, timeout=30)
    assert allowed.headers["access-control-allow-origin"] == ALLOWED_ORIGIN
    other = httpx.get(f"{s.url}/api/agents", headers={"Origin": OTHER_ORIGIN}, timeout=30)
    assert "access-control-allow-origin" not in other.headers
