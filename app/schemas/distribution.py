"""The distribution view of one decision point (POST /api/agents/{id}/distribution and /export)."""
from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from .agents import SupportInfo
from .common import AnsweredBy, Finite, Strict, UtilityJSON, UtilitySpec


class DecisionPoint(Strict):
    """Where the agent decides, and under which utility: what /distribution and /sweep share."""

    state: list[int | float] = Field(description="a reachable state, e.g. [0, 0] (a task without an exact model: a "
                                                 "flattened observation); GET /api/agents/{id}/states lists them")
    accrued: list[Finite] | None = Field(None, description="discounted return collected so far, one per objective (default 0)")
    t: int = Field(0, ge=0, description="time step, 0..horizon-1")
    utility: UtilitySpec | None = Field(None, description="utility scoring the actions (default: the learner's)")
    learner: int | None = Field(None, ge=0, description="learner index (default: resolved from the utility)")


class DistributionRequest(DecisionPoint):
    objectives: list[int] = Field([0, 1], description="the pair of objectives of the joint heatmap")
    include_probs: bool = Field(False, description="also return the full joint distribution [K] per action")


class UndefinedUtility(BaseModel):
    """Why an action's expected utility is undefined: u is not finite at atoms its distribution reaches."""

    atoms: int = Field(description="atoms of the support where u(accrued + gamma^t z) is not finite (0: E[u] overflowed)")
    mass: float = Field(description="this action's probability on those atoms")
    where: str | None = Field(description="the region of those atoms, e.g. 'r1 (carbs) = 0' or 'r0 (treasure) ≤ 0'")
    values: list[Literal["nan", "+inf", "-inf"]] = Field(description="what u is there")
    text: str = Field(description="the sentence the page shows in place of E[u]")


class ReturnPoints(BaseModel):
    z: list[list[float]] = Field(description="future returns Z, one [d] point each: a particle agent's particles, a "
                                             "categorical agent's atoms holding the most mass")
    w: list[float] = Field(description="each point's probability (particles: 1 / N each; atoms: their mass, "
                                       "summing to at most 1)")
    kind: Literal["particles", "atoms"]
    shown_mass: float = Field(description="the probability the listed points hold (1 for particles)")


class ActionDistribution(BaseModel):
    action: int
    name: str
    legal: bool
    expected_return: list[float]
    expected_utility: float | None      # null when the utility is not finite there (an expr)
    undefined: UndefinedUtility | None = Field(None, description="why expected_utility is null (a legal action)")
    joint: list[list[float]]
    marginals: list[list[float]]
    probs: list[float] | None = None
    points: ReturnPoints | None = Field(None, description="the distribution as points in the space of all objectives "
                                                          "(the page's all-objectives view); null for an illegal action")


class RolloutStep(BaseModel):
    state: list[int | float]
    action: int
    reward: list[float]
    accrued: list[float]
    t: int


class Rollout(BaseModel):
    steps: list[RolloutStep]
    # "return" is a keyword: the alias keeps the JSON name
    return_: list[float] = Field(alias="return")
    utility: float | None = Field(description="u of this rollout's return (the most probable outcome at every step)")
    final_state: list[int | float] = Field(description="where the rollout ends (after its last step)")
    policy_value: float | None = Field(description="E[u(G)] of the greedy policy from here over every outcome of the exact "
                                                   "model (equal to `utility` on a deterministic task); null if too many outcomes "
                                                   "or the greedy policy is undefined on one")
    undefined: str | None = Field(None, description="the greedy policy has no action at some state of the walk (no legal action "
                                                    "has a finite E[u] there): steps is then empty, return the accrued")


class Trajectory(BaseModel):
    states: list[list[int | float]]
    actions: list[int]
    final_state: list[int | float] | None = Field(None, description="where the optimal trajectory ends (after its last action)")


class OptimumInfo(BaseModel):
    value: float | None
    first_action: int | None
    trajectory: Trajectory
    final_return: list[float]


class UtilityMap(BaseModel):
    """The utility over the heatmap's cells: u(accrued + gamma^t z) at each atom pair of the shown objectives."""

    kind: Literal["exact", "conditional"] = Field(
        description="exact: two objectives, one grid for every action; conditional: more objectives, per action "
                    "E[u | the cell] under its distribution (null where it has no mass)")
    grid: list[list[float | None]] | None = Field(None, description="kind exact: [n_i][n_j], rows = objective i")
    per_action: list[list[list[float | None]]] | None = Field(None, description="kind conditional: [A][n_i][n_j]")


class TrueDistribution(BaseModel):
    points: list[list[float]] = Field(description="future-return vectors z (as the learned atoms: accrued + gamma^t z is the episode's)")
    probs: list[float]
    expected_return: list[float]
    tv: float = Field(description="total variation between the learned distribution and this one projected on the grid, 0..1")


class Truth(BaseModel):
    """What the learned distributions estimate, exactly: per action, take it, then follow the answering
    learner's own greedy policy (under the utility it was trained for) through the exact model."""

    learner: int
    learner_utility: str
    actions: list[TrueDistribution | None] = Field(description="null: an illegal action, or an outcome tree over 20,000 nodes")


class ThresholdOdds(BaseModel):
    param: str = Field(description="the utility's threshold parameter, e.g. 'debt'")
    value: float
    passes: Literal["at-least", "at-most"]
    of: str = Field(description="what is compared with it, e.g. 'treasure' or 'steps taken (-time)'")
    text: str = Field(description="e.g. 'P(treasure ≥ 20)'")
    learned: list[float | None] = Field(description="per action, the probability of passing under the learned distribution")
    true: list[float | None] = Field(description="per action, the same under the true distribution (truth)")


class DistributionResponse(BaseModel):
    agent: str
    learner: int
    learner_utility: UtilityJSON
    utility: UtilityJSON
    answered_by: AnsweredBy
    state: list[int | float]
    accrued: list[float]
    t: int
    objective_names: list[str]
    action_names: list[str]
    support: SupportInfo
    pair: list[int]
    axes: list[list[float]]
    actions: list[ActionDistribution]
    greedy_action: int | None = Field(description="the legal action of highest finite E[u] (first of ties); null when no "
                                                  "legal action has a finite E[u] (see greedy_undefined)")
    greedy_undefined: str | None = Field(description="why there is no greedy action, rollout or verdict to show, or null")
    rollout: Rollout
    optimum: OptimumInfo
    attains: bool | None = Field(description="the greedy policy's exact ESR from here (rollout.policy_value) equals the "
                                             "optimum's value, to a relative 1e-6")
    utility_map: UtilityMap
    truth: Truth | None = Field(description="null at a terminal state")
    thresholds: list[ThresholdOdds] = Field(description="one per threshold parameter of the scoring utility (none for most)")
