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
    curve: list[tuple[int, float]] = []              # (step, worst learner's fraction of its optimum)
    learner_curves: list[tuple[int, list[float]]] = []

    def on_eval(step, evs):
        fractions = [e.fraction_greedy for e in evs]
        curve.append((step, min(fractions)))
        learner_curves.append((step, fractions))
        if job.get("verbose"):
            print(f"  seed {job['seed']} step {step}: greedy ESR {[round(e.greedy.esr, 4) for e in evs]} "
                  f"(fractions {[round(f, 4) for f in fractions]}), {time.perf_counter() - t0:.0f} s", flush=True)

    support = mocdqn.Support(**job["support"]) if job.get("support") else None
    result = train_run(task, job["utilities"], steps=job["steps"], seed=job["seed"], config=config,
                       support=support, out=job.get("out"), on_eval=on_eval)
    wall = time.perf_counter() - t0
    evals = result.evaluations
    out = {"seed": job["seed"], "wall_s": wall, "steps": job["steps"], "steps_per_s": job["steps"] / wall,
           "evaluations": [e.to_json() for e in evals], "curve": curve, "learner_curves": learner_curves,
           "first_step_at_099": next((s for s, f in curve if f >= 0.99), None)}
    if job.get("paths"):
        out["paths"] = learner_paths(result.agent)
    return out


def learner_paths(agent) -> list[dict[str, Any]]:
    """Every learner's greedy path from the start state: the return it reaches, against the exact optimum."""
    from mocdqn.evaluation import greedy_path
    from mocdqn.exact.oracle import exact_optimum

    paths = []
    for m, u in enumerate(agent.utilities):
        path = greedy_path(agent, learner=m)
        last = path[-1]
        reached = [a + (agent.task.gamma[j] ** last.t) * r for j, (a, r) in enumerate(zip(last.accrued, last.reward))]
        opt = exact_optimum(agent.task, u)
        paths.append({"learner": m, "utility": u.spec, "reached": reached, "steps": len(path),
                      "optimal_return": list(opt.final_return), "optimum": opt.value})
    return paths


def common_arguments(p) -> None:
    """The arguments every learning benchmark takes."""
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=0, help="seeds first-seed .. first-seed + seeds - 1 (to add seeds to a set)")
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--jobs", type=int, default=2, help="processes (one torch thread each)")
    p.add_argument("--verbose", action="store_true", help="print every evaluation as it happens")
    p.add_argument("--out", default=None, help="write each seed's checkpoint to OUT/seed-<s>")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a hyper-parameter of mocdqn.Config, e.g. --set exploration_duration=2")


def seed_jobs(args, env: str, task: dict, utilities: list, **extra) -> list[dict[str, Any]]:
    """One job per seed; with ``args.out`` each seed's checkpoint goes to ``OUT/seed-<s>``."""
    out = getattr(args, "out", None)
    return [{"env": env, "task": task, "utilities": utilities, "steps": args.steps, "seed": s,
             "verbose": args.verbose, "config": parse_overrides(args.set),
             "out": f"{out}/seed-{s}" if out else None, **extra}
            for s in range(args.first_seed, args.first_seed + args.seeds)]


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
