"""MO-CDQN on MO-Gymnasium environments it has no exact model of, against morl-baselines' EUPG on the same budget.

    python benchmarks/environments.py [--rows resource-gathering,mountaincar] [--seeds 3] [--steps N]
                                      [--jobs 2] [--out DIR] [--budget SECONDS] [--quick] [--set KEY=VALUE ...]

Rows (each trained through the library path every Gymnasium environment takes: `make_task(<id>)`, derived
encoding and support, Monte-Carlo evaluation):

* **resource-gathering-v0** (stochastic: enemies attack with probability 0.1 and end the episode), gamma 0.9,
  horizon 100, under ``expr:min(r1, r2) + c*r0; c=2`` (both resources, a hit costs 2). The exact optimum
  0.1668 is the 18-step route that passes no enemy; no linear weighting's optimal policy takes it (the best
  scores 0.1225, 73 %), so a linear-scalarisation method cannot reach it. The learned greedy policy is scored
  both by Monte-Carlo episodes of the real environment and exactly, through the exact model written for this
  benchmark (`benchmarks/resource_gathering_model.py`, checked against the real environment by
  tests/benchmarks/test_resource_gathering_model.py; not in the library).
* **mo-mountaincar-v0** (continuous observations, random start), objectives time and reverse, gamma 1, horizon
  200, under the threshold ``expr:where(r0 >= -d, 1, 0) + 0.001 * r1; d=180`` (reach the goal within 180 steps;
  fewer reverse accelerations break ties). Reported: the share of evaluation episodes that reach the goal.

Per row, seed and algorithm one job; each finished job is written to ``OUT/<row>-<algo>-seed<s>.json`` and not
repeated (``--budget``: no job is started after that many seconds; run again to go on). Printed: per row and
algorithm the median greedy ESR over seeds (each a Monte-Carlo mean of ``--eval-episodes`` episodes with its
95 % interval), the exact ESR where the benchmark has a model, the goal rate, wall-clock and env steps/s.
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

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _runs import parse_overrides  # noqa: E402

ROWS = {
    "resource-gathering": {
        "env": "resource-gathering-v0", "task": {"gamma": 0.9, "horizon": 100},
        "utility": "expr:min(r1, r2) + c*r0; c=2", "steps": 150_000, "quick_steps": 20_000,
        "config": {"exploration_fraction": 0.5, "eval_every": 10_000, "eval_episodes": 50}, "model": True,
    },
    # the same, on a finer grid for the two resources (the derived support's 11 atoms on [0, 1.25] put 0.9^17 =
    # 0.167 between atoms 0.125 and 0.25, which biases E[min(r1, r2)] down by 0.03) and 6 on the enemy's
    # [-1.25, 0] (its returns are 0 or -1): 6 x 21 x 21 atoms
    "resource-gathering-fine": {
        "env": "resource-gathering-v0", "task": {"gamma": 0.9, "horizon": 100},
        "utility": "expr:min(r1, r2) + c*r0; c=2", "steps": 150_000, "quick_steps": 20_000,
        "config": {"exploration_fraction": 0.5, "eval_every": 10_000, "eval_episodes": 50}, "model": True,
        "support": {"v_min": [-1.25, 0.0, 0.0], "v_max": [0.0, 1.25, 1.25], "n_atoms": [6, 21, 21]},
    },
    "mountaincar": {
        "env": "mo-mountaincar-v0", "task": {"gamma": 1.0, "horizon": 200, "objectives": [0, 1]},
        "utility": "expr:where(r0 >= -d, 1, 0) + 0.001 * r1; d=180", "steps": 200_000, "quick_steps": 20_000,
        "config": {"exploration_fraction": 0.5, "eval_every": 20_000, "eval_episodes": 20, "exploration_duration": 2.0},
        "model": False,
    },
}
ALGOS = ("mo-cdqn", "eupg")


def _mocdqn(job: dict) -> dict:
    import torch

    torch.set_num_threads(1)
    import mocdqn
    from mocdqn.evaluation import run_episodes, score_values
    from mocdqn.training import train_run

    row = ROWS[job["row"]]
    task = mocdqn.make_task(row["env"], **row["task"])
    config = mocdqn.default_config(task.name, **{**row["config"], **job["overrides"]})
    u = mocdqn.utility(row["utility"], n_objectives=task.n_objectives)
    t0 = time.perf_counter()
    curve = []

    def on_eval(step, evs):
        curve.append((step, evs[0].greedy.esr, evs[0].greedy.ci95))
        print(f"  {job['row']} mo-cdqn seed {job['seed']} step {step}: {evs[0].describe()} ({time.perf_counter() - t0:.0f} s)",
              flush=True)

    support = mocdqn.Support(**row["support"], n_objectives=task.n_objectives) if row.get("support") else None
    result = train_run(task, [u], steps=job["steps"], seed=job["seed"], config=config, on_eval=on_eval,
                       out=job.get("ckpt"), support=support)
    wall = time.perf_counter() - t0
    agent = result.agent
    returns = run_episodes(agent, 0, job["eval_episodes"], True, seed=777_000 + job["seed"])
    score = score_values(u, returns, "greedy")
    out = {"row": job["row"], "algo": "mo-cdqn", "seed": job["seed"], "steps": job["steps"], "wall_s": wall,
           "steps_per_s": job["steps"] / wall, "esr": score.esr, "ci95": score.ci95, "episodes": score.episodes,
           "mean_return": list(score.mean_return), "curve": curve, "support": agent.support.to_json(),
           "support_note": task.support_note, "clipped": result.clipped.tolist(), "version": mocdqn.__version__}
    if row["model"]:
        import resource_gathering_model as rg
        decide = _decider(agent)
        out["exact_esr"] = rg.policy_esr(row["utility"], decide, gamma=row["task"]["gamma"], horizon=row["task"]["horizon"])
        out["route"] = [list(x) for x in rg.route(decide, gamma=row["task"]["gamma"], horizon=row["task"]["horizon"])]
    if row["env"] == "mo-mountaincar-v0":
        out["goal_rate"] = float(np.mean(returns[:, 0] > -task.horizon))
    return out


def _decider(agent):
    """The agent's greedy action at a model state (resource-gathering's states are its observations)."""
    def decide(state, accrued, t):
        return int(agent.act(np.asarray(state, dtype=np.float32), np.asarray(accrued, dtype=np.float64), int(t), greedy=True))
    return decide


def _eupg(job: dict) -> dict:
    import torch

    torch.set_num_threads(1)
    import mocdqn
    from _morl_eupg import run_morl_eupg

    row = ROWS[job["row"]]
    task = mocdqn.make_task(row["env"], **row["task"])
    u = mocdqn.utility(row["utility"], n_objectives=task.n_objectives)
    objectives = row["task"].get("objectives")
    r = run_morl_eupg(row["env"], {}, u, job["steps"], job["seed"], row["task"]["gamma"], row["task"]["horizon"],
                      job["eval_episodes"], objectives=objectives)
    out = {"row": job["row"], "algo": "eupg", "seed": job["seed"], "steps": r["steps"], "wall_s": r["wall_clock_s"],
           "steps_per_s": r["steps"] / max(r["wall_clock_s"], 1e-9), "esr": r["greedy_esr_mean"],
           "ci95": r["greedy_esr_ci95"], "episodes": job["eval_episodes"], "mean_return": r["greedy_return_mean"],
           "morl_baselines_version": r["morl_baselines_version"], "version": mocdqn.__version__}
    if ROWS[job["row"]]["env"] == "mo-mountaincar-v0":
        out["goal_rate"] = None          # the runner returns means only: the mean time return says it (-200: never)
    return out


def _run(job: dict) -> dict:
    path = Path(job["result"])
    if path.is_file():
        return json.loads(path.read_text())
    out = _mocdqn(job) if job["algo"] == "mo-cdqn" else _eupg(job)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    tmp.replace(path)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rows", default=",".join(ROWS))
    p.add_argument("--algos", default=",".join(ALGOS))
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--steps", type=int, default=None, help="override every row's budget")
    p.add_argument("--eval-episodes", type=int, default=200)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", default=str(ROOT / "runs" / "benchmarks" / "environments"))
    p.add_argument("--budget", type=float, default=None, help="start no job after this many seconds")
    p.add_argument("--quick", action="store_true", help="each row's short budget (a smoke run, not the result)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args()
    # a SIGTERM leaves through the pool's context, which terminates its workers (else they run on, orphaned)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = []
    for name in args.rows.split(","):
        row = ROWS[name]
        steps = args.steps or (row["quick_steps"] if args.quick else row["steps"])
        for algo in args.algos.split(","):
            for seed in range(args.seeds):
                tag = f"{name}-{algo}-seed{seed}-{steps}"
                jobs.append({"row": name, "algo": algo, "seed": seed, "steps": steps, "eval_episodes": args.eval_episodes,
                             "overrides": parse_overrides(args.set), "result": str(out / f"{tag}.json"),
                             "ckpt": str(out / tag) if algo == "mo-cdqn" else None})
    t0 = time.perf_counter()
    done = [json.loads(Path(j["result"]).read_text()) for j in jobs if Path(j["result"]).is_file()]
    todo = [j for j in jobs if not Path(j["result"]).is_file()]
    ctx = mp.get_context("spawn")
    with ctx.Pool(processes=args.jobs) as pool:
        pending = []
        for job in todo:
            if args.budget is not None and time.perf_counter() - t0 > args.budget:
                break
            pending.append(pool.apply_async(_run, (job,)))
        for r in pending:
            done.append(r.get())
    report(done, args)


def report(results: list[dict], args) -> None:
    import mocdqn

    print(f"\nmocdqn {mocdqn.__version__}; {len(results)} runs")
    print("| environment | algorithm | steps | seeds | greedy ESR (median of seeds; each Monte-Carlo +- 95 %) | "
          "exact ESR | goal | optimum | wall-clock | steps/s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in ROWS:
        opt = None
        if ROWS[name]["model"]:
            import resource_gathering_model as rg
            opt = rg.optimum(ROWS[name]["utility"], gamma=ROWS[name]["task"]["gamma"], horizon=ROWS[name]["task"]["horizon"])
        for algo in ALGOS:
            rs = sorted((r for r in results if r["row"] == name and r["algo"] == algo), key=lambda r: r["seed"])
            if not rs:
                continue
            esr = statistics.median(r["esr"] for r in rs)
            each = ", ".join(f"{r['esr']:.4f} +- {r['ci95']:.4f}" for r in rs)
            exact = ", ".join(f"{r['exact_esr']:.4f}" for r in rs if "exact_esr" in r) or "n/a"
            goal = ", ".join(f"{r['goal_rate']:.2f}" for r in rs if r.get("goal_rate") is not None) or "n/a"
            wall = statistics.median(r["wall_s"] for r in rs)
            sps = statistics.median(r["steps_per_s"] for r in rs)
            print(f"| {ROWS[name]['env']} | {algo} | {rs[0]['steps']:,} | {len(rs)} | {esr:.4f} ({each}) | {exact} | {goal} | "
                  f"{'n/a' if opt is None else f'{opt:.4f}'} | {wall:.0f} s | {sps:.0f} |")


if __name__ == "__main__":
    main()
