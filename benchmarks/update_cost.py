"""Cost of one MO-CDQN gradient step: output layer for the taken actions only vs the full layer.

    python benchmarks/update_cost.py [--updates 200] [--threads 1]

The loss of a step needs only the logits of each sample's taken action, ``[M, B, K]``,
but the straightforward way computes the whole output layer ``[M, B, A, K]`` and gathers
(every action's K logits forward, and their gradients backward). The trainer runs the
output layer for the taken actions alone (``DistributionNetwork.forward_actions``) where
this shows it pays: several learners and more than two actions (``Trainer.taken_action_logits``).
Side by side in one run, on the same batches, for the settings of the paper's
experiments: ms per update (target network, bootstrap action, projection, loss,
backward and Adam included), and the largest difference of the resulting parameters.
"""
from __future__ import annotations

import argparse
import copy
import time

import torch

import mocdqn
from mocdqn.core.support import Support
from mocdqn.envs.task import make_task
from mocdqn.experiments.paper import DST_DEADLINE_FAMILY, DST_FAMILY_CONFIG, DST_FAMILY_SUPPORT, TABLE1_UTILITIES
from mocdqn.learn.trainer import Trainer, new_agent
from mocdqn.utilities import expand_family

SETTINGS = [
    # name, task kwargs, utilities, support (None: task default), config overrides
    ("Fruit-Tree 2 obj, product (M=1)", dict(name="fruit-tree", objectives="0,1"), ["product"], None, {}),
    ("Fruit-Tree 2 obj, Table 1 u1..u5 (M=5)", dict(name="fruit-tree", objectives="0,1"), list(TABLE1_UTILITIES), None, {}),
    ("Fruit-Tree 3 obj, product (M=1)", dict(name="fruit-tree", objectives="0,1,2"), ["product"], None, {}),
    ("DST, debt 20 / deadline 19 (M=1)", dict(name="deep-sea-treasure"), ["dst-debt:debt=20,deadline=19"], None, {}),
    ("DST family, deadlines 15..19 (M=5)", dict(name="deep-sea-treasure"),
     [u.spec for u in expand_family(DST_DEADLINE_FAMILY, n_objectives=2)],
     DST_FAMILY_SUPPORT, DST_FAMILY_CONFIG),
]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--updates", type=int, default=200)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    print(f"ms per gradient step (batch 64, {args.updates} updates, {args.threads} torch thread(s)); "
          f"max |param difference| after all updates")
    print(f"{'setting':<40} {'A x K':>9} {'full layer':>11} {'taken only':>11} {'speed-up':>9} {'max |diff|':>11}")
    for name, task_kw, utilities, support_kw, overrides in SETTINGS:
        task = make_task(**task_kw)
        cfg = mocdqn.default_config(task.name, **overrides)
        support = Support(**support_kw) if support_kw else None
        trainer = Trainer(new_agent(task, utilities, cfg, support, seed=0), seed=0)
        used = "taken" if trainer.taken_action_logits else "full"
        trainer.total_steps = 10**6
        for step in range(1, 3001):
            trainer.env_step(step)
        batches = [trainer.replay.sample(cfg.batch_size, trainer.rng, cfg.relabel_fraction)
                   for _ in range(args.updates + 10)]
        start_state = copy.deepcopy((trainer.agent.network.state_dict(), trainer.target.state_dict(),
                                     trainer.optimizer.state_dict()))
        times, params = {}, {}
        for mode in ("full", "taken"):
            net = trainer.agent.network
            net.load_state_dict(start_state[0])
            trainer.target.load_state_dict(start_state[1])
            trainer.optimizer.load_state_dict(start_state[2])
            trainer.taken_action_logits = mode == "taken"
            for b in batches[:10]:
                trainer.update(b)
            t0 = time.perf_counter()
            for b in batches[10:]:
                trainer.update(b)
            times[mode] = (time.perf_counter() - t0) / args.updates * 1e3
            params[mode] = [q.detach().clone() for q in net.parameters()]
        diff = max(float((a - b).abs().max()) for a, b in zip(params["full"], params["taken"]))
        A, K = task.n_actions, trainer.agent.support.n_total
        print(f"{name:<40} {f'{A} x {K}':>9} {times['full']:>11.2f} {times['taken']:>11.2f} "
              f"{times['full'] / times['taken']:>8.2f}x {diff:>11.2e}  (trainer uses: {used})")


if __name__ == "__main__":
    main()
