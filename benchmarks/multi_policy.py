"""Distributed MO-CDQN: wall-clock per environment step (updates included) for M learners.

    python benchmarks/multi_policy.py [--steps 3000] [--learners 1,2,5,10] [--threads 1]

Fruit-Tree, first two objectives, default hyper-parameters. Side by side in one run:

- batched: one agent with M learners (stacked parameters, one forward and one backward
  pass for all M, one shared replay), as `mocdqn train --algo distributed` runs it;
- looped: the straightforward alternative, M single-policy agents stepped in a Python
  loop over learners (each forward, backward and optimiser step done M times; the
  environment is still stepped once per step, so only the learning work is compared).

Targets (issue #3): batched M = 5 at most 2x M = 1, and M = 10 at most 3x.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch

import mocdqn
from mocdqn.learn.trainer import Trainer, new_agent

UTILITIES = ["max", "min", "product", "ggi:w=0.7,0.3", "ideal-distance:w=0.5,0.5,ideal=10,10"]


def utilities_for(m: int) -> list[str]:
    """M distinct utilities: the five Table-1 ones, then a GGI weight sweep."""
    extra = [f"ggi:w={w:.2f},{1 - w:.2f}" for w in np.linspace(0.55, 0.95, 9)]
    return (UTILITIES + extra)[:m]


def time_batched(task, m: int, steps: int, warmup: int) -> float:
    cfg = mocdqn.default_config(task.name, learning_starts=warmup // 2, eval_every=10**9)
    trainer = Trainer(new_agent(task, utilities_for(m), cfg, seed=0), seed=0)
    trainer.run(warmup, evaluate_at_end=False)
    start = time.perf_counter()
    trainer.run(steps, start=warmup, evaluate_at_end=False)
    return (time.perf_counter() - start) / steps * 1e3


def time_looped(task, m: int, steps: int, warmup: int) -> float:
    cfg = mocdqn.default_config(task.name, learning_starts=warmup // 2, eval_every=10**9)
    trainers = [Trainer(new_agent(task, [u], cfg, seed=i), seed=i) for i, u in enumerate(utilities_for(m))]
    lead = trainers[0]
    for tr in trainers:
        tr.run(warmup, evaluate_at_end=False)
    start = time.perf_counter()
    for step in range(warmup + 1, warmup + steps + 1):
        # every learner proposes (a forward pass each), the lead steps the env once
        for tr in trainers[1:]:
            tr.behaviour_action(step)
        lead.env_step(step)
        if step % cfg.train_frequency == 0:
            for tr in trainers:
                tr.update(lead.replay.sample(cfg.batch_size, tr.rng))
    return (time.perf_counter() - start) / steps * 1e3


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--warmup", type=int, default=1000)
    p.add_argument("--learners", default="1,2,5,10")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    task = mocdqn.make_task("fruit-tree", objectives=[0, 1])
    cfg = mocdqn.default_config(task.name)
    print(f"Fruit-Tree 2 objectives, K = {np.prod(task.default_support()['n_atoms'])} atoms, hidden {cfg.hidden}, "
          f"batch {cfg.batch_size}, one update every {cfg.train_frequency} steps, {args.threads} torch thread(s)")
    print(f"{'M':>3} | {'batched ms/step':>15} {'x M=1':>6} | {'looped ms/step':>14} {'x M=1':>6} | {'looped/batched':>14}")
    base_b = base_l = None
    for m in [int(x) for x in args.learners.split(",")]:
        b = time_batched(task, m, args.steps, args.warmup)
        lp = time_looped(task, m, args.steps, args.warmup)
        base_b = base_b or b
        base_l = base_l or lp
        print(f"{m:>3} | {b:>15.3f} {b / base_b:>6.2f} | {lp:>14.3f} {lp / base_l:>6.2f} | {lp / b:>14.2f}")


if __name__ == "__main__":
    main()
