"""MO-CDQN on Deep-Sea-Treasure (default map) with the debt/deadline utility.

    python benchmarks/deep_sea_treasure.py [--seeds 5] [--steps 100000] [--jobs 2] [--utility SPEC]

Default utility: debt 20, deadline 19, late fee 1, penalty -100, whose exact optimum is
3.7 (treasure 23.7 reached in 19 steps). Prints per seed the final greedy ESR, the
treasure and time of the greedy path, the first evaluation step at which the greedy ESR
equalled the optimum, wall-clock and steps per second. Target (issue #2): greedy ESR
equal to the optimum within 100,000 steps for at least 4 of 5 seeds.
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
    p.add_argument("--utility", default="dst-debt:debt=20,deadline=19,fee=1,penalty=-100")
    p.add_argument("--map", default="default")
    args = p.parse_args()
    jobs = seed_jobs(args, "deep-sea-treasure", {"map": args.map}, [args.utility])
    results = run_seeds(jobs, args.jobs)
    opt = results[0]["evaluations"][0]["optimum"]
    print(f"Deep-Sea-Treasure ({args.map} map), utility {args.utility}, {args.steps} steps, exact optimum {opt:.4f}")
    print(f"{'seed':>4} {'greedy ESR':>10} {'treasure':>8} {'time':>5} {'optimal':>7} {'reached at':>10} {'wall s':>7} {'steps/s':>7}")
    hits = 0
    for r in results:
        ev = r["evaluations"][0]
        treasure, time_ = ev["greedy"]["mean_return"]
        ok = abs(ev["greedy"]["esr"] - opt) < 1e-4
        hits += ok
        hit = r["first_step_at_099"]
        print(f"{r['seed']:>4} {ev['greedy']['esr']:>10.4f} {treasure:>8.1f} {-time_:>5.0f} {('yes' if ok else 'no'):>7} "
              f"{(str(hit) if hit is not None else 'never'):>10} {r['wall_s']:>7.0f} {r['steps_per_s']:>7.0f}")
    print(f"optimal in {hits}/{len(results)} seeds (target >= 4/5); median steps/s "
          f"{median([r['steps_per_s'] for r in results]):.0f} ({args.jobs} processes, 1 torch thread each)")


if __name__ == "__main__":
    main()
