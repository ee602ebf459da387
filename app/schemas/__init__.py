"""Request and response schemas of the HTTP API (docs/dashboard-api.md), one module per resource, apart
from the domain code.

Requests are strict (unknown fields are refused, numbers must be finite); large responses
(distributions, timelines) are built as plain JSON by the services and only documented here,
so that 10^4-atom payloads are not validated twice.
"""
from .agents import AgentInfo, LearnerInfo, LoadRequest, StateRow, StatesResponse, SupportInfo
from .common import Finite, Strict, UtilityJSON, UtilitySpec
from .distribution import DecisionPoint, DistributionRequest, DistributionResponse
from .environments import EnvironmentInfo
from .health import ClientConfig, Health, UtilityInfo
from .policy import PolicyRequest, PolicyResponse
from .runs import RunInfo, RunRequest
from .sweep import MAX_SWEEP_POINTS, MAX_SWEEP_VALUES, SweepRequest, SweepResponse
from .timeline import TimelineResponse
from .view3d import View3DRequest, View3DResponse

__all__ = ["MAX_SWEEP_POINTS", "MAX_SWEEP_VALUES", "AgentInfo", "ClientConfig", "DecisionPoint", "DistributionRequest",
           "DistributionResponse", "EnvironmentInfo", "Finite", "Health", "LearnerInfo", "LoadRequest", "PolicyRequest", "PolicyResponse",
           "RunInfo", "RunRequest", "StateRow", "StatesResponse", "Strict", "SupportInfo", "SweepRequest", "SweepResponse",
           "TimelineResponse", "UtilityInfo", "UtilityJSON", "UtilitySpec", "View3DRequest", "View3DResponse"]
