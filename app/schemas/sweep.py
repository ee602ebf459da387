"""Parameter sweeps and maps (POST /api/agents/{id}/sweep)."""
from __future__ import annotations

from pydantic import BaseModel, Field

from .common import AnsweredBy, Finite
from .distribution import DecisionPoint

MAX_SWEEP_VALUES = 101
MAX_SWEEP_POINTS = 441      # a 21 x 21 map


class SweepRequest(DecisionPoint):
    """A decision point and the utility parameter(s) to sweep (the utility's, or the learner's)."""

    param: str = Field(description="a scalar parameter of the utility, e.g. 'deadline'")
    values: list[Finite] = Field(min_length=1, max_length=MAX_SWEEP_VALUES,
                                 description=f"the values to try, 1..{MAX_SWEEP_VALUES} finite numbers")
    param2: str | None = Field(None, description="a second scalar parameter: the sweep becomes a map over both")
    values2: list[Finite] | None = Field(None, min_length=1, max_length=MAX_SWEEP_VALUES,
                                         description=f"values of param2; len(values) * len(values2) <= {MAX_SWEEP_POINTS}")


class SweepPoint(BaseModel):
    value: float
    value2: float | None = None
    utility_spec: str
    learner: int
    answered_by: AnsweredBy
    greedy_action: int | None
    expected_utility: list[float | None]
    rollout_return: list[float]
    rollout_utility: float | None
    rollout_final_state: list[int | float]
    policy_value: float | None
    optimum_value: float | None
    optimum_first_action: int | None
    optimum_return: list[float]
    attains: bool | None
    caveats: list[str]


class SweepResponse(BaseModel):
    agent: str
    param: str
    param2: str | None = None
    values: list[float]
    values2: list[float] | None = None
    state: list[int | float]
    accrued: list[float]
    t: int
    objective_names: list[str]
    action_names: list[str]
    points: list[SweepPoint]
