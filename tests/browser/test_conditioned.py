"""The shipped utility-conditioned DST agent in the browser: its sliders span the trained ranges, and dragging
the deadline moves the greedy path to the oracle's treasure at each position, answered by the policy learned
for exactly that deadline."""
from __future__ import annotations

import pytest

import mocdqn
from mocdqn.exact.oracle import exact_optimum

from .test_dashboard import api_distribution, assert_no_console_errors, shown_view, wait_update

AGENT = "dst-conditioned"
#: the debt the deadline is dragged at (DST's usual 20): the oracle's treasure moves from 20.3 to 22.4 to 23.7
#: over deadlines 12..22; at 16, 22.4 one step late beats 20.3 on time by only 0.1
DEBT = 20


def open_conditioned(page, server) -> str:
    ids = [a["id"] for a in server.api("/api/agents")]
    assert AGENT in ids, f"the shipped agents/{AGENT} is missing: {ids}"
    page.goto(f"{server.url}/")
    token = wait_update(page, None)
    if page.input_value("#agent-select") != AGENT:
        page.select_option("#agent-select", AGENT)
        token = wait_update(page, token)
    return token


def test_sliders_span_the_trained_ranges_and_say_so(page, live_server):
    open_conditioned(page, live_server)
    info = next(a for a in live_server.api("/api/agents") if a["id"] == AGENT)
    for r in info["conditioning"]["ranges"]:
        slider = page.locator(f'#utility-form input[type="range"][data-param="{r["name"]}"]')
        assert float(slider.get_attribute("min")) == pytest.approx(r["lo"])
        assert float(slider.get_attribute("max")) == pytest.approx(r["hi"])
    assert "Conditioned agent" in page.inner_text("#conditioned-ranges")
    assert page.get_attribute("#answered-by", "data-answered-by") == "conditioned"
    assert_no_console_errors(page)


def test_dragging_the_deadline_moves_the_path_to_the_oracles_treasure(page, live_server):
    token = open_conditioned(page, live_server)
    task = mocdqn.make_task("deep-sea-treasure")
    debt = page.locator('#utility-form input.param-number[data-param="debt"]')
    debt.fill(str(DEBT))
    token = wait_update(page, token)
    slider = page.locator('#utility-form input[type="range"][data-param="deadline"]')
    # the deadline slider steps by whole time steps on DST; 14.5 and 17.5 take its fine steps
    assert slider.get_attribute("step") == "1"
    page.check("#utility-fine")
    assert float(slider.get_attribute("step")) < 0.5
    reached = []
    for deadline in (12, 14.5, 16, 17.5, 22):
        slider.fill(str(deadline))          # the slider's own input event, as a drag passing this position
        token = wait_update(page, token)
        view = shown_view(page)
        assert f"deadline={deadline:g}" in view["utility"], view
        api = api_distribution(live_server, view)
        assert api["answered_by"] == "conditioned"
        assert page.get_attribute("#answered-by", "data-answered-by") == "conditioned"
        oracle = exact_optimum(task, mocdqn.utility(f"dst-debt:debt={DEBT},deadline={deadline}", 2))
        # the oracle's treasure: the state its optimal path ends in; the page's path ends there too
        final = list(task.transitions(oracle.trajectory[-1].state, oracle.trajectory[-1].action))[0][1]
        reached.append(round(oracle.final_return[0], 1))
        path = page.get_attribute("#greedy-path", "data-path").split()
        assert path[-1] == ",".join(str(x) for x in final), (deadline, path, oracle.final_return)
        assert api["rollout"]["final_state"] == list(final)
        assert page.get_attribute("#attains", "data-attains") == "true", deadline
    assert reached == [20.3, 20.3, 22.4, 22.4, 23.7]      # the path moved, to three treasures
    assert_no_console_errors(page)


def test_a_conditioned_run_from_the_training_form(page, live_server):
    """algorithm "conditioned": the form sends the spec's ranges as `condition`; the finished agent is
    listed as conditioned on them."""
    open_conditioned(page, live_server)
    page.wait_for_selector("#train-panel[data-environments]")
    page.select_option("#train-env", "toy")
    page.select_option("#train-algo", "conditioned")
    page.fill("#train-utility", "expr:r0 * r1 + c * r0; c=0..8")
    page.fill("#train-steps", "300")
    with page.expect_request(lambda r: r.url.endswith("/api/runs") and r.method == "POST") as request:
        page.click("#train-start")
    body = request.value.post_data_json
    assert body["condition"] == "expr:r0 * r1 + c * r0; c=0..8" and body["algo"] == "conditioned"
    assert "utility" not in body and "family" not in body
    page.wait_for_function("document.querySelector('#run-status').textContent.includes('finished')", timeout=180_000)
    made = [a for a in live_server.api("/api/agents") if a["source"] == "run" and a["algorithm"] == "conditioned"]
    assert made and made[-1]["conditioning"]["spec"] == "expr:r0 * r1 + c * r0; c=0..8"
    assert_no_console_errors(page)
