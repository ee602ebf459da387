"""The viser 3-D view (POST /api/view3d)."""
from __future__ import annotations

from pydantic import BaseModel, Field

from .common import Finite, Strict, UtilitySpec


class View3DRequest(Strict):
    agent: str
    state: list[int | float]
    accrued: list[Finite] | None = None
    t: int = Field(0, ge=0)
    utility: UtilitySpec | None = None
    learner: int | None = Field(None, ge=0)
    action: int = Field(0, ge=0)


class View3DResponse(BaseModel):
    ok: bool
    objects: int
