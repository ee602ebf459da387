"""The policy map (POST /api/agents/{id}/policy)."""
from __future__ import annotations

from pydantic import BaseModel, Field

from .common import AnsweredBy, Strict, UtilitySpec


class PolicyRequest(Strict):
    """The utility (and learner) under which to judge the greedy action at every listed state."""

    utility: UtilitySpec | None = Field(None, description="utility scoring the actions (default: the learner's)")
    learner: int | None = Field(None, ge=0, description="learner index (default: resolved from the utility)")


class PolicyState(BaseModel):
    id: str
    state: list[int | float]
    accrued: list[float] = Field(description="the listing's accrued return for the state (GET /states)")
    t: int
    greedy_action: int | None = Field(description="null: no legal action has a finite learned E[u] here")
    optimal_actions: list[int] | None = Field(description="every action whose exact ESR is the best, to a relative 1e-6 "
                                                          "(null: the task has no exact model)")
    action_values: list[float | None] | None = Field(description="exact ESR of each action, then acting optimally "
                                                                 "(illegal: null; all null: no exact model)")
    expected_utility: list[float | None] | None = Field(None, description="the learned E[u] of each action (a task "
                                                                          "without an exact model)")
    regret: float | None = Field(description="best action value minus the greedy action's (0 when it is optimal; "
                                             "null without a greedy action)")
    optimal: bool | None = Field(description="null: no exact model to judge by")
    critic_tv: float | None = Field(description="total variation between the greedy action's learned distribution and the "
                                                "exact one it estimates (the action, then the learner's own greedy policy)")


class PolicySummary(BaseModel):
    states: int
    optimal: int | None
    worst_regret: float | None
    worst_state: str | None
    median_critic_tv: float | None
    worst_critic_tv: float | None
    worst_critic_state: str | None


class PolicyResponse(BaseModel):
    agent: str
    learner: int
    answered_by: AnsweredBy
    utility_spec: str
    action_names: list[str]
    states: list[PolicyState]
    summary: PolicySummary
    exact_model: bool = True
