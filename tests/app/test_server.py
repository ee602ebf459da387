"""app.server and ``mocdqn serve``: both URLs, the SSH hint or the warning, a clean Ctrl-C."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import urllib.request

from app.server import banner, is_loopback
from app.settings import Settings


def test_banner_loopback_has_ssh_line():
    lines = banner(Settings(), 8000, 8081)
    assert lines[0].startswith("mocdqn dashboard: http://127.0.0.1:8000/")
    assert "http://127.0.0.1:8081/" in lines[1]
    assert "ssh -L 8000:127.0.0.1:8000 -L 8081:127.0.0.1:8081 user@host" in lines[2]


def test_banner_elsewhere_warns():
    lines = banner(Settings(host="0.0.0.0"), 8000, 8081)
    assert lines[-1].startswith("WARNING") and "ssh" not in lines[-1].split(";")[0]
    assert is_loopback("::1") and is_loopback("localhost") and not is_loopback("0.0.0.0")


def test_serve_starts_and_stops_on_ctrl_c(tmp_path, settings):
    env = dict(os.environ, MOCDQN_AGENTS_DIR=str(settings.agents_dir))
    proc = subprocess.Popen([sys.executable, "-m", "mocdqn.cli", "serve", "--port", "0", "--viser-port", "0",
                             "--checkpoints", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env, cwd=tmp_path)
    try:
        lines, deadline = [], time.monotonic() + 60
        while time.monotonic() < deadline and not any("ssh -L" in x for x in lines):
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
        text = "".join(lines)
        ports = re.search(r"ssh -L (\d+):127\.0\.0\.1:\d+ -L (\d+):127\.0\.0\.1:\d+ user@host", text)
        assert ports, text
        http_port, viser_port = ports.groups()
        assert f"http://127.0.0.1:{viser_port}/" in text
        for _ in range(50):
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{http_port}/healthz", timeout=2) as r:
                    assert r.status == 200 and b'"ok"' in r.read()
                break
            except OSError:
                time.sleep(0.1)
        with urllib.request.urlopen(f"http://127.0.0.1:{viser_port}/", timeout=5) as r:
            assert r.status == 200                       # viser serves its client on its own port
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_serve_refuses_a_bad_port(capsys):
    from mocdqn.cli import main

    assert main(["serve", "--port", "70000"]) == 2
    err = capsys.readouterr().err
    assert "port:" in err and "65535" in err
