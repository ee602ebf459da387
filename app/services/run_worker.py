"""The training process of a dashboard run (started with the multiprocessing "spawn" context).

Imports only mocdqn (and torch), so that a child starts fast; it talks to the server through a Queue of
``(kind, payload)`` messages: ``progress``, ``eval``, ``done`` or ``error``.
"""
from __future__ import annotations

import faulthandler
import math
import signal
import traceback
from pathlib import Path

import torch

import mocdqn
from mocdqn.core import Support
from mocdqn.training import train_run


def evaluation_row(step: int, evals) -> dict:
    rows = []
    for e in evals:
        frac = e.fraction_greedy
        rows.append({"learner": e.learner, "utility": e.utility, "esr": float(e.greedy.esr),
                     "optimum": float(e.optimum), "fraction": float(frac) if math.isfinite(frac) else None})
    return {"steps": int(step), "learners": rows}


def main(spec: dict, out: str, stop, queue) -> None:
    """Train ``spec`` (validated by the server) into ``out``; ``stop`` is a multiprocessing Event."""
    if hasattr(signal, "SIGUSR1"):   # `kill -USR1 <pid>` writes where a stuck worker is to <out>/worker-stack.txt
        Path(out).mkdir(parents=True, exist_ok=True)
        stack_file = open(Path(out) / "worker-stack.txt", "w")  # noqa: SIM115 - open for the process's life
        faulthandler.register(signal.SIGUSR1, file=stack_file, all_threads=True)
    try:
        torch.set_num_threads(1)
        task = mocdqn.make_task(spec["env"], objectives=spec.get("objectives"), map=spec.get("map"))
        conditioning = spec.get("condition")
        utilities = [] if conditioning else [mocdqn.utility(u, n_objectives=task.n_objectives) for u in spec["utilities"]]
        config = mocdqn.default_config(task.name, **spec.get("config", {}))
        support = Support(**spec["support"]) if spec.get("support") else None
        total = int(spec["steps"])
        every = max(1, total // 100)
        last = {"n": 0}

        def on_progress(step: int) -> None:
            # about every 1 % of the budget (the loop moves up to n_envs steps at a time), and the end
            if step // every > last["n"] // every or step == total:
                queue.put(("progress", {"steps_done": step, "steps_total": total}))
            last["n"] = step

        def should_stop() -> bool:
            return stop.is_set()

        def on_eval(step: int, evals) -> None:
            queue.put(("eval", evaluation_row(step, evals)))

        result = train_run(task, utilities, steps=total, seed=int(spec.get("seed", 0)), config=config,
                           support=support, out=out, algorithm=None if conditioning else spec.get("algorithm"),
                           conditioning=conditioning,
                           should_stop=should_stop, on_eval=on_eval, on_progress=on_progress)
        queue.put(("done", {"interrupted": bool(result.interrupted), "steps": int(result.agent.steps)}))
    except BaseException as e:  # the server must learn why; the process ends anyway
        queue.put(("error", f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}"))
