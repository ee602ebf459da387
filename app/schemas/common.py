"""What every resource's schemas share: strict requests, finite numbers, utility specs."""
from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

Finite = Annotated[float, Field(allow_inf_nan=False)]
UtilitySpec = dict[str, Any] | str
"""``{"name": ..., "params": {...}}`` or a compact spec such as ``"dst-debt:debt=20,deadline=17"``."""


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


#: who answered a query: the learner trained for the utility, a conditioned agent's policy for exactly its
#: parameters, the nearest learner or the nearest trained parameters (re-scored), or a re-scalarised learner
AnsweredBy = Literal["learner", "conditioned", "nearest-learner", "nearest-conditioned", "rescalarised"]


class UtilityJSON(BaseModel):
    name: str
    params: dict[str, Any] = {}
