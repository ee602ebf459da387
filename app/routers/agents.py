"""Agents: list them, load a checkpoint, list an agent's states (where the page draws them)."""
from __future__ import annotations

from fastapi import APIRouter

from ..deps import AgentDep, DistributionsDep, RegistryDep
from ..schemas import AgentInfo, LoadRequest, StatesResponse

router = APIRouter(prefix="/api/agents", tags=["agents"])


@router.get("", response_model=list[AgentInfo])
def list_agents(registry: RegistryDep):
    return [e.info() for e in registry.list()]


@router.post("/load", response_model=AgentInfo)
def load_agent(body: LoadRequest, registry: RegistryDep):
    return registry.load_checkpoint(body.path).info()


@router.get("/{agent_id}/states", response_model=StatesResponse)
def states(entry: AgentDep, service: DistributionsDep):
    return service.states(entry)
