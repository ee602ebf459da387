"""Typed dependencies: routes ask for what they need, `create_app` put it on ``app.state``."""
from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from .services.decision import DistributionService
from .services.registry import AgentEntry, Registry
from .services.runs import RunManager
from .services.viser_scene import Scene
from .settings import Settings


def _settings(request: Request) -> Settings:
    return request.app.state.settings


def _registry(request: Request) -> Registry:
    return request.app.state.registry


def _distributions(request: Request) -> DistributionService:
    return request.app.state.distributions


def _runs(request: Request) -> RunManager:
    return request.app.state.runs


def _scene(request: Request) -> Scene | None:
    return request.app.state.scene


def _agent(agent_id: str, request: Request) -> AgentEntry:
    return request.app.state.registry.get(agent_id)


SettingsDep = Annotated[Settings, Depends(_settings)]
RegistryDep = Annotated[Registry, Depends(_registry)]
DistributionsDep = Annotated[DistributionService, Depends(_distributions)]
RunsDep = Annotated[RunManager, Depends(_runs)]
SceneDep = Annotated[Scene | None, Depends(_scene)]
AgentDep = Annotated[AgentEntry, Depends(_agent)]
