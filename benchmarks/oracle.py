"""Seconds for the exact ESR oracle on every Deep-Sea-Treasure map and Fruit-Tree: a fresh task (which
includes stepping the real environment to build the model) against the oracle's shared expansion.

    python benchmarks/oracle.py

The oracle expands the (state, accrued, t) tree once per task and then solves any utility on it with a
backward pass (`mocdqn.exact.oracle`); the straightforward alternative expands the tree again for every
utility, as a fresh task and oracle per query do. The first column is that fresh solve, the second a
second utility on the same task (the expansion reused), the third the same utility again.
(tests/exact/test_oracle.py checks the answers; their cost is measured here.)
"""
from __future__ import annotations

import time

import torch

from mocdqn.envs import make_task
from mocdqn.exact.oracle import Oracle, exact_optimum
from mocdqn.utilities import utility

CASES = [("deep-sea-treasure", {"map": m}, ["dst-debt:debt=20,deadline=19", "dst-debt:debt=10,deadline=12"])
         for m in ("default", "concave", "mirrored", "mocac")]
CASES += [("fruit-tree", {"objectives": (0, 1, 2)}, ["product", "min"]),
          ("fruit-tree", {"objectives": (0, 1)}, ["product", "ideal-distance:w=0.5,0.5,ideal=10,10"])]


def seconds(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main() -> None:
    torch.set_num_threads(1)
    print(f"{'task':<40} {'fresh (s)':>10} {'other utility, shared expansion (s)':>36} {'same again (s)':>15}")
    for name, kwargs, specs in CASES:
        task = make_task(name, **kwargs)
        u, v = (utility(s, n_objectives=task.n_objectives) for s in specs)
        fresh, opt = seconds(lambda: exact_optimum(task, u))
        other, _ = seconds(lambda: exact_optimum(task, v))
        oracle = Oracle(task, u)
        oracle.optimum(None, None, 0)
        again, _ = seconds(lambda: oracle.optimum(None, None, 0))
        label = f"{name} {kwargs}"
        print(f"{label:<40} {fresh:>10.3f} {other:>36.3f} {again:>15.4f}   optimum {opt.value:.4f}")


if __name__ == "__main__":
    main()
