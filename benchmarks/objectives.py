"""Cost per gradient step and memory per agent against the number of objectives: the categorical grid
against the particle representation, side by side in one run.

    python benchmarks/objectives.py [--objectives 2,3,4,5,6] [--updates 100] [--particles 64] [--threads 1]

Fruit-Tree (depth 7) with its first d of six objectives, utility ``product``, one learner, batch 64, the
environment's tuned network (two hidden layers of 256): the grid has 11 atoms per objective (11^d joint
atoms, refused above the support's 200,000), the particles ``--particles`` points per action. Each
(d, representation) runs in a process of its own: 2,000 environment steps fill the replay, then
``--updates`` gradient steps (targets, loss, backward, Adam; targets computed in the same thread, not
overlapped) are timed after 5 untimed ones. Printed per row: ms per update, the agent's parameters
(MiB: network, target network and Adam's two moments, float32), and the process's peak resident memory
above what it held after building the trainer (MiB, the update's working tensors).
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

CHILD = "--child"


def child(d: int, representation: str, n_particles: int, updates: int, threads: int, n_atoms: int) -> dict:
    import torch

    torch.set_num_threads(threads)
    import mocdqn
    from mocdqn.core import Support
    from mocdqn.core.support import MAX_ATOMS
    from mocdqn.learn.particles import support_box
    from mocdqn.learn.trainer import Trainer, new_agent

    task = mocdqn.make_task("fruit-tree", objectives=",".join(str(j) for j in range(d)))
    base = {**task.default_support(), "n_atoms": [n_atoms] * d}
    if representation == "categorical" and n_atoms ** d > MAX_ATOMS:
        return {"d": d, "representation": representation, "refused": f"{n_atoms}^{d} = {n_atoms ** d:,} atoms > {MAX_ATOMS:,}"}
    cfg = mocdqn.default_config(task.name, representation=representation, n_particles=n_particles,
                                overlap_targets=False)
    support = Support(**(support_box(base) if representation == "particles" else base))
    trainer = Trainer(new_agent(task, ["product"], cfg, support, seed=0), seed=0)
    trainer.total_steps = 10**6
    for step in range(1, 2001, trainer.n_envs):
        trainer.env_step(step)
    batches = [trainer.replay.sample(cfg.batch_size, trainer.rng) for _ in range(updates + 5)]
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    for b in batches[:5]:
        trainer.update(b)
    t0 = time.perf_counter()
    for b in batches[5:]:
        trainer.update(b)
    ms = (time.perf_counter() - t0) / updates * 1e3
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    n_params = sum(p.numel() for p in trainer.agent.network.parameters())
    return {"d": d, "representation": representation, "ms": ms, "params": n_params,
            "state_mib": 4 * n_params * 4 / 2**20, "working_mib": max(0.0, peak - before),
            "outputs": trainer.agent.network.n_atoms * task.n_actions, "version": mocdqn.__version__}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--objectives", default="2,3,4,5,6")
    p.add_argument("--updates", type=int, default=100, help="timed updates per row (categorical d >= 5: a fifth)")
    p.add_argument("--particles", type=int, default=64)
    p.add_argument("--atoms", type=int, default=11, help="categorical atoms per objective")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    rows = []
    for d in [int(x) for x in args.objectives.split(",")]:
        for rep in ("categorical", "particles"):
            n = max(5, args.updates // 5) if rep == "categorical" and d >= 5 else args.updates
            cmd = [sys.executable, __file__, CHILD, json.dumps([d, rep, args.particles, n, args.threads, args.atoms])]
            out = subprocess.run(cmd, capture_output=True, text=True)
            if out.returncode != 0:
                raise SystemExit(f"d={d} {rep}: {out.stderr[-2000:]}")
            row = json.loads(out.stdout.strip().splitlines()[-1])
            rows.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
    print(f"\nFruit-Tree, product, batch 64, {args.threads} torch thread(s); categorical {args.atoms} atoms per objective, "
          f"particles {args.particles} per action; mocdqn {rows[0].get('version', '?') if rows else '?'}")
    print("| objectives | categorical ms/update | categorical outputs | categorical MiB (state + working) | "
          "particles ms/update | particles outputs | particles MiB (state + working) |")
    print("|---|---|---|---|---|---|---|")
    by = {(r["d"], r["representation"]): r for r in rows}
    for d in sorted({r["d"] for r in rows}):
        cells = []
        for rep in ("categorical", "particles"):
            r = by[(d, rep)]
            if "refused" in r:
                cells += [f"refused ({r['refused']})", "", ""]
            else:
                cells += [f"{r['ms']:.2f}", f"{r['outputs']:,}", f"{r['state_mib']:.1f} + {r['working_mib']:.1f}"]
        print(f"| {d} | " + " | ".join(cells) + " |")
    ds = sorted(d for (d, rep) in by if rep == "particles")
    if len(ds) >= 2:
        lo, hi = by[(ds[0], "particles")], by[(ds[-1], "particles")]
        print(f"\nparticles: {ds[-1]} objectives cost {hi['ms'] / lo['ms']:.2f}x the time per update of {ds[0]} "
              f"(target <= 3x), {(hi['state_mib'] + hi['working_mib']) / (lo['state_mib'] + lo['working_mib']):.2f}x the memory")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == CHILD:
        print(json.dumps(child(*json.loads(sys.argv[2]))))
    else:
        main()
