"""Load: many concurrent distribution requests with edited utilities while a training run trains.

    python benchmarks/load.py [--requests 200] [--run-steps 2000] [--seed 0]

Starts the dashboard on a free loopback port (uvicorn in a thread, the shipped agents, a
temporary checkpoints folder), starts a toy training run through ``POST /api/runs`` and waits
until its worker trains, then sends every request at once (one asyncio httpx client, one
connection per request) to the shipped Deep-Sea-Treasure agent ``dst-deadlines``, each from a
state that ``GET /api/agents/dst-deadlines/states`` lists and with a deadline no learner was
trained for. Every answer is checked against mocdqn itself (its own ``mocdqn.load`` of the
checkpoint, ``Agent.return_distribution`` and the exact oracle): same learner, expected
utilities, greedy action and optimum. Prints p50/p95/max latency and the throughput, then
waits for the run and checks it: finished, every step done, its checkpoint loads with the
steps it reports and the agent the server registered answers as that checkpoint does.

``tests/reliability/test_load.py`` runs the same code (``run_load``); ``LiveServer`` is also the
reliability suite's server.
"""
from __future__ import annotations

import argparse
import asyncio
import math
import os
import random
import statistics
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
AGENT = "dst-deadlines"
# deadlines between the learners' 15..19: answered by the nearest learner, scored with the edited utility
EDITED_DEADLINES = (15.5, 16.25, 17.5, 18.75)
TOY_RUN = {"env": "toy", "utility": "product", "seed": 0}


class LiveServer:
    """uvicorn serving ``app`` from a daemon thread on 127.0.0.1 and a free port (as the browser tests do)."""

    def __init__(self, app, start_timeout: float = 60.0):
        import uvicorn

        self.app = app
        self.server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning", lifespan="on"))
        self.thread = threading.Thread(target=self.server.run, name="uvicorn-live", daemon=True)
        self.thread.start()
        deadline = time.monotonic() + start_timeout
        while not (self.server.started and self.server.servers):
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the dashboard did not start")
            time.sleep(0.05)
        host, port = self.server.servers[0].sockets[0].getsockname()[:2]
        self.url = f"http://{host}:{port}"

    def stop(self) -> None:
        """Graceful shutdown: the lifespan stops the training workers it started."""
        self.server.should_exit = True
        self.thread.join(timeout=30)

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


# ------------------------------------------------------------------------------------ requests
def edited_bodies(states: list[dict], n: int, seed: int = 0) -> list[dict]:
    """``n`` distribution bodies: random non-terminal listed states, each with an edited deadline."""
    rng = random.Random(seed)
    open_states = [s for s in states if not s["terminal"]]
    bodies = []
    for _ in range(n):
        s = rng.choice(open_states)
        deadline = rng.choice(EDITED_DEADLINES)
        bodies.append({"state": s["state"], "accrued": s["accrued"], "t": s["t"],
                       "utility": {"name": "dst-debt", "params": {"debt": 20, "deadline": deadline}}})
    return bodies


@dataclass(frozen=True)
class Answer:
    body: dict
    status: int
    payload: dict | str     # the JSON of a 200, the text otherwise
    latency_s: float


async def _fire(url: str, path: str, bodies: list[dict]) -> list[Answer]:
    limits = httpx.Limits(max_connections=len(bodies), max_keepalive_connections=len(bodies))
    async with httpx.AsyncClient(base_url=url, timeout=300.0, limits=limits) as client:
        async def one(body: dict) -> Answer:
            t0 = time.perf_counter()
            r = await client.post(path, json=body)
            latency = time.perf_counter() - t0
            return Answer(body, r.status_code, r.json() if r.status_code == 200 else r.text, latency)

        return list(await asyncio.gather(*(one(b) for b in bodies)))


def fire(url: str, agent_id: str, bodies: list[dict]) -> tuple[list[Answer], float]:
    """Send every body at once; returns the answers (in body order) and the wall-clock time."""
    from concurrent.futures import ThreadPoolExecutor

    t0 = time.perf_counter()
    # its own thread, hence its own event loop: the caller's thread may already run one (pytest with
    # Playwright's sync API open in the same session does)
    with ThreadPoolExecutor(max_workers=1) as pool:
        answers = pool.submit(asyncio.run, _fire(url, f"/api/agents/{agent_id}/distribution", bodies)).result()
    return answers, time.perf_counter() - t0


class Reference:
    """What mocdqn itself says for a body: its own copy of the checkpoint, one exact oracle per utility."""

    def __init__(self, directory: Path):
        import mocdqn

        self.agent = mocdqn.load(directory)
        self._oracles: dict[str, object] = {}

    def _oracle(self, utility):
        from mocdqn.exact.oracle import Oracle

        key = utility.spec
        if key not in self._oracles:
            self._oracles[key] = Oracle(self.agent.task, utility)
        return self._oracles[key]

    def problems(self, answer: Answer) -> list[str]:
        """Every way ``answer`` differs from the direct computation (empty: it is correct)."""
        import mocdqn

        if answer.status != 200:
            return [f"HTTP {answer.status}: {str(answer.payload)[:200]}"]
        body, got = answer.body, answer.payload
        task = self.agent.task
        utility = mocdqn.utility(body["utility"], n_objectives=task.n_objectives)
        state = tuple(body["state"])
        want = self.agent.return_distribution(np.asarray(task.observation(state)), body["accrued"], body["t"],
                                              utility=utility)
        where = f"state {list(state)} t={body['t']} {utility.spec}"
        out = []
        if got["learner"] != want.learner or got["answered_by"] != want.answered_by:
            out.append(f"{where}: answered by {got['answered_by']} learner {got['learner']}, "
                       f"mocdqn says {want.answered_by} learner {want.learner}")
        if got["greedy_action"] != want.greedy_action:
            out.append(f"{where}: greedy action {got['greedy_action']}, mocdqn says {want.greedy_action}")
        for a, row in enumerate(got["actions"]):
            if not _same(row["expected_utility"], float(want.expected_utility[a])):
                out.append(f"{where}: action {a} expected utility {row['expected_utility']}, "
                           f"mocdqn says {want.expected_utility[a]}")
        optimum = self._oracle(utility).optimum(state, list(map(float, body["accrued"])), body["t"])
        if not _same(got["optimum"]["value"], float(optimum.value)):
            out.append(f"{where}: optimum {got['optimum']['value']}, the exact oracle says {optimum.value}")
        return out


def _same(got: float | None, want: float) -> bool:
    """The server sends a non-finite number as null; anything else must agree to float32 precision."""
    if got is None:
        return not math.isfinite(want)
    return math.isclose(got, want, rel_tol=1e-6, abs_tol=1e-6)


# ----------------------------------------------------------------------------------------- runs
def start_training(client: httpx.Client, steps: int, timeout: float = 120.0) -> dict:
    """Start a toy run and wait until its worker has trained a first step (so that it is in progress)."""
    r = client.post("/api/runs", json={**TOY_RUN, "steps": steps})
    if r.status_code != 202:
        raise RuntimeError(f"POST /api/runs: {r.status_code} {r.text}")
    return wait_run(client, r.json()["id"], lambda i: i["steps_done"] > 0 or i["status"] not in ("queued", "running"),
                    timeout)


def wait_run(client: httpx.Client, run_id: str, until, timeout: float = 300.0) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        info = client.get(f"/api/runs/{run_id}").json()
        if until(info):
            return info
        if time.monotonic() > deadline:
            raise TimeoutError(f"run {run_id} did not get there in {timeout:.0f} s: {info}")
        time.sleep(0.2)


def check_run(client: httpx.Client, info: dict, checkpoints_dir: Path) -> list[str]:
    """How a finished run is wrong: status, steps, its checkpoint on disk and the agent the server registered."""
    import mocdqn

    if info["status"] != "finished" or info["error"] is not None:
        return [f"run {info['id']} ended {info['status']}: {info['error']}"]
    out = []
    if info["steps_done"] != info["steps_total"]:
        out.append(f"run {info['id']}: {info['steps_done']} of {info['steps_total']} steps")
    if not info["evaluations"] or info["evaluations"][-1]["steps"] != info["steps_total"]:
        out.append(f"run {info['id']}: no evaluation at its last step")
    agent = mocdqn.load(Path(checkpoints_dir) / "dashboard-runs" / info["id"])
    if agent.steps != info["steps_total"]:
        out.append(f"run {info['id']}: its checkpoint holds {agent.steps} steps")
    task = agent.task
    start = task.initial_state()
    want = agent.return_distribution(np.asarray(task.observation(start)), None, 0)
    got = client.post(f"/api/agents/{info['agent_id']}/distribution", json={"state": list(start)}).json()
    if got["greedy_action"] != want.greedy_action or not all(
            _same(row["expected_utility"], float(want.expected_utility[a])) for a, row in enumerate(got["actions"])):
        out.append(f"run {info['id']}: the registered agent {info['agent_id']} does not answer as its checkpoint")
    return out


# -------------------------------------------------------------------------------------- report
def percentile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[max(0, min(len(xs) - 1, round(q / 100 * (len(xs) - 1))))]


@dataclass
class LoadReport:
    answers: list[Answer]
    wall_s: float
    answer_problems: list[list[str]]             # per answer, how it differs from mocdqn
    run_problems: list[str]                      # what is wrong with the finished run
    run_during_load: dict                        # the run as it was when the load started
    run_after_load: dict                         # ... and when the last answer arrived
    run_final: dict

    @property
    def problems(self) -> list[str]:
        return [p for ps in self.answer_problems for p in ps] + self.run_problems

    @property
    def latencies_ms(self) -> list[float]:
        return [a.latency_s * 1e3 for a in self.answers]

    def lines(self) -> list[str]:
        lat = self.latencies_ms
        run = self.run_final
        evals = run.get("evaluations") or [{}]
        learner = (evals[-1].get("learners") or [{}])[0]
        return [
            (f"{len(lat)} concurrent POST /api/agents/{AGENT}/distribution (edited deadlines {EDITED_DEADLINES}), "
             f"load average {', '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores"),
            (f"latency ms: p50 {statistics.median(lat):.0f}  p95 {percentile(lat, 95):.0f}  max {max(lat):.0f}; "
             f"throughput {len(lat) / self.wall_s:.1f} requests/s ({self.wall_s:.2f} s wall)"),
            f"answers checked against mocdqn: {sum(not ps for ps in self.answer_problems)} of {len(lat)} correct",
            (f"training run {run.get('id')}: {self.run_during_load.get('steps_done')} -> "
             f"{self.run_after_load.get('steps_done')} of {run.get('steps_total')} steps during the load "
             f"({self.run_after_load.get('status')} when the last answer arrived); final: {run.get('status')}, "
             f"greedy ESR {learner.get('esr')} of optimum {learner.get('optimum')}"),
        ]


def run_load(url: str, checkpoints_dir: Path, agents_dir: Path, n_requests: int = 200, run_steps: int = 2000,
             seed: int = 0) -> LoadReport:
    """The whole scenario against a live dashboard at ``url`` (whose shipped agents are in ``agents_dir``)."""
    with httpx.Client(base_url=url, timeout=120.0) as client:
        states = client.get(f"/api/agents/{AGENT}/states").json()["states"]
        bodies = edited_bodies(states, n_requests, seed)
        during = start_training(client, run_steps)
        answers, wall = fire(url, AGENT, bodies)
        after = client.get(f"/api/runs/{during['id']}").json()
        reference = Reference(Path(agents_dir) / AGENT)
        answer_problems = [reference.problems(a) for a in answers]
        final = wait_run(client, during["id"], lambda i: i["status"] not in ("queued", "running"))
        return LoadReport(answers, wall, answer_problems, check_run(client, final, checkpoints_dir), during, after, final)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--requests", type=int, default=200)
    p.add_argument("--run-steps", type=int, default=2000, help="toy training steps (about 5 ms each)")
    p.add_argument("--agents-dir", default=str(REPO / "agents"), help="must hold the shipped dst-deadlines")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    import torch

    torch.set_num_threads(1)      # as `mocdqn serve` does
    from app.main import create_app
    from app.settings import Settings

    with tempfile.TemporaryDirectory(prefix="dashboard-load-") as scratch:
        settings = Settings(agents_dir=Path(args.agents_dir), checkpoints_dir=Path(scratch))
        with LiveServer(create_app(settings)) as server:
            report = run_load(server.url, Path(scratch), Path(args.agents_dir), args.requests, args.run_steps, args.seed)
    for line in report.lines():
        print(line)
    for problem in report.problems[:20]:
        print("PROBLEM", problem)
    raise SystemExit(1 if report.problems else 0)


if __name__ == "__main__":
    main()
