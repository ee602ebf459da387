"""The baselines by name: build one (:func:`make_learner`) or train and evaluate one (:func:`train_baseline`)."""
from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from ..algorithms import BASELINES, AlgorithmError, canonical
from ..envs import Task
from ..evaluation import Evaluation, PolicyScore, TrainResult
from ..exact.oracle import exact_optimum
from ..utilities import Utility
from .common import Learner, check_int, evaluate_policy
from .eupg import EUPG, EUPGConfig
from .mocac import MOCAC, MOCACConfig
from .nsw_q import NSWQ, NSWQConfig


def make_learner(name: str, task: Task, utility: Utility, steps: int, seed: int, config: Any = None) -> Learner:
    """Build the named baseline's learner (``config`` None: its defaults)."""
    try:
        key = canonical(name)
    except AlgorithmError:
        key = None
    if key == "eupg":
        return EUPG(task, utility, config or EUPGConfig(), seed=seed)
    if key == "mocac":
        return MOCAC(task, utility, config or MOCACConfig(), seed=seed)
    if key == "nsw-q":
        return NSWQ(task, utility, config or NSWQConfig(), seed=seed, total_steps=steps)
    raise ValueError(f"name: unknown baseline {name!r}; allowed: {', '.join(BASELINES)}")


def train_baseline(name: str, task: Task, utility: Utility, steps: int, seed: int, config: Any = None,
                   on_eval: Callable[[int, list[Evaluation]], None] | None = None, eval_every: int | None = None,
                   eval_episodes: int = 20) -> TrainResult:
    """Train a baseline for ``steps`` environment steps; evaluate its greedy policy every
    ``eval_every`` steps (None: only at the end) and at the end, against the exact optimum.

    Greedy evaluation uses one episode on deterministic tasks and ``eval_episodes`` otherwise.
    ``on_eval(step, [evaluation])`` is called after each, as `mocdqn.training.train_run` calls it.
    """
    check_int("train_baseline", "steps", steps)
    if eval_every is not None:
        check_int("train_baseline", "eval_every", eval_every)
    learner = make_learner(name, task, utility, steps, seed, config)
    optimum = float(exact_optimum(task, utility).value)
    n_eval = 1 if task.deterministic else eval_episodes
    history: list[Evaluation] = []
    t0 = time.perf_counter()

    def evaluate(step: int) -> None:
        esr, mean_return = evaluate_policy(task, lambda o, a, t: learner.policy.act(o, a, t, greedy=True),
                                           utility, n_eval, seed=10_000 + seed)
        ev = Evaluation(0, utility.spec, optimum, PolicyScore("greedy", esr, mean_return, n_eval), steps=step)
        history.append(ev)
        if on_eval is not None:
            on_eval(step, [ev])

    for step in range(1, steps + 1):
        learner.env_step()
        if eval_every is not None and step % eval_every == 0 and step != steps:
            evaluate(step)
    evaluate(steps)
    return TrainResult(learner.policy, history, False, time.perf_counter() - t0)
