"""Issue #6.1, fuzzing: the HTTP API fuzzed from its own OpenAPI schema (schemathesis, positive and
negative examples, a bounded number per operation) through a live server: no 5xx, every 4xx is the
one error shape naming the offending field, and every 200 matches its documented response schema.

Every operation is fuzzed, the SSE stream and run creation included: run ids are random (so the
stream answers 404 at once), and the server's ``max_steps`` is 1, so that a fuzzed POST /api/runs
is refused by validation before any worker starts (checked: a refused one creates no run).
Path ids and states are often replaced by real ones (a drawn shipped agent, its start state):
otherwise nearly every request would stop at "unknown agent" or "unreachable state", and the
utility, accrued, t, learner and objectives checks behind them would never be reached.
"""
from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from schemathesis import GenerationMode
from schemathesis.checks import response_schema_conformance

from .helpers import client_error

SETTINGS = {"max_steps": 1, "max_concurrent_runs": 1}
AGENTS = ("toy-product", "dst-deadlines", "fruit-tree-3-product", "fruit-tree-2-table1")
EXAMPLES = 30     # per operation, positive and negative together (every operation of the schema), a few seconds in all


def _schema():
    """The server's own OpenAPI document (a fresh app's: the schema does not depend on settings)."""
    from app.main import create_app

    loaded = schemathesis.openapi.from_dict(create_app().openapi())
    loaded.config.generation.update(modes=[GenerationMode.POSITIVE, GenerationMode.NEGATIVE], max_examples=EXAMPLES,
                                    database="none")
    return loaded


# loaded when the module is collected: schemathesis's lazy (fixture) loader does not run under pytest 9
schema = _schema()


@pytest.fixture(scope="module")
def start_states(api) -> dict[str, list[int]]:
    out = {}
    for agent in AGENTS:
        listing = api.get(f"/api/agents/{agent}/states").json()
        out[agent] = next(r["state"] for r in listing["states"] if r["id"] == listing["start"])
    return out


def aim(case, agent: str, state: list[int], real_state: bool) -> None:
    """Point a fuzzed request at a real agent (and, if drawn, a reachable state) so that it gets past the ids."""
    if "agent_id" in (case.path_parameters or {}):
        case.path_parameters["agent_id"] = agent
    if isinstance(case.body, dict):
        if "agent" in case.body:
            case.body["agent"] = agent
        if real_state and "state" in case.body:
            case.body["state"] = list(state)


@schema.parametrize()
@schema.given(agent=st.sampled_from(AGENTS), real_state=st.booleans())
@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_error_and_every_4xx_names_its_field(case, agent, real_state, live, start_states):
    aim(case, agent, start_states[agent], real_state)
    runs_before = len(live.app.state.runs.list())
    response = case.call(base_url=live.url)
    assert response.status_code < 500, (case.method, case.formatted_path, case.body, response.text[:500])
    if response.status_code == 200:
        case.validate_response(response, checks=[response_schema_conformance])    # as documented
    if 400 <= response.status_code < 500:
        client_error(response, response.status_code)
        if case.method == "POST" and case.path == "/api/runs":
            assert len(live.app.state.runs.list()) == runs_before, "a refused run request created a run"
