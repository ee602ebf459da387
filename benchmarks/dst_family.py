"""Distributed MO-CDQN on Deep-Sea-Treasure: one learner per deadline, one stream of experience.

    python benchmarks/dst_family.py [--seeds 5] [--steps 200000] [--jobs 2] [--out DIR]
                                    [--family "dst-debt:debt=20,deadline=15..19"]

Default map, debt 20, deadlines 15..19 (late fee 1, penalty -100). For every seed and
learner: the treasure and time reached by the learner's greedy path, and whether that is
the treasure the exact oracle says is optimal for its deadline. Target (issue #3): every
learner on its optimal treasure within 200,000 shared steps for at least 4 of 5 seeds.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _runs import common_arguments, run_seeds, seed_jobs  # noqa: E402

from mocdqn.utilities import expand_family  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common_arguments(p)
    p.set_defaults(steps=200_000)
    p.add_argument("--family", default="dst-debt:debt=20,deadline=15..19")
    p.add_argument("--map", default="default")
    args = p.parse_args()
    utilities = [u.spec for u in expand_family(args.family, n_objectives=2)]
    jobs = seed_jobs(args, "deep-sea-treasure", {"map": args.map}, utilities, paths=True)
    results = run_seeds(jobs, args.jobs)
    print(f"Deep-Sea-Treasure ({args.map} map), family {args.family} ({len(utilities)} learners), "
          f"{args.steps} shared steps, {len(results)} seeds")
    for path in results[0]["paths"]:
        tr, tm = path["optimal_return"]
        print(f"  learner {path['learner']}: {path['utility']:<45} optimum {path['optimum']:.4f}: treasure {tr:.1f} in {-tm:.0f} steps")
    good_seeds = 0
    for r in results:
        cells, all_ok = [], True
        for path in r["paths"]:
            ok = abs(path["reached"][0] - path["optimal_return"][0]) < 1e-3
            all_ok &= ok
            cells.append(f"{path['reached'][0]:.1f}/{-path['reached'][1]:.0f}{'' if ok else '!'}")
        good_seeds += all_ok
        print(f"  seed {r['seed']}: " + "  ".join(f"{c:>9}" for c in cells)
              + f"  {'all optimal' if all_ok else 'NOT all optimal'}  first all>=0.99 at {r['first_step_at_099']}"
              f"  {r['wall_s']:.0f} s, {r['steps_per_s']:.0f} steps/s")
    print(f"(treasure/time reached by each learner's greedy path; ! = not the oracle's treasure)")
    print(f"seeds with every learner on its optimal treasure: {good_seeds}/{len(results)} (target >= 4/5)")


if __name__ == "__main__":
    main()
