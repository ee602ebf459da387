"""Liveness, client configuration and the utility catalogue."""
from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request

import mocdqn
from mocdqn.utilities import UTILITY_NAMES, describe_utilities, schema

from ..deps import RegistryDep
from ..schemas import ClientConfig, Health, UtilityInfo

router = APIRouter(tags=["health"])


@router.get("/healthz", response_model=Health)
def healthz(registry: RegistryDep):
    return {"status": "ok", "version": mocdqn.__version__, "agents": len(registry.list())}


@router.get("/api/config", response_model=ClientConfig)
def client_config(request: Request):
    port = getattr(request.app.state, "viser_port", None)
    host = request.url.hostname or "127.0.0.1"
    return {"viser_url": f"http://{host}:{port}" if port else None, "version": mocdqn.__version__}


@router.get("/api/utilities", response_model=list[UtilityInfo])
def utilities(n_objectives: Annotated[int | None, Query(ge=1, le=16, description=
                  "resolve vector defaults (weights, ideal point) for this many objectives")] = None):
    docs = dict(line.split(": ", 1) for line in describe_utilities().splitlines())
    return [{"name": n, "doc": docs.get(n, "").split(" [")[0], "params": schema(n, n_objectives)} for n in UTILITY_NAMES]
