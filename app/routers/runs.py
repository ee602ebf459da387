"""Training runs: start (202), list, inspect, follow (SSE), cancel/delete, resume (202)."""
from __future__ import annotations

import json
from typing import Annotated

from fastapi import APIRouter, Header
from sse_starlette import EventSourceResponse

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


@router.post("/{run_id}/resume", response_model=RunInfo, status_code=202,
             responses={404: {"description": "unknown run (field: run)"},
                        409: {"description": "not resumable (field: run): queued, running or still stopping; "
                                             "finished; no checkpoint holding the trainer's state short of its "
                                             "budget; or a worker of an earlier server still holds its folder"},
                        429: {"description": "max_concurrent_runs runs are training (field: runs)"}})
def resume_run(run_id: str, runs: RunsDep):
    """Train a failed or cancelled run on from its last checkpoint up to its budget (same id and folder)."""
    return runs.resume(run_id).info()


@router.get("/{run_id}/events", response_class=EventSourceResponse,
            responses={200: {"content": {"text/event-stream": {}},
                             "description": "event: progress | eval | done, data: JSON, id: the event's index "
                                            "(a reconnecting client's Last-Event-ID resumes after it)"}})
async def run_events(run_id: str, runs: RunsDep, last_event_id: Annotated[str | None, Header()] = None):
    run = runs.get(run_id)
    base = run.event_base        # ids go on across a resume: the log of this attempt starts at base
    try:
        cursor = max(0, int(last_event_id) + 1 - base) if last_event_id is not None else 0
    except ValueError:
        cursor = 0

    async def stream():
        # Reads the run's event log, woken by each new event; the run does not depend on us, so a
        # client leaving (sse-starlette notices) stops only this loop.
        nonlocal cursor
        with run.subscribe() as changed:
            while True:
                events = run.events[cursor:]
                for i, (kind, payload) in enumerate(events, start=cursor):
                    yield {"event": kind, "data": json.dumps(payload), "id": str(base + i)}
                    if kind == "done":
                        return
                cursor += len(events)
                if not events:
                    await changed.wait()
                    changed.clear()

    return EventSourceResponse(stream(), ping=15, sep="\n", headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
