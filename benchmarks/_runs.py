"""Shared helper of the learning benchmarks: train seeds in a process pool, one torch thread each."""
from __future__ import annotations

import multiprocessing as mp
import statistics
import time
from typing import Any


def _one(job: dict[str, Any]) -> dict[str, Any]:
    import torch

    torch.set_num_threads(1)  # several runs share the cores: one thread each avoids oversubscription
    import mocdqn
    from mocdqn.training import train_run

    task = mocdqn.make_task(job["env"], **job.get("task", {}))
    config = mocdqn.default_config(task.name, **job.get("config", {}))
    t0 = time.perf_counter()
    curve: list[tuple[int, float]] = []
    result = train_run(task, job["utilities"], steps=job["steps"], seed=job["seed"], config=config,
                       out=job.get("out"), on_eval=lambda step, evs: curve.append((step, evs[0].fraction_greedy)))
    wall = time.perf_counter() - t0
    evals = result.evaluations
    return {"seed": job["seed"], "wall_s": wall, "steps": job["steps"], "steps_per_s": job["steps"] / wall,
            "evaluations": [e.to_json() for e in evals], "curve": curve,
            "first_step_at_099": next((s for s, f in curve if f >= 0.99), None)}


def run_seeds(jobs: list[dict[str, Any]], processes: int) -> list[dict[str, Any]]:
    ctx = mp.get_context("spawn")
    with ctx.Pool(processes=processes) as pool:
        return pool.map(_one, jobs, chunksize=1)


def median(xs):
    return statistics.median(xs) if xs else float("nan")
