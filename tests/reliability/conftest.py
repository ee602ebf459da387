"""Reliability suite (issue #6): the dashboard as users meet it. A real uvicorn server on 127.0.0.1
and a free port (``benchmarks.load.LiveServer``, the browser tests' approach), real spawned training
workers, real files; nothing mocked.

Every module gets its own server and checkpoints folder (``live``), so that the runs, loaded agents
and concurrency limit of one module never leak into another; a module may change the limits with a
module-level ``SETTINGS = {...}``. The shipped agents are the repository's ``agents/`` (read only).

    root (checkpoints_dir)/toy      a copy of the shipped toy-product checkpoint
"""
from __future__ import annotations

import shutil
from pathlib import Path

import httpx
import pytest
import torch
from benchmarks.load import LiveServer

from .helpers import LIMITS, SHIPPED

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("checkpoints")
    shutil.copytree(SHIPPED / "toy-product", root / "toy")
    return root


@pytest.fixture(scope="module")
def live(request, checkpoints, viser_server) -> LiveServer:
    from app.main import create_app
    from app.settings import Settings

    limits = {**LIMITS, **getattr(request.module, "SETTINGS", {})}
    settings = Settings(agents_dir=SHIPPED, checkpoints_dir=checkpoints, **limits)
    with LiveServer(create_app(settings, viser_server=viser_server)) as server:
        yield server


@pytest.fixture(scope="module")
def api(live) -> httpx.Client:
    """An HTTP client of the module's live server."""
    with httpx.Client(base_url=live.url, timeout=120.0) as client:
        yield client
