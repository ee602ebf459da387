"""The distribution view of one decision point."""
from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse

from ..deps import AgentDep, DistributionsDep
from ..schemas import DistributionRequest, DistributionResponse
from ..services import decision

router = APIRouter(prefix="/api/agents", tags=["agents"])


def distribution_payload(entry, body: DistributionRequest, service) -> dict:
    q = decision.validate(entry, body.state, body.accrued, body.t, body.utility, body.learner, body.objectives,
                          body.include_probs)
    return service.compute(entry, q)


@router.post("/{agent_id}/distribution", response_model=None,
             responses={200: {"model": DistributionResponse, "description": "the distribution view of one decision point"}})
def get_distribution(body: DistributionRequest, entry: AgentDep, service: DistributionsDep) -> JSONResponse:
    # JSONResponse directly: FastAPI's jsonable_encoder would walk every probability again
    return JSONResponse(distribution_payload(entry, body, service))
