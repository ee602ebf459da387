"""The training timeline of one decision point (GET /api/agents/{id}/timeline)."""
from __future__ import annotations

from typing import Any

from pydantic import BaseModel


class TimelineResponse(BaseModel):
    state: list[int]
    accrued: list[float]
    t: int
    steps: list[int]
    pair: list[int]
    axes: list[list[float]]
    snapshots: list[dict[str, Any]]
