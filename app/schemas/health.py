"""Liveness, client configuration and the utility catalogue."""
from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    agents: int


class ClientConfig(BaseModel):
    viser_url: str | None
    version: str


class UtilityInfo(BaseModel):
    name: str
    doc: str
    params: list[dict[str, Any]]
