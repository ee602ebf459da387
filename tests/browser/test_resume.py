"""The Resume button: a cancelled run, and a failed one the page finds when it (re)loads, train on from their
last checkpoint through POST /api/runs/{id}/resume; the page shows the step it resumes from and follows the
resumed run as it follows a new one."""
from __future__ import annotations

import os
import signal
import time
import urllib.request

from .test_dashboard import COMPUTE_MS, assert_no_console_errors, open_dashboard

TOY = {"env": "toy", "utility": "product", "seed": 0, "steps": 100_000}


def status_has(page, words: str) -> None:
    page.wait_for_function("words => document.querySelector('#run-status').textContent.includes(words)",
                           arg=words, timeout=COMPUTE_MS)


def wait_run(server, run_id: str, until, timeout: float = COMPUTE_MS / 1000) -> dict:
    deadline = time.monotonic() + timeout
    while not until(info := server.api(f"/api/runs/{run_id}")):
        assert time.monotonic() < deadline, info
        time.sleep(0.2)
    return info


def delete_run(server, run_id: str) -> None:
    request = urllib.request.Request(f"{server.url}/api/runs/{run_id}", method="DELETE")
    with urllib.request.urlopen(request, timeout=60) as response:
        assert response.status == 200


def click_resume(page, run_id: str) -> None:
    assert page.is_visible("#train-resume")
    with page.expect_response(lambda r: r.url.endswith(f"/api/runs/{run_id}/resume")) as response:
        page.click("#train-resume")
    assert response.value.status == 202, response.value.text()
    status_has(page, f"run {run_id}: running")
    assert page.is_hidden("#train-resume") and page.is_enabled("#train-cancel")


def cancel_and_delete(page, server, run_id: str) -> None:
    page.click("#train-cancel")
    status_has(page, "cancelled")
    wait_run(server, run_id, lambda i: i["resumable"])      # its worker has saved and gone
    delete_run(server, run_id)


def test_a_cancelled_run_resumes_from_the_page(page, live_server):
    open_dashboard(page, live_server)
    page.wait_for_selector("#train-panel[data-environments]")
    assert page.is_hidden("#train-resume")
    page.select_option("#train-env", "toy")
    page.fill("#train-utility", "product")
    page.fill("#train-steps", str(TOY["steps"]))
    with page.expect_response(lambda r: r.url.endswith("/api/runs") and r.request.method == "POST") as response:
        page.click("#train-start")
    run_id = response.value.json()["id"]
    status_has(page, "running")
    wait_run(live_server, run_id, lambda i: i["evaluations"])
    page.click("#train-cancel")
    status_has(page, "cancelled · resumable from step")
    info = live_server.api(f"/api/runs/{run_id}")
    assert info["resumable"] and f"resumable from step {info['resume_step']} of 100000" in page.inner_text("#run-status")
    click_resume(page, run_id)
    cancel_and_delete(page, live_server, run_id)
    assert_no_console_errors(page)


def test_a_failed_run_is_shown_when_the_page_loads_and_resumes(page, live_server):
    run_id = live_server.api("/api/runs", dict(TOY))["id"]
    wait_run(live_server, run_id, lambda i: i["evaluations"])
    # its worker dies (as when the server that ran it was killed): the run fails, its last checkpoint kept
    os.kill(live_server.server.config.app.state.runs.get(run_id).process.pid, signal.SIGKILL)
    failed = wait_run(live_server, run_id, lambda i: i["status"] == "failed" and i["resumable"])
    open_dashboard(page, live_server)
    status_has(page, f"run {run_id}: failed")
    assert f"resumable from step {failed['resume_step']} of 100000" in page.inner_text("#run-status")
    page.wait_for_selector("#curve-card:not([hidden]) #curve-plot .main-svg", timeout=COMPUTE_MS)
    click_resume(page, run_id)
    cancel_and_delete(page, live_server, run_id)
    assert_no_console_errors(page)
