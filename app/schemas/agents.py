"""Agents: their description, loading a checkpoint, the states listing."""
from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from .common import Strict, UtilityJSON


class LearnerInfo(BaseModel):
    index: int
    utility: UtilityJSON
    spec: str


class SupportInfo(BaseModel):
    v_min: list[float]
    v_max: list[float]
    n_atoms: list[int]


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
    algorithm: Literal["mo-cdqn", "distributed"]
    steps: int
    source: Literal["shipped", "checkpoint", "run"]
    path: str
    has_timeline: bool


class LoadRequest(Strict):
    path: str = Field(description="directory relative to the checkpoints folder")


class StateRow(BaseModel):
    id: str
    state: list[int]
    label: str
    accrued: list[float]
    t: int
    on_greedy_path: bool
    terminal: bool


class StatesResponse(BaseModel):
    layout: dict[str, Any]
    start: str
    states: list[StateRow]
