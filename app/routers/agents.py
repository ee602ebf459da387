"""Agents: list, load a checkpoint, states/layout, distribution, policy map, parameter sweep, timeline."""
from __future__ import annotations

from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse

from ..deps import AgentDep, DistributionsDep, RegistryDep
from ..schemas import (
    AgentInfo,
    DistributionRequest,
    DistributionResponse,
    LoadRequest,
    PolicyRequest,
    PolicyResponse,
    StatesResponse,
    SweepRequest,
    SweepResponse,
    TimelineResponse,
)
from ..services import distribution, layout
from ..services import timeline as timeline_service

router = APIRouter(prefix="/api/agents", tags=["agents"])


@router.get("", response_model=list[AgentInfo])
def list_agents(registry: RegistryDep):
    return [e.info() for e in registry.list()]


@router.post("/load", response_model=AgentInfo)
def load_agent(body: LoadRequest, registry: RegistryDep):
    return registry.load_checkpoint(body.path).info()


@router.get("/{agent_id}/states", response_model=StatesResponse)
def states(entry: AgentDep):
    return layout.states_listing(entry)


def distribution_payload(entry, body: DistributionRequest, service) -> dict:
    q = distribution.validate(entry, body.state, body.accrued, body.t, body.utility, body.learner, body.objectives,
                              body.include_probs)
    return service.compute(entry, q)


@router.post("/{agent_id}/distribution", response_model=None,
             responses={200: {"model": DistributionResponse, "description": "the distribution view of one decision point"}})
def get_distribution(body: DistributionRequest, entry: AgentDep, service: DistributionsDep) -> JSONResponse:
    # JSONResponse directly: FastAPI's jsonable_encoder would walk every probability again
    return JSONResponse(distribution_payload(entry, body, service))


@router.post("/{agent_id}/policy", response_model=PolicyResponse)
def policy(body: PolicyRequest, entry: AgentDep, service: DistributionsDep):
    """The greedy action at every listed state (with the listing's accrued and t) against the exact
    oracle's action values there: where the agent decides optimally under the utility, and what each
    other decision loses."""
    first = layout.states_listing(entry)["states"][0]
    distribution.validate(entry, first["state"], first["accrued"], first["t"], body.utility, body.learner)
    return distribution.policy_map(service, entry, body.utility, body.learner)


@router.post("/{agent_id}/sweep", response_model=SweepResponse)
def sweep(body: SweepRequest, entry: AgentDep, service: DistributionsDep):
    """One utility parameter swept over values at one decision point (or two, over every pair: a
    map): for each, who answers, the agent's greedy action, expected utilities and greedy rollout,
    and the exact oracle's optimum."""
    q = distribution.validate(entry, body.state, body.accrued, body.t, body.utility, body.learner)
    grid = distribution.sweep_utilities(entry, q, body.param, body.values, body.param2, body.values2)
    task = entry.agent.task
    return {"agent": entry.id, "param": body.param, "param2": body.param2, "values": body.values, "values2": body.values2,
            "state": list(q.state), "accrued": q.accrued.tolist(), "t": q.t,
            "objective_names": list(task.objective_names), "action_names": list(task.action_names),
            "points": [distribution.sweep_point(service, entry, q, u, v, w) for u, v, w in grid]}


@router.get("/{agent_id}/timeline", response_model=None, responses={200: {"model": TimelineResponse}})
def get_timeline(entry: AgentDep, objectives: str = Query("0,1", description="the pair, e.g. 0,1"),
                 learner: int = Query(0, ge=0)) -> JSONResponse:
    with entry.lock:
        return JSONResponse(timeline_service.timeline(entry, objectives, learner))
