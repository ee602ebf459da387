"""What the page shows when its answer is not for the view asked, or the answer's E[u] is undefined
(issue 21): stale marks on every panel drawn from the answer, the undefined E[u] explained with no
verdict drawn from it, one error banner per source, a learner scored with its own utility, and the
decision table's rows chosen by keyboard.

Every wait is on one of the page's own signals (body[data-ready], data-rendered, data-stale), never on time.
"""
from __future__ import annotations

import urllib.parse

import pytest

from tests.browser.test_dashboard import COMPUTE_MS, assert_no_console_errors, open_dashboard, ready_token, wait_update

pytestmark = pytest.mark.timeout(900)

TABLE1 = "fruit-tree-2-table1"
STALE_PANELS = [".summary-card", "#heatmaps", "#env-view", "#marginals-plot", "#composite-plot"]


def no_error_but_refusals(page):
    """Console errors except the refused requests Chromium logs itself ("Failed to load resource")."""
    assert [e for e in page.console_log.errors if "Failed to load resource" not in e] == []


def wait_stale(page, kind: str) -> None:
    page.wait_for_function("kind => document.querySelector('.summary-card').dataset.stale === kind", arg=kind,
                           timeout=COMPUTE_MS)


def test_a_refused_half_typed_expression_marks_every_panel_stale_and_names_both_utilities(page, live_server):
    open_dashboard(page, live_server)
    shown = page.input_value("#utility-spec")
    assert shown, "the spec field shows the utility drawn"
    for selector in STALE_PANELS:
        assert page.get_attribute(selector, "data-stale") is None, selector
    bad = "expr:r0 /"
    page.fill("#utility-spec", bad)
    page.press("#utility-spec", "Enter")
    wait_stale(page, "invalid")
    banner = page.inner_text("#stale-banner")
    assert page.is_visible("#stale-banner")
    # it names what is shown, what was asked and why it was refused (the API's own detail)
    detail = page.get_attribute('#messages .message.error[data-key="utility"]', "data-text")
    assert banner.startswith(f"showing {shown}; {bad} is not valid: ")
    assert detail in banner
    for selector in STALE_PANELS:
        assert page.get_attribute(selector, "data-stale") == "invalid", selector
        assert bad in page.get_attribute(selector, "data-stale-text"), selector
    # the table's values are not presented as current: they sit under the banner in a card marked stale
    assert page.evaluate("document.getElementById('actions-table').closest('[data-stale]') !== null")
    # a valid spec drawn: the marks go
    assert ready_token(page) == "error"
    page.fill("#utility-spec", "expr:r0 + r1")
    page.press("#utility-spec", "Enter")
    wait_update(page, "error")
    page.wait_for_function("() => document.querySelector('[data-stale]') === null", timeout=COMPUTE_MS)
    assert not page.is_visible("#stale-banner")
    no_error_but_refusals(page)


def test_an_undefined_expected_utility_is_explained_and_no_verdict_is_drawn(page, live_server):
    token = open_dashboard(page, live_server, f"?agent={TABLE1}")
    spec = "expr:r0/r1"
    with page.expect_response(lambda r: r.url.endswith(f"/api/agents/{TABLE1}/distribution")) as response:
        page.fill("#utility-spec", spec)
        page.press("#utility-spec", "Enter")
    answer = response.value.json()
    wait_update(page, token)
    assert answer["greedy_action"] is None and answer["greedy_undefined"]
    assert all(a["expected_utility"] is None and "r1 (carbs) = 0" in a["undefined"]["where"] for a in answer["actions"])
    # the explanation in place of E[u], per action
    cells = page.locator("#actions-table tbody td.undefined-utility")
    assert cells.count() == len(answer["actions"])
    for a, row in enumerate(answer["actions"]):
        cell = page.locator(f'#actions-table tbody tr[data-action="{a}"] td.undefined-utility')
        assert "r1 (carbs) = 0" in cell.inner_text()
        assert cell.get_attribute("title") == row["undefined"]["text"]
    # no greedy star, no greedy rollout, no verdict
    assert page.locator("#actions-table tbody tr.greedy").count() == 0
    assert page.locator("#heatmaps .heatmap-card.greedy").count() == 0
    assert page.get_attribute("#greedy-action", "data-undefined") == "true"
    assert page.inner_text("#greedy-action").startswith("none:")
    assert page.inner_text("#greedy-path").startswith("none:")
    verdict = page.inner_text("#attains")
    assert "misses" not in verdict and "attains" not in verdict and "utility is undefined" in verdict
    assert page.get_attribute("#attains", "data-attains") == "null"
    assert_no_console_errors(page)


def test_two_errors_in_a_row_leave_one_banner_the_newest(page, live_server):
    token = open_dashboard(page, live_server)
    page.fill("#utility-spec", "expr:r0 + r1")
    page.press("#utility-spec", "Enter")
    wait_update(page, token)
    # a half-typed expression in the form (its own request, refused) ...
    page.fill("#utility-expr", "r0 +")
    page.wait_for_selector("#messages .message.error", timeout=COMPUTE_MS)
    first = page.locator("#messages .message.error").first.get_attribute("data-text")
    # ... then a refused typed spec: it replaces the banner rather than stacking under it
    page.fill("#utility-spec", "expr:(r0")
    page.press("#utility-spec", "Enter")
    page.wait_for_function("first => { const m = [...document.querySelectorAll('#messages .message.error')];"
                           " return m.length === 1 && m[0].dataset.text !== first; }", arg=first, timeout=COMPUTE_MS)
    assert page.locator("#messages .message.error").count() == 1
    # dismissable
    page.click("#messages .message.error button")
    page.wait_for_function("() => document.querySelectorAll('#messages .message').length === 0")
    no_error_but_refusals(page)


def test_a_learner_picked_on_the_table1_agent_scores_with_its_own_utility(page, live_server):
    info = next(a for a in live_server.api("/api/agents") if a["id"] == TABLE1)
    learners = info["learners"]
    assert len(learners) > 2
    token = open_dashboard(page, live_server, f"?agent={TABLE1}")
    assert page.input_value("#utility-spec") == learners[0]["spec"]
    pick = learners[2]
    with page.expect_response(lambda r: r.url.endswith(f"/api/agents/{TABLE1}/distribution")) as response:
        page.select_option("#learner-select", str(pick["index"]))
    answer = response.value.json()
    token = wait_update(page, token)
    assert answer["learner"] == pick["index"]
    assert answer["utility_spec"] == pick["spec"] and answer["answered_by"] == "learner"
    # the field shows the utility used, and the link carries it
    assert page.input_value("#utility-spec") == pick["spec"]
    view = urllib.parse.parse_qs(urllib.parse.urlparse(page.url).query)
    assert view["learner"] == [str(pick["index"])]
    assert page.get_attribute(".summary-card", "data-stale") is None
    assert_no_console_errors(page)


def test_a_table_row_is_chosen_by_keyboard(page, live_server):
    open_dashboard(page, live_server)
    row = page.locator('#actions-table tbody tr[data-action="1"]')
    assert row.get_attribute("tabindex") == "0"
    row.focus()
    assert page.evaluate("document.activeElement.dataset.action") == "1"
    page.keyboard.press("Enter")
    page.wait_for_selector('#actions-table tbody tr[data-action="1"].chosen')
    page.wait_for_function("() => new URLSearchParams(location.search).get('action') === '1'")
    # Space too, on another row reached with Tab
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.dataset.action") == "2"
    page.keyboard.press(" ")
    page.wait_for_selector('#actions-table tbody tr[data-action="2"].chosen')
    assert page.locator("#actions-table tbody tr.chosen").count() == 1
    assert ready_token(page) != "error"
    assert_no_console_errors(page)


def test_an_outstanding_answer_marks_the_panels_updating_until_it_is_drawn(page, live_server):
    token = open_dashboard(page, live_server)
    held = []
    page.route("**/distribution", lambda route: held.append(route))
    page.fill('#utility-form input.param-number[data-param="deadline"]', "16")
    # the request is held: once it has been outstanding a moment, every panel says it is updating
    page.wait_for_function("() => document.querySelector('.summary-card').dataset.stale === 'updating'", timeout=COMPUTE_MS)
    assert page.inner_text("#stale-banner").startswith("updating…")
    for selector in STALE_PANELS:
        assert page.get_attribute(selector, "data-stale") == "updating", selector
    assert held, "the edit's request is the one outstanding"
    for route in held:
        route.continue_()
    page.unroute("**/distribution")
    wait_update(page, token)
    page.wait_for_function("() => document.querySelector('[data-stale]') === null", timeout=COMPUTE_MS)
    assert not page.is_visible("#stale-banner")
    assert_no_console_errors(page)
