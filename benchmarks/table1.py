"""Distributed MO-CDQN in the paper's Table-1 setting: one shared run serves five utilities.

    python benchmarks/table1.py [--seeds 5] [--steps 200000] [--jobs 2] [--out DIR]

Fruit-Tree depth 7, first two objectives, gamma 0.99, the five utilities of Table 1
(mocdqn.experiments.TABLE1_UTILITIES: u1 max, u2 min, u3 product, u4 = ggi with w =
(0.7, 0.3) on the returns sorted ascending, u5 = ideal-distance with w = (0.5, 0.5) and
ideal point (10, 10)), one Distributed MO-CDQN agent with five learners, at most 500,000
shared environment steps. Prints per seed and learner the greedy ESR as a fraction of the
exact optimum of that learner's utility, the median over seeds, and the first evaluation at
which every learner reached 0.99. Target (issue #3): every learner's median >= 0.99.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _runs import common_arguments, median, run_seeds, seed_jobs  # noqa: E402
from mocdqn.experiments.paper import TABLE1_UTILITIES  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common_arguments(p)
    p.set_defaults(steps=200_000)
    args = p.parse_args()
    if args.steps > 500_000:
        p.error("--steps: the Table-1 budget is at most 500000 shared steps")
    jobs = seed_jobs(args, "fruit-tree", {"objectives": [0, 1], "gamma": 0.99}, list(TABLE1_UTILITIES))
    results = run_seeds(jobs, args.jobs)
    names = [f"u{i + 1}" for i in range(len(TABLE1_UTILITIES))]
    optima = [e["optimum"] for e in results[0]["evaluations"]]
    print(f"Fruit-Tree depth 7, objectives 0,1, gamma 0.99, Distributed MO-CDQN, {args.steps} shared steps, "
          f"{len(results)} seeds")
    for n, u, o in zip(names, TABLE1_UTILITIES, optima):
        print(f"  {n} = {u:<40} exact optimum {o:.4f}")
    print(f"{'seed':>4} " + " ".join(f"{n:>7}" for n in names) + f" {'all>=0.99 at':>12} {'wall s':>7} {'steps/s':>7}")
    for r in results:
        fr = [e["fraction_greedy"] for e in r["evaluations"]]
        hit = r["first_step_at_099"]
        print(f"{r['seed']:>4} " + " ".join(f"{f:>7.4f}" for f in fr)
              + f" {(str(hit) if hit is not None else 'never'):>12} {r['wall_s']:>7.0f} {r['steps_per_s']:>7.0f}")
    med = [median([r["evaluations"][m]["fraction_greedy"] for r in results]) for m in range(len(names))]
    esr = [median([r["evaluations"][m]["greedy"]["esr"] for r in results]) for m in range(len(names))]
    print(f"{'med':>4} " + " ".join(f"{f:>7.4f}" for f in med))
    print(f"{'ESR':>4} " + " ".join(f"{x:>7.3f}" for x in esr) + "  (median greedy ESR)")
    ok = all(f >= 0.99 for f in med)
    print(f"every learner's median >= 0.99 of its exact optimum: {'yes' if ok else 'NO'} (target: yes)")


if __name__ == "__main__":
    main()
