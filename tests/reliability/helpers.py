"""Assertions and small utilities shared by the reliability tests."""
from __future__ import annotations

from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "agents"
LIMITS = {"max_concurrent_runs": 2, "max_body_bytes": 1_000_000, "max_steps": 100_000}   # the live servers'
TOY = {"env": "toy", "utility": "product", "seed": 0}
ENDED = ("finished", "failed", "cancelled")


def client_error(response: httpx.Response, status: int | tuple[int, ...], field: str | None = None) -> dict:
    """The one 4xx shape, ``{"detail": "<field>: <what is wrong and allowed>", "field": "<field>"}``.

    With ``field``, the error must name that field (or a path under it, ``utility`` -> ``utility.params.expr``).
    """
    statuses = (status,) if isinstance(status, int) else status
    assert response.status_code in statuses, (response.status_code, response.text[:500])
    body = response.json()
    assert isinstance(body, dict) and set(body) == {"detail", "field"}, body
    assert isinstance(body["field"], str) and body["field"], body
    assert body["detail"].startswith(body["field"] + ":"), body
    if field is not None:
        assert body["field"] == field or body["field"].startswith(field + "."), body
    return body


def child_pids() -> set[int]:
    """This process's child processes (the server's training workers), read from /proc: nothing is reaped."""
    pids: set[int] = set()
    for children in Path("/proc/self/task").glob("*/children"):
        pids.update(int(pid) for pid in children.read_text().split())
    return pids


def run_dir(checkpoints: Path, run_id: str) -> Path:
    return checkpoints / "dashboard-runs" / run_id
