"""A shipped agent of six objectives (Fruit-Tree, particles, ggi) in the browser: the joint heatmap of a chosen
pair of objectives and the all-objectives view render, and an edited ggi weight moves the greedy action the
page shows to the API's answer for exactly that utility, beside the exact oracle's."""
from __future__ import annotations

from .test_dashboard import api_distribution, assert_no_console_errors, shown_view, wait_update

AGENT = "fruit-tree-6-ggi"


def test_a_six_objective_agent_shows_a_chosen_pair_all_objectives_and_follows_an_edited_weight(page, live_server):
    info = next(a for a in live_server.api("/api/agents") if a["id"] == AGENT)
    assert len(info["objectives"]) == 6
    page.goto(f"{live_server.url}/?agent={AGENT}&state=0,0")
    token = wait_update(page, None)
    # the pair selectors offer all six objectives; choose (fats, water)
    assert page.locator("#pair-i option").count() == 6
    page.select_option("#pair-i", "2")
    token = wait_update(page, token)
    page.select_option("#pair-j", "5")
    token = wait_update(page, token)
    view = shown_view(page)
    assert view["pair"] == "2,5", view
    api = api_distribution(live_server, view)
    cards = page.locator("#heatmaps .heatmap-card")
    assert cards.count() == len(api["actions"])
    assert "fats" in page.inner_text("#heatmaps") and "water" in page.inner_text("#heatmaps")
    # the all-objectives view: a scatter-plot matrix of every action's points, drawn for this answer
    assert page.is_visible("#allobjectives-card")
    page.wait_for_function("document.querySelector('#allobjectives-plot').dataset.rendered !== undefined "
                           "&& document.querySelector('#allobjectives-plot').dataset.pending === undefined")
    traces = page.evaluate("document.querySelector('#allobjectives-plot').data.map(t => [t.type, t.dimensions.length, "
                           "t.dimensions[0].values.length])")
    n = len(api["actions"][0]["points"]["z"])
    assert traces == [["splom", 6, n]] * len(api["actions"]), traces
    assert api["actions"][0]["points"]["kind"] == "particles"
    # edit a weight of ggi (the poorest nutrient's 6 down to 1, the richest's 1 up to 6): the greedy action shown
    # is the API's for exactly that utility, and the optimum shown is the oracle's
    for k, value in ((0, 1), (5, 6)):
        page.locator(f'#utility-form input.param-number[data-param="w-{k}"]').fill(str(value))
        token = wait_update(page, token)
    view = shown_view(page)
    assert "w=1,5,4,3,2,6" in view["utility"], view
    api = api_distribution(live_server, view)
    assert page.get_attribute("#greedy-action", "data-action") == str(api["greedy_action"])
    assert api["optimum"]["first_action"] is not None
    # one learner, trained for w = 6,5,4,3,2,1: the edited utility is of its family, so its points answer, re-scored
    assert api["answered_by"] == "nearest-learner"
    assert_no_console_errors(page)
