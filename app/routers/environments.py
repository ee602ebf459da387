"""The environments a run can train on: every folder under mocdqn/envs/, as it declares itself."""
from __future__ import annotations

from fastapi import APIRouter

from mocdqn.envs import environment, environment_names
from mocdqn.envs.generic import gym_environments

from ..schemas import EnvironmentInfo

router = APIRouter(prefix="/api/environments", tags=["environments"])


@router.get("", response_model=list[EnvironmentInfo])
def list_environments():
    """The modelled environments first, then every other discrete-action MO-Gymnasium environment that can be
    made here (its registered id is its name)."""
    return [{**environment(name).to_json(), "exact_model": True} for name in environment_names()] + gym_environments()
