"""Request and response schemas of the HTTP API (docs/dashboard-api.md), apart from the domain code.

Requests are strict (unknown fields are refused, numbers must be finite); large responses
(distributions, timelines) are built as plain JSON by the services and only documented here,
so that 10^4-atom payloads are not validated twice.
"""
from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

Finite = Annotated[float, Field(allow_inf_nan=False)]
UtilitySpec = dict[str, Any] | str
"""``{"name": ..., "params": {...}}`` or a compact spec such as ``"dst-debt:debt=20,deadline=17"``."""


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


# ---------------------------------------------------------------------------------------- agents
class UtilityJSON(BaseModel):
    name: str
    params: dict[str, Any] = {}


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


# ---------------------------------------------------------------------------------- distribution
class DecisionPoint(Strict):
    """Where the agent decides, and under which utility: what /distribution and /sweep share."""

    state: list[int] = Field(description="a reachable state, e.g. [0, 0]; GET /api/agents/{id}/states lists them")
    accrued: list[Finite] | None = Field(None, description="discounted return collected so far, one per objective (default 0)")
    t: int = Field(0, ge=0, description="time step, 0..horizon-1")
    utility: UtilitySpec | None = Field(None, description="utility scoring the actions (default: the learner's)")
    learner: int | None = Field(None, ge=0, description="learner index (default: resolved from the utility)")


class DistributionRequest(DecisionPoint):
    objectives: list[int] = Field([0, 1], description="the pair of objectives of the joint heatmap")
    include_probs: bool = Field(False, description="also return the full joint distribution [K] per action")


class PolicyRequest(Strict):
    """The utility (and learner) under which to judge the greedy action at every listed state."""

    utility: UtilitySpec | None = Field(None, description="utility scoring the actions (default: the learner's)")
    learner: int | None = Field(None, ge=0, description="learner index (default: resolved from the utility)")


class PolicyState(BaseModel):
    id: str
    state: list[int]
    accrued: list[float] = Field(description="the listing's accrued return for the state (GET /states)")
    t: int
    greedy_action: int
    optimal_actions: list[int] = Field(description="every action whose exact ESR is the best, to a relative 1e-6")
    action_values: list[float | None] = Field(description="exact ESR of each action, then acting optimally (illegal: null)")
    regret: float = Field(description="best action value minus the greedy action's (0 when it is optimal)")
    optimal: bool
    critic_tv: float | None = Field(description="total variation between the greedy action's learned distribution and the "
                                                "exact one it estimates (the action, then the learner's own greedy policy)")


class PolicySummary(BaseModel):
    states: int
    optimal: int
    worst_regret: float
    worst_state: str | None
    median_critic_tv: float | None
    worst_critic_tv: float | None
    worst_critic_state: str | None


class PolicyResponse(BaseModel):
    agent: str
    learner: int
    answered_by: Literal["learner", "nearest-learner", "rescalarised"]
    utility_spec: str
    action_names: list[str]
    states: list[PolicyState]
    summary: PolicySummary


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
    answered_by: Literal["learner", "nearest-learner", "rescalarised"]
    greedy_action: int | None
    expected_utility: list[float | None]
    rollout_return: list[float]
    rollout_utility: float | None
    rollout_final_state: list[int]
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
    state: list[int]
    accrued: list[float]
    t: int
    objective_names: list[str]
    action_names: list[str]
    points: list[SweepPoint]


class ActionDistribution(BaseModel):
    action: int
    name: str
    legal: bool
    expected_return: list[float]
    expected_utility: float | None      # null when the utility is not finite there (an expr)
    joint: list[list[float]]
    marginals: list[list[float]]
    probs: list[float] | None = None


class RolloutStep(BaseModel):
    state: list[int]
    action: int
    reward: list[float]
    accrued: list[float]
    t: int


class Rollout(BaseModel):
    steps: list[RolloutStep]
    # "return" is a keyword: the alias keeps the JSON name
    return_: list[float] = Field(alias="return")
    utility: float | None = Field(description="u of this rollout's return (the most probable outcome at every step)")
    final_state: list[int] = Field(description="where the rollout ends (after its last step)")
    policy_value: float | None = Field(description="E[u(G)] of the greedy policy from here over every outcome of the exact "
                                                   "model (equal to `utility` on a deterministic task); null if too many outcomes")


class Trajectory(BaseModel):
    states: list[list[int]]
    actions: list[int]
    final_state: list[int] | None = Field(None, description="where the optimal trajectory ends (after its last action)")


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
    answered_by: Literal["learner", "nearest-learner", "rescalarised"]
    state: list[int]
    accrued: list[float]
    t: int
    objective_names: list[str]
    action_names: list[str]
    support: SupportInfo
    pair: list[int]
    axes: list[list[float]]
    actions: list[ActionDistribution]
    greedy_action: int
    rollout: Rollout
    optimum: OptimumInfo
    attains: bool | None = Field(description="the greedy policy's exact ESR from here (rollout.policy_value) equals the "
                                             "optimum's value, to a relative 1e-6")
    utility_map: UtilityMap
    truth: Truth | None = Field(description="null at a terminal state")
    thresholds: list[ThresholdOdds] = Field(description="one per threshold parameter of the scoring utility (none for most)")


class TimelineResponse(BaseModel):
    state: list[int]
    accrued: list[float]
    t: int
    steps: list[int]
    pair: list[int]
    axes: list[list[float]]
    snapshots: list[dict[str, Any]]


# --------------------------------------------------------------------------------------- view3d
class View3DRequest(Strict):
    agent: str
    state: list[int]
    accrued: list[Finite] | None = None
    t: int = Field(0, ge=0)
    utility: UtilitySpec | None = None
    learner: int | None = Field(None, ge=0)
    action: int = Field(0, ge=0)


class View3DResponse(BaseModel):
    ok: bool
    objects: int


# ----------------------------------------------------------------------------------------- runs
class RunRequest(Strict):
    env: str = Field(description="toy, fruit-tree or deep-sea-treasure")
    objectives: list[int] | None = None
    map: str | None = None
    utility: UtilitySpec | None = None
    utilities: list[UtilitySpec] | None = None
    family: str | None = Field(None, description="e.g. 'dst-debt:debt=20,deadline=15..19' (one learner each)")
    algo: Literal["mo-cdqn", "distributed"] | None = None
    steps: int = Field(gt=0, description="environment steps (at most Settings.max_steps)")
    seed: int = Field(0, ge=0, le=2**32 - 1, description="random seed, 0..2**32-1")
    n_atoms: list[int] | None = Field(None, description="atoms per objective (default per environment)")
    v_min: list[Finite] | None = None
    v_max: list[Finite] | None = None


class LearnerEval(BaseModel):
    learner: int
    utility: str
    esr: float
    optimum: float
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


# ---------------------------------------------------------------------------------------- misc
class Health(BaseModel):
    status: Literal["ok"]
    version: str
    agents: int


class ClientConfig(BaseModel):
    viser_url: str | None
    version: str


class UtilityInfo(BaseModel):
    name: str
    doc: str
    params: list[dict[str, Any]]
