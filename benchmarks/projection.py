"""Milliseconds per call: separable projection (`mocdqn.project`) vs a 2^d-corner scatter.

    python benchmarks/projection.py [--repeats 50] [--threads N]

Both run in the same process on the same random inputs (B = 64, rewards in [-2, 2],
discount 0.9, some terminal rows); the max absolute difference between their outputs
is printed as a check that they compute the same thing.

Second table: M learners' targets for one shared batch (Distributed MO-CDQN). The rows'
projection matrices depend only on the transition, so ``project`` takes ``[M, B, K]`` and
builds them once; the straightforward call repeats every row M times (``[M * B, K]``).
"""
from __future__ import annotations

import argparse
import time

import torch

from mocdqn.core.projection import project, project_scatter
from mocdqn.core.support import Support

CASES = [(2, 51, 64), (3, 21, 64), (4, 11, 64)]
#: (name, v_min, v_max, n_atoms, M): the supports of the multi-learner experiments
SHARED_CASES = [("DST family, deadlines 15..19", [19.9, -25.0], [23.7, 0.0], [39, 26], 5),
                ("Fruit-Tree 2 obj, Table 1", [0.0, 0.0], [11.0, 11.0], [12, 12], 5),
                ("Fruit-Tree 2 obj, 10 learners", [0.0, 0.0], [11.0, 11.0], [12, 12], 10)]


def time_ms(fn, repeats: int) -> float:
    for _ in range(3):
        fn()
    best = float("inf")
    for _ in range(3):  # best of three rounds: robust to a busy machine
        start = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - start) / repeats * 1e3)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    gen = torch.Generator().manual_seed(0)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(f"{'d':>2} {'n':>3} {'K':>6} {'B':>3} | {'project ms':>10} {'scatter ms':>10} {'speed-up':>8} | max |diff|  max |mass-1|")
    for d, n, B in CASES:
        support = Support(v_min=[0.0] * d, v_max=[10.0] * d, n_atoms=[n] * d)
        probs = torch.rand(B, support.n_total, generator=gen).softmax(-1)
        rewards = torch.rand(B, d, generator=gen) * 4 - 2
        discounts = torch.full((B, d), 0.9)
        discounts[: B // 8] = 0.0
        a = project(probs, rewards, discounts, support)
        b = project_scatter(probs, rewards, discounts, support)
        t_proj = time_ms(lambda: project(probs, rewards, discounts, support), args.repeats)
        t_scat = time_ms(lambda: project_scatter(probs, rewards, discounts, support), max(3, args.repeats // 10))
        diff = (a - b).abs().max().item()
        mass = (a.sum(1) - 1).abs().max().item()
        print(f"{d:>2} {n:>3} {support.n_total:>6} {B:>3} | {t_proj:>10.3f} {t_scat:>10.2f} {t_scat / t_proj:>7.0f}x | "
              f"{diff:.1e}    {mass:.1e}")
    B = 64
    print()
    print(f"{'M learners, one batch (B = 64, float32)':<32} {'K':>5} {'M':>3} | {'rows repeated':>13} {'shared':>7} "
          f"{'speed-up':>8} | max |diff|")
    for name, lo, hi, n_atoms, M in SHARED_CASES:
        support = Support(v_min=lo, v_max=hi, n_atoms=n_atoms)
        probs = torch.rand(M, B, support.n_total, generator=gen).softmax(-1)
        span = torch.tensor(hi) - torch.tensor(lo)
        rewards = (torch.rand(B, len(lo), generator=gen) - 0.5) * span / 4
        discounts = torch.ones(B, len(lo))
        discounts[: B // 8] = 0.0
        flat, rep_r, rep_d = probs.reshape(M * B, -1), rewards.repeat(M, 1), discounts.repeat(M, 1)
        a = project(flat, rep_r, rep_d, support).reshape(M, B, -1)
        b = project(probs, rewards, discounts, support)
        t_rep = time_ms(lambda: project(flat, rep_r, rep_d, support), args.repeats)
        t_shared = time_ms(lambda: project(probs, rewards, discounts, support), args.repeats)
        print(f"{name:<32} {support.n_total:>5} {M:>3} | {t_rep:>10.3f} ms {t_shared:>7.3f} {t_rep / t_shared:>7.2f}x | "
              f"{(a - b).abs().max().item():.1e}")


if __name__ == "__main__":
    main()
