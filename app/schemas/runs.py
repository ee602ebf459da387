"""Training runs (POST /api/runs and friends)."""
from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from .common import Finite, Strict, UtilitySpec


class RunRequest(Strict):
    env: str = Field(description="an environment of GET /api/environments (its name or an alias)")
    objectives: list[int] | None = None
    map: str | None = None
    utility: UtilitySpec | None = None
    utilities: list[UtilitySpec] | None = None
    family: str | None = Field(None, description="e.g. 'dst-debt:debt=20,deadline=15..19' (one learner each)")
    condition: str | None = Field(None, description="train one agent conditioned on a utility's parameters over "
                                                   "ranges, e.g. 'dst-debt:debt=5..23.7,deadline=10..25' or "
                                                   "'weighted:w=simplex' (instead of utility, utilities and family)")
    algo: Literal["mo-cdqn", "distributed", "conditioned"] | None = None
    steps: int = Field(gt=0, description="environment steps (at most Settings.max_steps)")
    seed: int = Field(0, ge=0, le=2**32 - 1, description="random seed, 0..2**32-1")
    n_atoms: list[int] | None = Field(None, description="atoms per objective (default per environment)")
    v_min: list[Finite] | None = None
    v_max: list[Finite] | None = None
    values: list[list[Finite] | None] | None = Field(
        None, description="per objective, its atoms at these values (strictly increasing) or null for evenly spaced "
                          "ones, e.g. [[0, 0.7, 8.2, 11.5, 14, 15.1, 16.1, 19.6, 20.3, 22.4, 23.7], null] on Deep-Sea-Treasure")


class LearnerEval(BaseModel):
    learner: int
    utility: str
    esr: float
    optimum: float | None = Field(description="the exact optimum (null: the environment has no exact model)")
    ci95: float | None = Field(None, description="half-width of the greedy ESR's 95 % Monte-Carlo interval")
    fraction: float | None


class EvalRow(BaseModel):
    steps: int
    learners: list[LearnerEval]


class RunInfo(BaseModel):
    id: str
    status: Literal["queued", "running", "finished", "failed", "cancelled"]
    steps_done: int
    steps_total: int
    evaluations: list[EvalRow]
    agent_id: str | None
    error: str | None
    created: str
    resumable: bool = Field(False, description="failed or cancelled with a checkpoint (holding the trainer's state) "
                                               "short of steps_total: POST /api/runs/{id}/resume trains it on")
    resume_step: int | None = Field(None, description="the step of that checkpoint, which a resume continues from "
                                                      "(null unless resumable)")
