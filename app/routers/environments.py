"""The environments a run can train on: every folder under mocdqn/envs/, as it declares itself."""
from __future__ import annotations

from fastapi import APIRouter

from mocdqn.envs import environment, environment_names

from ..schemas import EnvironmentInfo

router = APIRouter(prefix="/api/environments", tags=["environments"])


@router.get("", response_model=list[EnvironmentInfo])
def list_environments():
    return [environment(name).to_json() for name in environment_names()]
