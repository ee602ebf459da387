"""The dashboard's policy map: one POST /api/agents/{id}/policy against the straightforward
alternative, one POST /distribution per listed state (what a page would do without the endpoint).

    python benchmarks/policy_map.py [--repeats 3] [--agents-dir agents]

Both go through the whole HTTP stack (FastAPI TestClient, one torch thread) on the shipped agents
(agents/dst-deadlines with an edited deadline; agents/fruit-tree-3-product under its own product),
each repeat with a utility no earlier request used (the DST deadline, or an expression's weight,
shifted by a hair), so every oracle solve and greedy walk is cold. The answers are checked to agree
state by state (greedy action; the critic's total variation on it against /distribution's truth).
Per repeat: wall-clock of each, and the response size.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _app import agents_argument, app_client  # noqa: E402

CASES = [
    # agent, utility for repeat r
    ("dst-deadlines", lambda r: f"dst-debt:debt=20,deadline={17.5 + 1e-6 * (r + 1)}"),
    ("fruit-tree-3-product", lambda r: f"expr:r0 * r1 * r2 + c * r0; c={1e-6 * (r + 1)}"),
]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    agents_argument(p)
    args = p.parse_args()
    print(f"{'agent':<22}{'states':>7} | {'/policy (s)':>11} {'per-state /distribution (s)':>28} {'speed-up':>9} |"
          f" {'/policy KiB':>12} {'distributions KiB':>18}")
    with app_client(args.agents_dir) as client:
        for agent, make in CASES:
            listing = client.get(f"/api/agents/{agent}/states").json()
            rows = [s for s in listing["states"] if not s["terminal"]]
            t_map, t_each, kb_map, kb_each = [], [], [], []
            for r in range(args.repeats):
                utility = make(r)
                start = time.perf_counter()
                resp = client.post(f"/api/agents/{agent}/policy", json={"utility": utility})
                t_map.append(time.perf_counter() - start)
                assert resp.status_code == 200, resp.text
                kb_map.append(len(resp.content) / 1024)
                policy = resp.json()
                utility = make(r + 1000)      # the alternative gets cold caches too
                start = time.perf_counter()
                answers = [client.post(f"/api/agents/{agent}/distribution", json={
                    "state": s["state"], "accrued": s["accrued"], "t": s["t"], "utility": utility}) for s in rows]
                t_each.append(time.perf_counter() - start)
                kb_each.append(sum(len(a.content) for a in answers) / 1024)
                for row, answer in zip(policy["states"], answers):
                    one = answer.json()
                    assert row["greedy_action"] == one["greedy_action"], (agent, row["id"])
                    assert abs(row["critic_tv"] - one["truth"]["actions"][row["greedy_action"]]["tv"]) < 1e-5, (agent, row["id"])
            tm, te = statistics.median(t_map), statistics.median(t_each)
            print(f"{agent:<22}{len(rows):>7} | {tm:>11.3f} {te:>28.3f} {te / tm:>8.1f}x |"
                  f" {statistics.median(kb_map):>12.1f} {statistics.median(kb_each):>18.1f}")
    print("(medians over repeats; every state checked against its /distribution answer)")


if __name__ == "__main__":
    main()
