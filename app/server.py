"""``mocdqn serve``: uvicorn for the HTTP API and a viser server (its own thread and port) for the 3-D view."""
from __future__ import annotations

import ipaddress
import socket
import sys

import torch
import uvicorn
import viser

from .main import create_app
from .settings import Settings

LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1"}


def is_loopback(host: str) -> bool:
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def banner(settings: Settings, http_port: int, viser_port: int) -> list[str]:
    """The lines `run` prints: both URLs, then an SSH forwarding hint (loopback) or a warning (elsewhere)."""
    host = settings.host
    shown = f"[{host}]" if ":" in host else host
    lines = [f"mocdqn dashboard: http://{shown}:{http_port}/  (API docs: http://{shown}:{http_port}/docs)",
             f"3-D view (viser): http://{shown}:{viser_port}/"]
    if is_loopback(host):
        lines.append("from another machine, forward both ports: "
                     f"ssh -L {http_port}:127.0.0.1:{http_port} -L {viser_port}:127.0.0.1:{viser_port} user@host")
    else:
        lines.append(f"WARNING: bound to {host}, not loopback: anyone who can reach this machine can use the dashboard "
                     "and start training runs; prefer --host 127.0.0.1 with SSH port forwarding")
    return lines


def run(settings: Settings | None = None) -> int:
    settings = settings or Settings()
    torch.set_num_threads(1)     # requests are small; one thread each keeps latency flat on 2 cores
    viser_server = viser.ViserServer(host=settings.host, port=settings.viser_port, verbose=False)
    try:
        app = create_app(settings, viser_server=viser_server)
        config = uvicorn.Config(app, host=settings.host, port=settings.port, log_level="warning")
        server = uvicorn.Server(config)
        http_port = settings.port
        if http_port == 0:
            # bind first so that the real port can be printed
            sock = socket.socket(socket.AF_INET6 if ":" in settings.host else socket.AF_INET)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((settings.host, 0))
            # listening before the banner: a client that connects on reading it is queued until uvicorn
            # accepts, not refused (bound alone, the port refused connections until uvicorn's start-up)
            sock.listen(2048)
            http_port = sock.getsockname()[1]
            sockets = [sock]
        else:
            sockets = None
        for line in banner(settings, http_port, viser_server.get_port()):
            print(line, file=sys.stderr if line.startswith("WARNING") else sys.stdout, flush=True)
        try:
            server.run(sockets=sockets)   # uvicorn handles SIGINT/SIGTERM: graceful shutdown, lifespan stops runs
        except KeyboardInterrupt:
            pass                          # uvicorn re-raises the captured Ctrl-C once it has shut down
        print("dashboard stopped", flush=True)
    finally:
        viser_server.stop()
    return 0
