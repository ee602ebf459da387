"""Cost of a resumable checkpoint: the agent alone vs the agent with the trainer's state.

    python benchmarks/checkpoint_cost.py [--repeats 5]

`mocdqn train` writes a checkpoint at every evaluation; with the trainer's state (Adam
moments, every replay row, the RNG states) the run can be resumed (`--resume`). Side by
side in one run, for the settings of the paper's experiments with a full replay: ms per
save (atomic writes, fsync, SHA-256 included), the bytes written, and ms to load and
restore the trainer state.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

import mocdqn
from mocdqn.core.support import Support
from mocdqn.envs.task import make_task
from mocdqn.experiments.paper import DST_DEADLINE_FAMILY, DST_FAMILY_CONFIG, DST_FAMILY_SUPPORT, TABLE1_UTILITIES
from mocdqn.io.checkpoint import load_trainer_state, load_with_target, save
from mocdqn.learn.trainer import Trainer, new_agent
from mocdqn.utilities import expand_family

SETTINGS = [
    ("Fruit-Tree 3 obj, product (M=1)", dict(name="fruit-tree", objectives="0,1,2"), ["product"], None, {}),
    ("Fruit-Tree 2 obj, Table 1 u1..u5 (M=5)", dict(name="fruit-tree", objectives="0,1"), list(TABLE1_UTILITIES), None, {}),
    ("DST family, deadlines 15..19 (M=5)", dict(name="deep-sea-treasure"),
     [u.spec for u in expand_family(DST_DEADLINE_FAMILY, n_objectives=2)], DST_FAMILY_SUPPORT, DST_FAMILY_CONFIG),
]


def fill(trainer: Trainer) -> None:
    """A full replay of random rows (what a long run holds), without running the environment."""
    rb, rng = trainer.replay, np.random.default_rng(0)
    n = rb.capacity
    rb.obs[:] = rng.random(rb.obs.shape)
    rb.next_obs[:] = rng.random(rb.next_obs.shape)
    rb.accrued[:] = rng.random(rb.accrued.shape)
    rb.rewards[:] = rng.random(rb.rewards.shape)
    rb.t[:] = rng.integers(0, 20, n)
    rb.actions[:] = rng.integers(0, 2, n)
    rb.size, rb.position = n, 0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    torch.set_num_threads(1)
    print(f"best of {args.repeats} saves; replay full (100,000 rows)")
    print(f"{'setting':<40} {'agent only':>16} {'with trainer state':>22} {'restore':>9}")
    for name, task_kw, utilities, support_kw, overrides in SETTINGS:
        task = make_task(**task_kw)
        cfg = mocdqn.default_config(task.name, **overrides)
        trainer = Trainer(new_agent(task, utilities, cfg, Support(**support_kw) if support_kw else None, seed=0), seed=0)
        trainer.total_steps = 10
        for step in range(1, 3):
            trainer.env_step(step)
        trainer.update(trainer.replay.sample(cfg.batch_size, trainer.rng))  # Adam moments exist
        fill(trainer)
        cells = []
        with tempfile.TemporaryDirectory() as tmp:
            for with_state in (False, True):
                d = Path(tmp) / ("state" if with_state else "plain")
                best = float("inf")
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    save(trainer.agent, d, target=trainer.target,
                         trainer_state=trainer.state() if with_state else None)
                    best = min(best, time.perf_counter() - t0)
                size = sum(f.stat().st_size for f in d.iterdir() if f.suffix == ".safetensors" or f.name == "config.json")
                cells.append(f"{best * 1e3:7.0f} ms {size / 2**20:5.1f} MiB")
            t0 = time.perf_counter()
            agent, target = load_with_target(d)
            fresh = Trainer(agent, seed=0)
            fresh.load_state(*load_trainer_state(d), step=agent.steps)
            restore = time.perf_counter() - t0
        print(f"{name:<40} {cells[0]:>16} {cells[1]:>22} {restore * 1e3:6.0f} ms")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
