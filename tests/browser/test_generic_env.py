"""An agent of an environment without an exact model (MO-Gymnasium's resource-gathering-v0) in the browser:
its visited states drawn as a 2-D embedding and listed, one picked from the searchable list, the threshold
of its `expr` utility edited, and the greedy action the API gives for exactly that view shown."""
from __future__ import annotations

import shutil
import subprocess
import sys

from .conftest import ARTIFACTS, REPO
from .test_dashboard import assert_no_console_errors, shown_view, wait_update

UTILITY = "expr:where(r2 >= gem, 1, 0) + r1 + r0; gem=0.5"


def load_agent(server) -> str:
    cached = ARTIFACTS / "resource-gathering-agent"
    if not (cached / "config.json").is_file():
        subprocess.run([sys.executable, "-m", "mocdqn.cli", "train", "resource-gathering-v0", "--utility", UTILITY,
                        "--steps", "1500", "--eval-every", "1500", "--eval-episodes", "2", "--hidden", "32,32",
                        "--learning-starts", "200", "--seed", "0", "--no-progress", "--out", str(cached)],
                       check=True, cwd=REPO, capture_output=True, timeout=600)
    target = server.checkpoints_dir / "resource-gathering"
    if not target.exists():
        shutil.copytree(cached, target)
    return server.api("/api/agents/load", {"path": "resource-gathering"})["id"]


def api_distribution(server, view: dict, row: dict) -> dict:
    body = {"state": row["state"], "accrued": [float(x) for x in view["accrued"].split(",")], "t": int(view["t"]),
            "utility": view["utility"], "objectives": [int(x) for x in view["pair"].split(",")]}
    return server.api(f"/api/agents/{view['agent']}/distribution", body)


def test_a_visited_state_picked_from_the_list_and_a_threshold_edited(page, live_server):
    agent = load_agent(live_server)
    listing = live_server.api(f"/api/agents/{agent}/states")
    assert listing["exact_model"] is False and listing["layout"]["kind"] == "embedding"
    rows = {r["id"]: r for r in listing["states"]}
    page.goto(f"{live_server.url}/?agent={agent}")
    token = wait_update(page, None)
    # every visited state is a point of the embedding, and an entry of the list
    assert page.locator("#env-view .embedding-point.state").count() == len(rows)
    assert int(page.get_attribute("#visited-states", "data-count")) == len(rows)
    # search the list for states at t = 3, and pick one of them
    page.fill("#visited-search", "t = 3")
    options = page.locator("#visited-states option")
    assert 0 < options.count() < len(rows)
    picked = options.nth(0).get_attribute("value")
    assert rows[picked]["t"] == 3
    page.select_option("#visited-states", picked)
    token = wait_update(page, token)
    view = shown_view(page)
    assert view["state"] == picked and int(view["t"]) == 3
    assert page.get_attribute(f'#env-view .state[data-state="{picked}"]', "class").split().count("selected") == 1
    assert "no exact model" in page.inner_text("#optimum")
    # edit the threshold: the greedy action shown is the API's for that utility at that state
    shown = []
    for gem in (0.9, 0.05):
        box = page.locator('#utility-form input.param-number[data-param="gem"]')
        box.fill(str(gem))
        token = wait_update(page, token)
        view = shown_view(page)
        assert f"gem={gem:g}" in view["utility"], view
        api = api_distribution(live_server, view, rows[picked])
        action = page.get_attribute("#greedy-action", "data-action")
        assert action == str(api["greedy_action"]), (gem, action, api["greedy_action"])
        assert page.inner_text("#greedy-action").startswith(api["action_names"][api["greedy_action"]])
        shown.append(action)
    assert_no_console_errors(page)


def test_the_policy_map_of_an_environment_without_a_model_marks_every_visited_state(page, live_server):
    agent = load_agent(live_server)
    page.goto(f"{live_server.url}/?agent={agent}")
    wait_update(page, None)
    page.check("#policy-map")
    page.wait_for_function("document.querySelector('#policy-summary').dataset.states !== undefined")
    n = int(page.get_attribute("#policy-summary", "data-states"))
    assert n == len(live_server.api(f"/api/agents/{agent}/states")["states"])
    assert page.locator("#env-view .policy-ring.unjudged").count() == n
    assert "no exact model" in page.inner_text("#policy-summary")
    assert_no_console_errors(page)
