"""Latency of POST /api/agents/{id}/distribution with an edited utility: cached server vs the uncached oracle path.

    python benchmarks/dashboard.py [--requests 200] [--uncached-requests 20] [--agents-dir agents] [--live]

Agents: agents/dst-deadlines and agents/fruit-tree-3-product when they exist (else freshly
initialised agents of the same architecture and support: latency does not depend on training),
plus a Fruit-Tree agent on a 21^3 = 9,261-atom grid for K ~ 10^4. Requests go through the
whole HTTP stack (FastAPI TestClient, or with --live a uvicorn server on a free
loopback port and an httpx client; one torch thread), cycling over the reachable,
non-terminal states with the (accrued, t) the states endpoint gives them, in a seeded random
order; the utility is one no learner was trained for.

Modes:
  cached     the server as shipped: oracle optima and rollouts memoised (the first visit of a
             state is a miss, later ones hit); p50/p95 over all requests, and over first visits only.
             "1st" is the very first request with the edited utility: it solves the exact oracle
             and walks the greedy rollouts of every listed state in one batch (see
             app.services.decision.prefetch_decisions); it is in the p50/p95 too
  drag       a slider being dragged: every request a new parameter value (DST deadline
             15.00, 15.02, ...; Fruit-Tree GGI weights), at the start state, caches cold for each
             value (a new utility every time: the oracle re-solves, the greedy rollout is re-walked)
  uncached   the straightforward alternative: a fresh exact oracle (and rollout) per request
"""
from __future__ import annotations

import argparse
import contextlib
import random
import statistics
import tempfile
import time
from pathlib import Path

import torch


def percentile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    k = max(0, min(len(xs) - 1, int(round(q / 100 * (len(xs) - 1)))))
    return xs[k]


def ensure_agent(agents_dir: Path, scratch: Path, agent_id: str, env: str, task_kw: dict, utilities, support=None) -> Path:
    import mocdqn
    from mocdqn.learn.trainer import new_agent

    shipped = agents_dir / agent_id
    try:
        mocdqn.load(shipped)
        return shipped
    except mocdqn.CheckpointError:
        pass
    task = mocdqn.make_task(env, **task_kw)
    out = scratch / agent_id
    agent = new_agent(task, [mocdqn.utility(u, n_objectives=task.n_objectives) for u in utilities],
                      mocdqn.default_config(task.name), support=support)
    mocdqn.save(agent, out)
    return out


@contextlib.contextmanager
def http_client(app, live: bool):
    """TestClient (in process) or, live, uvicorn in a thread on a free loopback port plus an httpx client."""
    if not live:
        from fastapi.testclient import TestClient

        with TestClient(app) as c:
            yield c
        return
    import threading

    import httpx
    import uvicorn

    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning"))
    thread = threading.Thread(target=server.run, name="bench-uvicorn", daemon=True)
    thread.start()
    while not (server.started and server.servers):
        time.sleep(0.05)
    port = server.servers[0].sockets[0].getsockname()[1]
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60) as c:
            yield c
    finally:
        server.should_exit = True
        thread.join(10)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--requests", type=int, default=200)
    p.add_argument("--uncached-requests", type=int, default=20, help="the uncached DST oracle takes ~1 s a request")
    p.add_argument("--agents-dir", default=str(Path(__file__).resolve().parents[1] / "agents"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--live", action="store_true", help="a real uvicorn server and HTTP client instead of TestClient")
    args = p.parse_args()
    torch.set_num_threads(1)

    import shutil

    import mocdqn
    from app.main import create_app
    from app.services.caches import OracleCache
    from app.settings import Settings
    from mocdqn.utilities import expand_family

    scratch = Path(tempfile.mkdtemp(prefix="dashboard-bench-"))
    agents_dir = scratch / "agents"
    agents_dir.mkdir()
    cases = [
        ("dst-deadlines", "deep-sea-treasure", {}, [u.to_json() for u in expand_family("dst-debt:debt=20,deadline=15..19", 2)],
         None, {"name": "dst-debt", "params": {"debt": 20, "deadline": 17.5}}),
        ("fruit-tree-3-product", "fruit-tree", {"objectives": [0, 1, 2]}, ["product"], None, "ggi:w=0.6,0.3,0.1"),
        ("fruit-tree-3-9261-atoms", "fruit-tree", {"objectives": [0, 1, 2]}, ["product"],
         mocdqn.Support([0, 0, 0], [10, 10, 10], [21, 21, 21]), "ggi:w=0.6,0.3,0.1"),
    ]
    sources = {}
    for agent_id, env, kw, us, support, _ in cases:
        src = ensure_agent(Path(args.agents_dir), scratch / "made", agent_id, env, kw, us, support)
        sources[agent_id] = "shipped" if src.parent == Path(args.agents_dir) else "initialised"
        shutil.copytree(src, agents_dir / agent_id)

    app = create_app(Settings(agents_dir=agents_dir, checkpoints_dir=scratch / "runs"))
    rows = []
    with http_client(app, args.live) as client:
        svc = app.state.distributions
        drags = {
        "dst-deadlines": lambda i: {"name": "dst-debt", "params": {"debt": 20, "deadline": 15 + 0.02 * i}},
        "fruit-tree-3-product": lambda i: f"ggi:w={0.5 + 0.002 * i:.3f},0.3,{0.2 - 0.0009 * i:.4f}",
        "fruit-tree-3-9261-atoms": lambda i: f"ggi:w={0.5 + 0.002 * i:.3f},0.3,{0.2 - 0.0009 * i:.4f}",
    }
    for agent_id, _, _, _, _, edited in cases:
            info = next(a for a in client.get("/api/agents").json() if a["id"] == agent_id)
            states = [s for s in client.get(f"/api/agents/{agent_id}/states").json()["states"] if not s["terminal"]]
            rng = random.Random(args.seed)
            order = [rng.choice(states) for _ in range(args.requests)]
            bodies = [{"state": s["state"], "accrued": s["accrued"], "t": s["t"], "utility": edited} for s in order]
            url = f"/api/agents/{agent_id}/distribution"
            K = 1
            for n in info["support"]["n_atoms"]:
                K *= n

            def timed(body) -> float:
                t0 = time.perf_counter()
                r = client.post(url, json=body)
                dt = (time.perf_counter() - t0) * 1e3
                assert r.status_code == 200, r.text
                return dt

            svc.oracles = OracleCache()
            svc.rollouts.clear()
            svc.decisions.clear()
            svc.prefetched.clear()
            seen, cached, first = set(), [], []
            for body in bodies:
                dt = timed(body)
                cached.append(dt)
                key = tuple(body["state"])
                if key not in seen:
                    seen.add(key)
                    first.append(dt)
            start = next(s for s in states if s["t"] == 0)
            drag = [timed({"state": start["state"], "accrued": start["accrued"], "t": 0, "utility": drags[agent_id](i)})
                    for i in range(args.requests)]
            uncached = []
            svc.caching = False                      # a fresh exact oracle and rollout per request
            for body in bodies[: args.uncached_requests]:
                uncached.append(timed(body))
            svc.caching = True
            answered = client.post(url, json=bodies[0]).json()["answered_by"]
            rows.append((agent_id, sources[agent_id], K, info["n_actions"], answered, cached, first, drag, uncached))

    import os

    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"POST /api/agents/{{id}}/distribution, edited utility, 1 torch thread, {'live uvicorn' if args.live else 'TestClient'} (ms); "
          f"load average {load} on {os.cpu_count()} cores")
    print(f"{'agent':<26}{'K':>7}{'A':>3}  {'answered_by':<16}{'1st':>7}{'cached p50':>11}{'p95':>8}  "
          f"{'first-visit p50':>16}{'p95':>8}  {'drag p50':>9}{'p95':>8}  {'uncached p50':>13}{'p95':>8}  n")
    for agent_id, source, K, A, answered, cached, first, drag, uncached in rows:
        print(f"{agent_id:<26}{K:>7}{A:>3}  {answered:<16}{cached[0]:>7.0f}"
              f"{statistics.median(cached):>11.1f}{percentile(cached, 95):>8.1f}  "
              f"{statistics.median(first):>16.1f}{percentile(first, 95):>8.1f}  "
              f"{statistics.median(drag):>9.1f}{percentile(drag, 95):>8.1f}  "
              f"{statistics.median(uncached):>13.1f}{percentile(uncached, 95):>8.1f}  "
              f"{len(cached)}/{len(first)}/{len(uncached)} ({source})")
    shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
