"""The dashboard's parameter sweep: one POST /api/agents/{id}/sweep against the straightforward
alternative, one POST /distribution per value (what a page would do without the sweep endpoint).

    python benchmarks/sweep.py [--values 21] [--repeats 3] [--agents-dir agents]

Both go through the whole HTTP stack (FastAPI TestClient, one torch thread) on the shipped
agents (agents/dst-deadlines: deadline 12..22 at the start; agents/fruit-tree-2-table1: the GGI
weight w0 0.5..0.95), each repeat with values no earlier request used, so every oracle solve
and greedy rollout is cold. The answers are checked to agree point by point (greedy action,
rollout utility, optimum). Per repeat: wall-clock of each, and the response size.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _app import agents_argument, app_client  # noqa: E402

CASES = [
    # agent, base utility, param, lo, hi, make the utility for a value
    ("dst-deadlines", "dst-debt:debt=20,deadline=19", "deadline", 12.0, 22.0,
     lambda v: {"name": "dst-debt", "params": {"debt": 20, "deadline": v}}),
    ("fruit-tree-2-table1", "expr:w0 * min(r0, r1) + (1 - w0) * max(r0, r1); w0=0.7", "w0", 0.5, 0.95,
     lambda v: f"expr:w0 * min(r0, r1) + (1 - w0) * max(r0, r1); w0={v}"),
]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--values", type=int, default=21)
    p.add_argument("--repeats", type=int, default=3)
    agents_argument(p)
    args = p.parse_args()
    print(f"{'agent':<22}{'param':>7}{'values':>7} | {'sweep (s)':>10} {'per-value /distribution (s)':>28} {'speed-up':>9} |"
          f" {'sweep KiB':>10} {'distributions KiB':>18}")
    with app_client(args.agents_dir) as client:
        for agent, base, param, lo, hi, make in CASES:
            t_sweep, t_each, kb_sweep, kb_each = [], [], [], []
            for r in range(args.repeats):
                # fresh values every repeat (shifted by a hair): nothing is cached from before
                values = [round(float(v) + 1e-6 * (r + 1), 9) for v in np.linspace(lo, hi, args.values)]
                start = time.perf_counter()
                resp = client.post(f"/api/agents/{agent}/sweep", json={"state": [0, 0], "utility": base, "param": param,
                                                                          "values": values})
                t_sweep.append(time.perf_counter() - start)
                assert resp.status_code == 200, resp.text
                kb_sweep.append(len(resp.content) / 1024)
                sweep = resp.json()
                values = [v + 1e-7 for v in values]   # the alternative gets cold caches too
                start = time.perf_counter()
                answers = [client.post(f"/api/agents/{agent}/distribution", json={"state": [0, 0], "utility": make(v)})
                           for v in values]
                t_each.append(time.perf_counter() - start)
                kb_each.append(sum(len(a.content) for a in answers) / 1024)
                for point, answer in zip(sweep["points"], answers):
                    one = answer.json()
                    assert point["greedy_action"] == one["greedy_action"], (agent, point["value"])
                    assert abs(point["optimum_value"] - one["optimum"]["value"]) < 1e-6
                    assert abs(point["rollout_utility"] - one["rollout"]["utility"]) < 1e-6
            ts, te = statistics.median(t_sweep), statistics.median(t_each)
            print(f"{agent:<22}{param:>7}{args.values:>7} | {ts:>10.3f} {te:>28.3f} {te / ts:>8.2f}x |"
                  f" {statistics.median(kb_sweep):>10.1f} {statistics.median(kb_each):>18.1f}")
    print("(medians over repeats; every point checked against its /distribution answer)")


if __name__ == "__main__":
    main()
