"""Training runs: start (202), list, inspect, follow (SSE), cancel/delete."""
from __future__ import annotations

import asyncio
import json

from fastapi import APIRouter
from fastapi.responses import StreamingResponse

from ..deps import RunsDep
from ..schemas import RunInfo, RunRequest

router = APIRouter(prefix="/api/runs", tags=["runs"])


@router.post("", response_model=RunInfo, status_code=202)
def start_run(body: RunRequest, runs: RunsDep):
    return runs.start(body.model_dump()).info()


@router.get("", response_model=list[RunInfo])
def list_runs(runs: RunsDep):
    return [r.info() for r in runs.list()]


@router.get("/{run_id}", response_model=RunInfo)
def get_run(run_id: str, runs: RunsDep):
    return runs.get(run_id).info()


@router.delete("/{run_id}", response_model=RunInfo)
def delete_run(run_id: str, runs: RunsDep):
    return runs.cancel_or_delete(run_id).info()


def sse(kind: str, payload: dict) -> str:
    return f"event: {kind}\ndata: {json.dumps(payload)}\n\n"


@router.get("/{run_id}/events", response_class=StreamingResponse,
            responses={200: {"content": {"text/event-stream": {}},
                             "description": "event: progress | eval | done, data: JSON"}})
async def run_events(run_id: str, runs: RunsDep):
    run = runs.get(run_id)

    async def stream():
        # Reads the run's event log; the run does not depend on us, so a client leaving stops only this loop.
        cursor = 0
        idle = 0.0
        while True:
            events = run.events[cursor:]
            cursor += len(events)
            for kind, payload in events:
                yield sse(kind, payload)
                if kind == "done":
                    return
            if not events:
                await asyncio.sleep(0.1)
                idle += 0.1
                if idle >= 15.0:
                    idle = 0.0
                    yield ": keep-alive\n\n"
            else:
                idle = 0.0

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
