"""Distributed MO-CDQN on Deep-Sea-Treasure: one learner per deadline, one stream of experience.

    python benchmarks/dst_family.py [--seeds 5] [--steps 200000] [--jobs 2] [--out DIR]
                                    [--family "dst-debt:debt=20,deadline=15..19"] [--set KEY=VALUE]
    python benchmarks/dst_family.py --report DIR [DIR ...]

Default map, debt 20, deadlines 15..19 (late fee 1, penalty -100), with the family's
support and hyper-parameters (``mocdqn.experiments.DST_FAMILY_SUPPORT`` and
``DST_FAMILY_CONFIG``). For every seed and learner: the treasure and time reached by the
learner's greedy path, and whether that is the treasure the exact oracle says is optimal
for its deadline. Target (issue #3): every learner on its optimal treasure within 200,000
shared steps for at least 4 of 5 seeds.

``--report`` judges finished ``mocdqn train --family ...`` output directories the same
way (greedy paths of the final checkpoint), and from their ``eval.csv`` the first
evaluation at which every learner was optimal and the evaluation from which they all
stayed optimal.
"""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _runs import common_arguments, learner_paths, parse_overrides, run_seeds, seed_jobs  # noqa: E402
from mocdqn.experiments.paper import DST_DEADLINE_FAMILY, DST_FAMILY_CONFIG, DST_FAMILY_SUPPORT  # noqa: E402
from mocdqn.utilities import expand_family  # noqa: E402


def checkpoint_paths(directory: str) -> dict:
    """Greedy path of every learner of a trained family checkpoint, against the oracle."""
    import mocdqn

    agent = mocdqn.load(directory)
    return {"seed": agent.seed, "steps": agent.steps, "paths": learner_paths(agent),
            **eval_history(Path(directory) / "eval.csv")}


def eval_history(csv_path: Path) -> dict:
    """From eval.csv: first step with every learner at its optimum, and the step from which they stayed there."""
    by_step: dict[int, list[float]] = {}
    if csv_path.is_file():
        with open(csv_path, newline="") as f:
            for row in csv.DictReader(f):
                by_step.setdefault(int(row["step"]), []).append(float(row["fraction_greedy"]))
    all_ok = [(s, min(fr) >= 0.999) for s, fr in sorted(by_step.items())]
    first = next((s for s, ok in all_ok if ok), None)
    stayed = None
    for s, ok in reversed(all_ok):
        if not ok:
            break
        stayed = s
    return {"first_all_optimal": first, "all_optimal_since": stayed, "evaluations_all_optimal":
            f"{sum(ok for _, ok in all_ok)}/{len(all_ok)}"}


def print_results(results: list[dict], header: str) -> None:
    print(header)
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
        extra = ""
        if "wall_s" in r:
            extra += f"  first all>=0.99 at {r['first_step_at_099']}  {r['wall_s']:.0f} s, {r['steps_per_s']:.0f} steps/s"
        if "first_all_optimal" in r:
            extra += (f"  all optimal first at {r['first_all_optimal']}, since {r['all_optimal_since']}"
                      f" ({r['evaluations_all_optimal']} evaluations)")
        print(f"  seed {r['seed']}: " + "  ".join(f"{c:>9}" for c in cells)
              + f"  {'all optimal' if all_ok else 'NOT all optimal'}{extra}")
    print("(treasure/time reached by each learner's greedy path; ! = not the oracle's treasure)")
    print(f"seeds with every learner on its optimal treasure: {good_seeds}/{len(results)} (target >= 4/5)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common_arguments(p)
    p.set_defaults(steps=200_000)
    p.add_argument("--family", default=DST_DEADLINE_FAMILY)
    p.add_argument("--map", default="default")
    p.add_argument("--report", nargs="+", metavar="DIR", help="judge finished `mocdqn train --family` directories instead")
    args = p.parse_args()
    if args.report:
        results = [checkpoint_paths(d) for d in args.report]
        print_results(results, f"{len(results)} trained checkpoints: " + ", ".join(
            f"{d} (seed {r['seed']}, {r['steps']} steps)" for d, r in zip(args.report, results)))
        return
    utilities = [u.spec for u in expand_family(args.family, n_objectives=2)]
    jobs = seed_jobs(args, "deep-sea-treasure", {"map": args.map}, utilities, paths=True,
                     support=DST_FAMILY_SUPPORT)
    for job in jobs:
        job["config"] = {**DST_FAMILY_CONFIG, **parse_overrides(args.set)}
    results = run_seeds(jobs, args.jobs)
    print_results(results, f"Deep-Sea-Treasure ({args.map} map), family {args.family} ({len(utilities)} learners), "
                           f"{args.steps} shared steps, {len(results)} seeds")


if __name__ == "__main__":
    main()
