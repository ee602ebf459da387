"""Issue #6.3, load: 200 concurrent distribution requests with edited utilities while a training run
trains, through the live server (``benchmarks/load.py`` is the same scenario with its figures).

Every answer must equal mocdqn's own computation (learner, expected utilities, greedy action, exact
optimum), and the run must finish correctly: every step, a last evaluation, a checkpoint that loads
with those steps, and a registered agent that answers as that checkpoint does. Speed is printed
(``-s``), never asserted.
"""
from __future__ import annotations

from benchmarks.load import run_load

from .helpers import SHIPPED

REQUESTS = 200
RUN_STEPS = 1500        # a toy run of a few seconds, in progress while the requests are answered


def test_concurrent_edited_distributions_while_training(live, checkpoints):
    report = run_load(live.url, checkpoints, SHIPPED, n_requests=REQUESTS, run_steps=RUN_STEPS)
    print("\n" + "\n".join(report.lines()))
    assert len(report.answers) == REQUESTS
    assert report.problems == []
    # the load met a run that was training (its worker had taken steps and had not finished)
    assert report.run_during_load["status"] == "running" and report.run_during_load["steps_done"] > 0
    assert report.run_final["status"] == "finished" and report.run_final["steps_done"] == RUN_STEPS
