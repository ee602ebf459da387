"""How one decision point's learned distributions changed during training."""
from __future__ import annotations

from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse

from ..deps import AgentDep
from ..schemas import TimelineResponse
from ..services import timeline as timeline_service

router = APIRouter(prefix="/api/agents", tags=["agents"])


@router.get("/{agent_id}/timeline", response_model=None, responses={200: {"model": TimelineResponse}})
def get_timeline(entry: AgentDep, objectives: str = Query("0,1", description="the pair, e.g. 0,1"),
                 learner: int = Query(0, ge=0),
                 utility: str | None = Query(None, max_length=2000,
                                             description="score the snapshots with this utility (compact spec or "
                                                         "JSON) instead of the learner's own")) -> JSONResponse:
    with entry.lock:
        return JSONResponse(timeline_service.timeline(entry, objectives, learner, utility))
