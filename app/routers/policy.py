"""The policy map: the greedy action at every listed state against the exact oracle's."""
from __future__ import annotations

from fastapi import APIRouter

from ..deps import AgentDep, DistributionsDep
from ..schemas import PolicyRequest, PolicyResponse
from ..services import decision

router = APIRouter(prefix="/api/agents", tags=["agents"])


@router.post("/{agent_id}/policy", response_model=PolicyResponse)
def policy(body: PolicyRequest, entry: AgentDep, service: DistributionsDep):
    """The greedy action at every listed state (with the listing's accrued and t) against the exact
    oracle's action values there: where the agent decides optimally under the utility, and what each
    other decision loses."""
    first = service.states(entry)["states"][0]
    decision.validate(entry, first["state"], first["accrued"], first["t"], body.utility, body.learner)
    return decision.policy_map(service, entry, body.utility, body.learner)
