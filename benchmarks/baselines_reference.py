"""The project's EUPG beside morl-baselines' EUPG (its reference implementation), same tasks, budgets and seeds.

    python benchmarks/baselines_reference.py [--tasks fruit-tree,dst] [--seeds 5] [--steps 100000] [--jobs 2]
                                             [--out DIR] [--budget SECONDS]

Tasks (issue 24): Fruit-Tree depth 7, objectives 0, 1, 2, gamma 0.99, under ``product``; Deep-Sea-Treasure
(default map, gamma 1, horizon 100) under ``dst-debt:debt=20,deadline=19``. Per task, algorithm and seed the
final greedy policy's ESR as a fraction of the exact optimum (mocdqn's oracle), median over seeds.

Both are REINFORCE on whole episodes with a policy that sees the accrued return; they differ by design in
what they scalarise: morl-baselines' EUPG weights each step by ``u(future return)`` alone (the return still to
come, without what was collected), the project's by ``u(accrued + future)``, the episode's return, which is
what ESR scores (paper Sec. 3; mocdqn/baselines/eupg.py). On Fruit-Tree every reward arrives at the leaf, so
the two are the same signal there; on Deep-Sea-Treasure the time penalty accrues every step, so they differ.
morl-baselines' own defaults are used (learning rate, network, gamma as given); its greedy policy is the
argmax of its network, fed the undiscounted accrued reward as in its training (benchmarks/_morl_eupg.py).

Each finished job is written to ``OUT/<task>-<algo>-seed<s>-<steps>.json`` and not repeated.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import signal
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

TASKS = {
    "fruit-tree": {"task": ("fruit-tree", {"objectives": [0, 1, 2]}), "utility": "product",
                   "gym": ("fruit-tree-v0", {"depth": 7}, 3), "gamma": 0.99, "horizon": 7},
    "dst": {"task": ("deep-sea-treasure", {}), "utility": "dst-debt:debt=20,deadline=19",
            "gym": ("deep-sea-treasure-v0", {}, None), "gamma": 1.0, "horizon": 100},
}
ALGOS = ("mocdqn-eupg", "morl-baselines-eupg")


def _job(job: dict) -> dict:
    path = Path(job["result"])
    if path.is_file():
        return json.loads(path.read_text())
    import torch

    torch.set_num_threads(1)
    import mocdqn
    from mocdqn.baselines import train_baseline
    from mocdqn.exact.oracle import exact_optimum, fraction_of_optimum

    spec = TASKS[job["task"]]
    name, kwargs = spec["task"]
    task = mocdqn.make_task(name, **kwargs)
    u = mocdqn.utility(spec["utility"], n_objectives=task.n_objectives)
    optimum = float(exact_optimum(task, u).value)
    t0 = time.perf_counter()
    if job["algo"] == "mocdqn-eupg":
        result = train_baseline("eupg", task, u, job["steps"], job["seed"])
        esr = result.history[-1].greedy.esr
        extra = {}
    else:
        from _morl_eupg import run_morl_eupg
        env_id, env_kwargs, objectives = spec["gym"]
        r = run_morl_eupg(env_id, env_kwargs, u, job["steps"], job["seed"], spec["gamma"], spec["horizon"], 1,
                          objectives=objectives)
        esr = r["greedy_esr_mean"]
        extra = {"morl_baselines_version": r["morl_baselines_version"], "greedy_return": r["greedy_return_mean"]}
    out = {"task": job["task"], "algo": job["algo"], "seed": job["seed"], "steps": job["steps"], "esr": esr,
           "optimum": optimum, "fraction": fraction_of_optimum(esr, optimum), "wall_s": time.perf_counter() - t0,
           "version": mocdqn.__version__, **extra}
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    tmp.replace(path)
    print(f"  {job['task']} {job['algo']} seed {job['seed']}: ESR {esr:.4f} = {out['fraction']:.3f} of {optimum:.4f} "
          f"({out['wall_s']:.0f} s)", flush=True)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", default=",".join(TASKS))
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", default=str(ROOT / "runs" / "benchmarks" / "baselines_reference"))
    p.add_argument("--budget", type=float, default=None, help="start no job after this many seconds")
    args = p.parse_args()
    # a SIGTERM leaves through the pool's context, which terminates its workers (else they run on, orphaned)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [{"task": t, "algo": a, "seed": s, "steps": args.steps, "result": str(out / f"{t}-{a}-seed{s}-{args.steps}.json")}
            for t in args.tasks.split(",") for s in range(args.seeds) for a in ALGOS]
    t0 = time.perf_counter()
    results = []
    with mp.get_context("spawn").Pool(processes=args.jobs) as pool:
        pending = []
        for job in jobs:
            if args.budget is not None and time.perf_counter() - t0 > args.budget and not Path(job["result"]).is_file():
                break
            pending.append(pool.apply_async(_job, (job,)))
        results = [r.get() for r in pending]
    import mocdqn
    print(f"\nmocdqn {mocdqn.__version__}; final greedy ESR as a fraction of the exact optimum, {args.steps:,} steps")
    print("| task | algorithm | seeds | median fraction | per seed | median ESR (optimum) | median wall-clock |")
    print("|---|---|---|---|---|---|---|")
    for t in TASKS:
        for a in ALGOS:
            rs = sorted((r for r in results if r["task"] == t and r["algo"] == a), key=lambda r: r["seed"])
            if rs:
                each = ", ".join(f"{r['fraction']:.3f}" for r in rs)
                median = statistics.median(r["fraction"] for r in rs)
                wall = statistics.median(r["wall_s"] for r in rs)
                esr = statistics.median(r["esr"] for r in rs)
                print(f"| {t} | {a} | {len(rs)} | {median:.3f} | {each} | {esr:.4f} ({rs[0]['optimum']:.4f}) | {wall:.0f} s |")

if __name__ == "__main__":
    main()
