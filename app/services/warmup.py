"""Warm the caches at server start: each shipped agent's default view, computed once in the background.

The first ``/distribution`` answer of a fresh process is many times slower than the next (the exact
oracle's solve, the greedy and true rollouts' decisions, the network's first forward passes): the page's
first heatmaps waited for it. A daemon thread asks the page's default agent's default view (the start
state, its own utility, the pair 0, 1: what the page opens on) and its states listing, so that the page's
own first request finds them in the caches (``Settings.warm_up``). It does not delay start-up, and an
agent that fails is skipped (its request reports the error as before).
"""
from __future__ import annotations

import logging
import threading

import numpy as np

from .decision import DistributionService, validate
from .registry import Registry

log = logging.getLogger(__name__)

#: The agent the page opens when the link names none (static/js/actions.js init): warmed first.
PAGE_DEFAULT_AGENT = "dst-deadlines"


def warm_default_views(registry: Registry, service: DistributionService, stop: threading.Event | None = None) -> None:
    """Compute the page's default agent's default view and states listing through ``service`` (its caches),
    unless ``stop`` is set first."""
    # the page's default agent only: warming all six shipped agents takes ~2 s of CPU right at start, which
    # slows the very page it is meant to speed up (and every other agent's first answer is ~0.5 s anyway)
    entries = [e for e in registry.list() if e.source == "shipped" and e.id == PAGE_DEFAULT_AGENT]
    for entry in entries:
        if stop is not None and stop.is_set():
            return
        try:
            task = entry.agent.task
            service.states(entry)
            pair = None if task.n_objectives == 1 else [0, 1]
            q = validate(entry, task.initial_state(), np.zeros(task.n_objectives).tolist(), 0, None, None, pair)
            service.compute(entry, q)
        except Exception as e:  # noqa: BLE001 - a warm-up must never take the server down; the request will say why
            log.warning("warm-up of %s skipped: %s", entry.id, e)


class Warmup:
    """`warm_default_views` in a daemon thread, after ``before()`` if given; `stop` ends it at shutdown
    (a process must not exit while the thread is inside torch)."""

    def __init__(self, registry: Registry, service: DistributionService, before=None):
        self._stop = threading.Event()

        def run():
            if before is not None:
                try:
                    before()
                except Exception as e:  # noqa: BLE001 - as above
                    log.warning("warm-up step skipped: %s", e)
            warm_default_views(registry, service, self._stop)

        self.thread = threading.Thread(target=run, name="dashboard-warmup", daemon=True)
        self.thread.start()

    def stop(self, timeout: float = 30.0) -> None:
        """Ask the thread to stop after the agent it is warming, and wait for it."""
        self._stop.set()
        self.thread.join(timeout)
