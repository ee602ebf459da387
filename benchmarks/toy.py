"""MO-CDQN on the paper's toy MO-MDP under its protocol (1,250 two-step episodes), product utility.

    python benchmarks/toy.py [--seeds 10] [--jobs 2]

Prints, per seed, the greedy first action (a0 is ESR-optimal: 15 > 11), the total variation between
each action's learned distribution at s0 and the exact one projected on the same grid, and the greedy
ESR against the oracle's 15. The target (issue #2): at least 9 of 10 seeds with greedy a0 and both
total variations <= 0.05. tests/test_learning.py runs 5 of these seeds and asks 4 of them.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.test_learning import _toy_run  # noqa: E402 - the same run the test makes


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--jobs", type=int, default=2)
    args = p.parse_args()
    with mp.get_context("spawn").Pool(args.jobs) as pool:
        results = pool.map(_toy_run, range(args.seeds), chunksize=1)
    print(f"{'seed':>4} {'greedy':>6} {'TV a0':>7} {'TV a1':>7} {'greedy ESR':>10}")
    for r in results:
        print(f"{r['seed']:>4} {'a' + str(r['greedy']):>6} {r['tv'][0]:>7.4f} {r['tv'][1]:>7.4f} {r['esr']:>10.4f}")
    good = sum(r["greedy"] == 0 and max(r["tv"]) <= 0.05 for r in results)
    print(f"{good} of {len(results)} seeds greedy a0 with both TV <= 0.05 (target: 9 of 10); exact optimum 15")


if __name__ == "__main__":
    main()
