"""Agents: their description, loading a checkpoint, the states listing."""
from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from .common import Strict, UtilityJSON


class LearnerInfo(BaseModel):
    index: int
    utility: UtilityJSON
    spec: str


class RangeInfo(BaseModel):
    name: str
    kind: Literal["scalar", "simplex", "box"] = Field(description="a number in [lo, hi], a weight vector on the "
                                                       "simplex, or a vector with every entry in [lo, hi]")
    lo: float
    hi: float
    size: int = Field(description="entries: 1 for a number, one per objective for a vector")


class ConditioningInfo(BaseModel):
    """A conditioned agent's utility family and the ranges its policy was learned over: any utility of
    the family inside them is answered by the policy for exactly its parameters."""

    spec: str
    name: str
    families: list[str] = Field(description="the utility families it answers (several: a union, 'weighted|ggi')")
    ranges: list[RangeInfo]
    fixed: dict[str, Any]
    dim: int
    home: UtilityJSON


class SupportInfo(BaseModel):
    v_min: list[float]
    v_max: list[float]
    n_atoms: list[int]
    values: list[list[float] | None] | None = Field(
        None, description="per objective, its atoms' values where they are given (not evenly spaced), else null; "
                          "absent when every axis is evenly spaced")


class AgentInfo(BaseModel):
    id: str
    title: str
    env: str
    map: str | None
    objectives: list[str]
    objective_indices: list[int]
    gamma: list[float]
    n_actions: int
    action_names: list[str]
    utility: UtilityJSON
    learners: list[LearnerInfo]
    support: SupportInfo
    algorithm: Literal["mo-cdqn", "distributed", "conditioned"]
    steps: int
    source: Literal["shipped", "checkpoint", "run"]
    path: str
    has_timeline: bool
    conditioning: ConditioningInfo | None = Field(None, description="a conditioned agent's family and ranges")


class LoadRequest(Strict):
    path: str = Field(description="directory relative to the checkpoints folder")


class StateRow(BaseModel):
    id: str
    state: list[int | float]
    label: str
    accrued: list[float]
    t: int
    on_greedy_path: bool
    terminal: bool
    visited: bool = Field(False, description="a state the agent's training visited (a task without an exact model)")


class StatesResponse(BaseModel):
    layout: dict[str, Any] = Field(description='what the page draws: kind "grid", "graph" or "tree" from the exact '
                                                'model, or "embedding" (2-D PCA points of the visited states)')
    start: str
    states: list[StateRow]
    exact_model: bool = Field(True, description="whether the task has an exact model (false: the states are the "
                                                "visited ones, there is no oracle: optimum and truth are null)")
