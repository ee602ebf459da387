"""MO-CDQN on Fruit-Tree (depth 7, first three objectives, product utility, gamma 0.99).

    python benchmarks/fruit_tree.py [--seeds 5] [--steps 100000] [--jobs 2]

Prints, per seed, the final greedy ESR, its fraction of the exact optimum (enumeration
of all 128 leaves with the accumulated-return-aware oracle), the first evaluation step at
which the fraction reached 0.99, wall-clock and environment steps per second; then the
median over seeds. The target (issue #2): median fraction >= 0.99 within 100,000 steps.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _runs import common_arguments, median, run_seeds, seed_jobs  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common_arguments(p)
    p.add_argument("--utility", default="product")
    p.add_argument("--objectives", default="0,1,2")
    args = p.parse_args()
    jobs = seed_jobs(args, "fruit-tree", {"objectives": args.objectives}, [args.utility])
    results = run_seeds(jobs, args.jobs)
    opt = results[0]["evaluations"][0]["optimum"]
    print(f"Fruit-Tree depth 7, objectives {args.objectives}, utility {args.utility}, {args.steps} steps, exact optimum {opt:.4f}")
    print(f"{'seed':>4} {'greedy ESR':>10} {'fraction':>8} {'softmax ESR':>11} {'reached 0.99 at':>15} {'wall s':>7} {'steps/s':>7}")
    for r in results:
        ev = r["evaluations"][0]
        hit = r["first_step_at_099"]
        print(f"{r['seed']:>4} {ev['greedy']['esr']:>10.4f} {ev['fraction_greedy']:>8.4f} {ev['softmax']['esr']:>11.4f} "
              f"{(str(hit) if hit is not None else 'never'):>15} {r['wall_s']:>7.0f} {r['steps_per_s']:>7.0f}")
    fr = [r["evaluations"][0]["fraction_greedy"] for r in results]
    print(f"median fraction of optimum: {median(fr):.4f} (target >= 0.99); "
          f"median steps/s {median([r['steps_per_s'] for r in results]):.0f} ({args.jobs} processes, 1 torch thread each)")


if __name__ == "__main__":
    main()
