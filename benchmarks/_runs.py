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
    def on_eval(step, evs):
        curve.append((step, evs[0].fraction_greedy))
        if job.get("verbose"):
            print(f"  seed {job['seed']} step {step}: greedy ESR {evs[0].greedy.esr:.4f} "
                  f"(fraction {evs[0].fraction_greedy:.4f}), {time.perf_counter() - t0:.0f} s", flush=True)

    result = train_run(task, job["utilities"], steps=job["steps"], seed=job["seed"], config=config,
                       out=job.get("out"), on_eval=on_eval)
    wall = time.perf_counter() - t0
    evals = result.evaluations
    return {"seed": job["seed"], "wall_s": wall, "steps": job["steps"], "steps_per_s": job["steps"] / wall,
            "evaluations": [e.to_json() for e in evals], "curve": curve,
            "first_step_at_099": next((s for s, f in curve if f >= 0.99), None)}


def common_arguments(p) -> None:
    """The arguments every learning benchmark takes."""
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--jobs", type=int, default=2, help="processes (one torch thread each)")
    p.add_argument("--verbose", action="store_true", help="print every evaluation as it happens")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a hyper-parameter of mocdqn.Config, e.g. --set exploration_duration=2")


def seed_jobs(args, env: str, task: dict, utilities: list) -> list[dict[str, Any]]:
    return [{"env": env, "task": task, "utilities": utilities, "steps": args.steps, "seed": s,
             "verbose": args.verbose, "config": parse_overrides(args.set)} for s in range(args.seeds)]


def run_seeds(jobs: list[dict[str, Any]], processes: int) -> list[dict[str, Any]]:
    ctx = mp.get_context("spawn")
    with ctx.Pool(processes=processes) as pool:
        return pool.map(_one, jobs, chunksize=1)


def median(xs):
    return statistics.median(xs) if xs else float("nan")


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["tau=0.05", "hidden=64,64"]`` -> ``{"tau": 0.05, "hidden": (64, 64)}``."""
    import ast

    out: dict[str, Any] = {}
    for item in items:
        key, _, value = item.partition("=")
        if key == "hidden":
            out[key] = tuple(int(x) for x in value.split(","))
            continue
        try:
            out[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[key] = value
    return out
