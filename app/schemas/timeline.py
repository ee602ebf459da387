"""The training timeline of one decision point (GET /api/agents/{id}/timeline)."""
from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field


class TimelineResponse(BaseModel):
    state: list[int | float]
    accrued: list[float]
    t: int
    steps: list[int]
    pair: list[int]
    axes: list[list[float]]
    snapshots: list[dict[str, Any]] = Field(description=(
        'per snapshot {"steps", "actions": [{"mass": {"index": [k], "p": [P]}, "expected_return", "expected_utility"}], '
        '"greedy_action"}: an action\'s joint over the pair as its cells holding mass (index k = row * len(axes[1]) + '
        'column, row-major over axes[0] x axes[1]; P rounded to 6 decimals; every other cell 0)'))
    learner: int
    utility_spec: str = Field(description="the utility the snapshots' E[u] and greedy actions are scored with")
    scored_by: Literal["learner", "given"] = Field(
        description='"learner": the learner\'s own utility; "given": the utility asked for, re-scalarising the snapshot')
