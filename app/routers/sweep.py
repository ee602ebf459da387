"""Parameter sweeps: one or two utility parameters over values at one decision point."""
from __future__ import annotations

from fastapi import APIRouter

from ..deps import AgentDep, DistributionsDep
from ..schemas import SweepRequest, SweepResponse
from ..services import decision

router = APIRouter(prefix="/api/agents", tags=["agents"])


@router.post("/{agent_id}/sweep", response_model=SweepResponse)
def sweep(body: SweepRequest, entry: AgentDep, service: DistributionsDep):
    """One utility parameter swept over values at one decision point (or two, over every pair: a
    map): for each, who answers, the agent's greedy action, expected utilities and greedy rollout,
    and the exact oracle's optimum."""
    q = decision.validate(entry, body.state, body.accrued, body.t, body.utility, body.learner)
    return decision.sweep(service, entry, q, body.param, body.values, body.param2, body.values2)
