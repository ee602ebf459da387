"""Shared helper of the dashboard benchmarks: the whole HTTP stack over a folder of agents."""
from __future__ import annotations

import argparse
import contextlib
import tempfile
from collections.abc import Iterator
from pathlib import Path

AGENTS = Path(__file__).resolve().parents[1] / "agents"


def agents_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--agents-dir", type=Path, default=AGENTS, help="folder of agents to serve (default: the shipped ones)")


@contextlib.contextmanager
def app_client(agents_dir: Path) -> Iterator:
    """A FastAPI TestClient of the dashboard serving ``agents_dir`` (one torch thread, a scratch
    checkpoints folder, viser on any free port)."""
    import torch
    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.settings import Settings

    torch.set_num_threads(1)
    settings = Settings(agents_dir=agents_dir, checkpoints_dir=Path(tempfile.mkdtemp()), viser_port=0)
    with TestClient(create_app(settings)) as client:
        yield client
