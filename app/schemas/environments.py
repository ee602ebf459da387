"""The environments a run can train on (GET /api/environments)."""
from __future__ import annotations

from pydantic import BaseModel, Field


class EnvironmentInfo(BaseModel):
    name: str = Field(description="the name POST /api/runs takes as env")
    aliases: list[str]
    objective_names: list[str] = Field(description="every objective of the environment")
    default_objectives: list[int] = Field(description="the objectives kept when none are given")
    any_objectives: bool = Field(description="whether a run may keep another subset of objectives")
    action_names: list[str]
    default_gamma: float
    default_horizon: int
    deterministic: bool | None = Field(description="null: an environment without an exact model, whose probe "
                                                   "decides when its task is made")
    maps: list[str] = Field(description="the maps POST /api/runs takes as map (empty: no maps)")
    default_map: str | None
    default_utility: str = Field(description="the utility spec the training form suggests")
    exact_model: bool = Field(True, description="false: any other MO-Gymnasium environment (Monte-Carlo evaluation, "
                                                "encoding and support derived: README 'Your own environment')")
