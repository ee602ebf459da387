"""One utility-conditioned agent against a Distributed MO-CDQN family over the same range, on held-out utilities.

    python benchmarks/conditioned.py [--env dst,fruit-tree] [--steps 1000000] [--ft-steps 500000] [--seeds 5]
                                     [--jobs 2] [--out DIR] [--budget SECONDS] [--grid-step 0.25]
                                     [--set KEY=VALUE ...]

Per environment and seed, two agents trained for the same number of environment steps (resumable: a
finished or interrupted run in ``--out`` is continued, not repeated):

* **conditioned**: one network ``Z(s, a | G_acc, t, theta)`` over the range (``mocdqn train --condition``);
* **family**: Distributed MO-CDQN, five learners spread over the same range; any other utility is answered
  by the nearest learner, re-scored (what the dashboard does for a family agent).

Ranges and held-out utilities (none of them a point drawn in training, which are random reals):

* Deep-Sea-Treasure, default map: ``dst-debt:debt=5..23.7,deadline=10..25``; held out: debt every 0.25 from
  5 to 23.5, deadline every 0.25 from 10 to 25 (4,575 utilities); the family's five learners sit at the centre
  and the centres of the four quadrants.
* Fruit-Tree, 2 objectives: ``weighted:w=simplex`` and ``ggi:w=simplex``, one agent of each kind per family;
  held out: 101 weight vectors ``(k/100, 1 - k/100)``; the family's learners at ``w0 = 0.1, 0.3, 0.5, 0.7, 0.9``.

Printed per agent: the share of held-out utilities where the greedy policy from the start attains the exact
optimum (DST: among those whose optimum beats the penalty; Fruit-Tree: at >= 0.99 of it), the median and
worst regret (optimum minus the greedy policy's exact ESR), the share of policy-map states (the states on
the oracle's optimal paths of 25 of the utilities, each at its own accrued return and time) whose greedy
action is optimal, the training wall-clock, and the latency of one edited-utility ``POST /distribution``
(median of 20, the server in-process, every utility new to its caches).

Targets (issue 20): DST, the conditioned agent optimal at >= 97 % of the points above the penalty, for
>= 4 of 5 seeds, within 1M steps; Fruit-Tree >= 0.99 of the optimum at >= 97 % of the weight vectors
within 500k steps.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _runs import parse_overrides  # noqa: E402

DST_RANGE = "dst-debt:debt=5..23.7,deadline=10..25"
DST_FAMILY = ["dst-debt:debt=14.35,deadline=17.5", "dst-debt:debt=9.675,deadline=13.75",
              "dst-debt:debt=9.675,deadline=21.25", "dst-debt:debt=19.025,deadline=13.75",
              "dst-debt:debt=19.025,deadline=21.25"]
FT_FAMILIES = {name: [f"{name}:w={w:g},{1 - w:g}" for w in (0.1, 0.3, 0.5, 0.7, 0.9)] for name in ("weighted", "ggi")}


#: the treasure axis's atoms with ``--dst-atoms treasures``: no treasure and the default map's ten
DST_TREASURE_ATOMS = [0.0, 0.7, 8.2, 11.5, 14.0, 15.1, 16.1, 19.6, 20.3, 22.4, 23.7]


def dst_support(kind: str) -> dict | None:
    """The DST support both agents train on: the task's own (``even``: unit atoms over [0, 24]) or one atom
    per treasure (``treasures``), so that a debt between two unit atoms (19.3 against treasure 19.6) is
    resolved exactly."""
    if kind == "even":
        return None
    return {"v_min": [None, -50.0], "v_max": [None, 0.0], "n_atoms": [None, 51], "values": [DST_TREASURE_ATOMS, None]}


def setups(envs: list[str], steps: int, ft_steps: int, dst_atoms: str = "even") -> list[dict]:
    """What is trained: per environment and family, the conditioned agent and its family of five."""
    out = []
    if "dst" in envs:
        from mocdqn.experiments.paper import DST_FAMILY_CONFIG

        label = "dst" if dst_atoms == "even" else f"dst-{dst_atoms}"
        base = dict(env="deep-sea-treasure", task={}, config=dict(DST_FAMILY_CONFIG), steps=steps, label=label,
                    support=dst_support(dst_atoms))
        out.append({**base, "kind": "conditioned", "condition": DST_RANGE, "utilities": []})
        out.append({**base, "kind": "family", "condition": None, "utilities": DST_FAMILY})
    if "fruit-tree" in envs:
        for name, members in FT_FAMILIES.items():
            base = dict(env="fruit-tree", task={"objectives": [0, 1]}, config={}, steps=ft_steps, label=f"ft2-{name}")
            out.append({**base, "kind": "conditioned", "condition": f"{name}:w=simplex", "utilities": []})
            out.append({**base, "kind": "family", "condition": None, "utilities": members})
    return out


def train_one(job: dict) -> dict:
    """Train (or continue) one agent into ``job["out"]``; returns its wall-clock."""
    import torch

    torch.set_num_threads(1)
    import mocdqn
    from mocdqn.training import train_run

    task = mocdqn.make_task(job["env"], **job["task"])
    config = mocdqn.default_config(task.name, **{**job["config"], "eval_every": max(job["steps"] // 10, 1000),
                                                 "eval_episodes": 1, **job["overrides"]})
    out = Path(job["out"])
    record = out / "wall-clock.json"
    spent = json.loads(record.read_text())["seconds"] if record.is_file() else 0.0
    done = (out / "config.json").is_file() and mocdqn.load(out).steps >= job["steps"]
    if not done:
        t0 = time.perf_counter()
        support = mocdqn.Support(**job["support"]) if job.get("support") else None
        train_run(task, job["utilities"], steps=job["steps"], seed=job["seed"], config=config, out=out,
                  support=support, conditioning=job["condition"], resumable=True, resume=True,
                  should_stop=lambda: time.time() > job["deadline"])
        spent += time.perf_counter() - t0
        record.write_text(json.dumps({"seconds": spent}))
    agent = mocdqn.load(out)
    return {**job, "wall_s": spent, "finished": agent.steps >= job["steps"], "steps_done": agent.steps}


# --------------------------------------------------------------------------------- evaluation
def held_out(label: str, grid_step: float) -> list[str]:
    if label.startswith("dst"):
        debts = np.round(np.arange(5.0, 23.5 + 1e-9, grid_step), 6)
        deadlines = np.round(np.arange(10.0, 25.0 + 1e-9, grid_step), 6)
        return [f"dst-debt:debt={d:g},deadline={t:g}" for d in debts for t in deadlines]
    name = label.split("-", 1)[1]
    return [f"{name}:w={k / 100:g},{1 - k / 100:g}" for k in range(101)]


def optima(task, specs: list[str], cache: Path) -> dict[str, dict]:
    """The exact optimum of every held-out utility (and its optimal path), computed once and kept in ``cache``."""
    import mocdqn
    from mocdqn.exact.oracle import exact_optimum

    known = json.loads(cache.read_text()) if cache.is_file() else {}
    for spec in specs:
        if spec not in known:
            opt = exact_optimum(task, mocdqn.utility(spec, task.n_objectives))
            known[spec] = {"value": float(opt.value), "path": [[list(s.state), list(s.accrued), s.t] for s in opt.trajectory]}
    cache.parent.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps(known))
    return known


def greedy_values(agent, specs: list[str], returns: bool = False):
    """The exact ESR of the agent's greedy policy from the start under each utility (deterministic tasks:
    the greedy walks of all utilities in lockstep, one network pass per step for all of them); with
    ``returns``, also the return each walk ends with, ``[N, d]``."""
    import torch

    import mocdqn
    from mocdqn.learn.agent import mask_illegal, translated_atoms
    from mocdqn.utilities import condition

    task = agent.task
    us = [mocdqn.utility(s, task.n_objectives) for s in specs]
    # the held-out utilities as thetas of one conditioning, for the per-row evaluation of both agents
    name = us[0].name
    cond = condition(DST_RANGE if name == "dst-debt" else f"{name}:w=simplex", task.n_objectives)
    thetas = np.stack([cond.nearest(u) if cond.outside(u) is not None else cond.theta_of(u) for u in us])
    # which learner answers each (a family: the nearest; a conditioned agent: its one network, given the
    # utility's own theta in its conditioning, which may be a union of families)
    learners = np.array([agent.resolve(u)[0] for u in us])
    acting = np.stack([agent.theta_for(u) for u in us]) if agent.conditioning is not None else None
    n = len(us)
    states = [task.initial_state()] * n
    acc = np.zeros((n, task.n_objectives))
    t = np.zeros(n, dtype=np.int64)
    alive = np.ones(n, dtype=bool)
    gamma = np.asarray(task.gamma, dtype=np.float64)
    while alive.any():
        rows = np.flatnonzero(alive)
        obs = np.stack([np.asarray(task.observation(states[i])) for i in rows])
        with torch.no_grad():
            if agent.conditioning is not None:
                q = agent.scores(obs, acc[rows], t[rows], theta=acting[rows])[0]                    # [B, A]
            else:
                x = agent.features(obs, acc[rows].astype(np.float32), t[rows])
                p = agent.probs(x)                                                                   # [M, B, A, K]
                ret = translated_atoms(agent.atoms, torch.as_tensor(acc[rows], dtype=torch.float32),
                                       torch.as_tensor(t[rows]), agent.gamma)
                u = cond.evaluate(ret, thetas[rows]).to(p.dtype)                                     # [B, K]
                q = torch.einsum("bak,bk->ba", p[torch.as_tensor(learners[rows]), torch.arange(len(rows))], u)
                q = mask_illegal(q, agent.legal(obs))
        actions = q.argmax(1).numpy()
        for i, a in zip(rows, actions):
            (_, nxt, reward, ended), *_ = sorted(task.transitions(states[i], int(a)), key=lambda o: -o[0])
            acc[i] += gamma ** t[i] * np.asarray(reward, dtype=np.float64)
            t[i] += 1
            states[i] = nxt
            if ended or t[i] >= task.horizon:
                alive[i] = False
    values = cond.evaluate(torch.as_tensor(acc)[:, None, :], thetas)[:, 0].numpy()
    return (values, acc) if returns else values


def policy_map_share(agent, specs: list[str], known: dict, picks: int = 25) -> float:
    """The share of states on the oracle's optimal paths (25 utilities, each at its own accrued and t) where
    the agent's greedy action is an optimal one."""
    import mocdqn
    from mocdqn.exact.oracle import Oracle

    task = agent.task
    good = total = 0
    for spec in [specs[i] for i in np.linspace(0, len(specs) - 1, picks).round().astype(int)]:
        u = mocdqn.utility(spec, task.n_objectives)
        oracle = Oracle(task, u)
        for state, acc, t in known[spec]["path"]:
            q = oracle.action_values(tuple(state), acc, t)
            legal = task.legal_actions(np.asarray(task.observation(tuple(state)))[None])[0]
            best = np.max(np.where(legal, q, -np.inf))
            a = agent.act(task.observation(tuple(state)), acc, t, utility=u)
            good += int(abs(q[a] - best) <= 1e-6 * max(1.0, abs(best)))
            total += 1
    return good / max(total, 1)


def latency_ms(directory: Path, specs: list[str]) -> float:
    """Median ms of one ``POST /api/agents/{id}/distribution`` with a utility new to the server's caches."""
    import tempfile

    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.settings import Settings

    with tempfile.TemporaryDirectory() as ck:
        agents = Path(ck) / "agents"
        agents.mkdir()
        (agents / "a").symlink_to(directory.resolve(), target_is_directory=True)
        settings = Settings(agents_dir=agents, checkpoints_dir=Path(ck) / "checkpoints")
        with TestClient(create_app(settings)) as client:
            start = client.get("/api/agents/a/states").json()["start"]
            state = [int(x) for x in start.split(",")]
            times = []
            for spec in specs[1:21]:
                t0 = time.perf_counter()
                r = client.post("/api/agents/a/distribution", json={"state": state, "utility": spec})
                times.append((time.perf_counter() - t0) * 1e3)
                assert r.status_code == 200, r.text
    return statistics.median(times)


def evaluate(result: dict, grid_step: float, cache_dir: Path) -> dict:
    import mocdqn

    out = Path(result["out"])
    agent = mocdqn.load(out)
    specs = held_out(result["label"], grid_step)
    cache_label = "dst" if result["label"].startswith("dst") else result["label"]   # the same task's optima
    known = optima(agent.task, specs, cache_dir / f"optima-{cache_label}-{grid_step:g}.json")
    opt = np.array([known[s]["value"] for s in specs])
    got, final = greedy_values(agent, specs, returns=True)
    regret = opt - got
    if result["label"].startswith("dst"):
        above = opt > -100.0 + 1e-9            # the optimum beats the penalty (a treasure worth the debt is reachable)
        attained = np.abs(regret) <= 1e-6 * np.maximum(1.0, np.abs(opt))
        share = float(attained[above].mean())
        points = int(above.sum())
    else:
        fraction = np.where(opt > 0, got / np.where(opt > 0, opt, 1.0), np.where(np.abs(regret) <= 1e-9, 1.0, 0.0))
        share = float((fraction >= 0.99).mean())
        points = len(specs)
    trained_by = json.loads((out / "config.json").read_text()).get("mocdqn_version")
    return {"agent": result["kind"], "label": result["label"], "seed": result["seed"], "steps": result["steps_done"],
            "finished": result["finished"], "trained_by": trained_by, "scored_by": mocdqn.__version__, "share": share, "points": points,
            "median_regret": float(np.median(regret)), "worst_regret": float(regret.max()),
            "policy_map": policy_map_share(agent, specs, known), "wall_s": result["wall_s"],
            "latency_ms": latency_ms(out, specs), "reached": final[:, 0].round(4).tolist(),
            "missed": (np.abs(regret) > 1e-6 * np.maximum(1.0, np.abs(opt))).tolist()}


def dst_maps(rows: list[dict], grid_step: float, path: Path) -> None:
    """The debt x deadline map of each DST agent (first seed of each kind), side by side: the treasure its
    greedy policy reaches from the start at every held-out utility, the points where that misses the exact
    optimum crossed out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    debts = np.round(np.arange(5.0, 23.5 + 1e-9, grid_step), 6)
    deadlines = np.round(np.arange(10.0, 25.0 + 1e-9, grid_step), 6)
    shown = [next(r for r in rows if r["label"].startswith("dst") and r["agent"] == kind) for kind in ("conditioned", "family")
             if any(r["label"].startswith("dst") and r["agent"] == kind for r in rows)]
    fig, axes = plt.subplots(1, len(shown), figsize=(6.2 * len(shown), 5.2), squeeze=False, constrained_layout=True)
    for ax, r in zip(axes[0], shown):
        reached = np.asarray(r["reached"]).reshape(len(debts), len(deadlines))
        missed = np.asarray(r["missed"]).reshape(len(debts), len(deadlines))
        extent = [deadlines[0] - grid_step / 2, deadlines[-1] + grid_step / 2, debts[0] - grid_step / 2, debts[-1] + grid_step / 2]
        im = ax.imshow(reached, origin="lower", aspect="auto", extent=extent, cmap="viridis", vmin=0, vmax=24,
                       interpolation="nearest")
        ys, xs = np.nonzero(missed)
        ax.scatter(deadlines[xs], debts[ys], marker="x", s=6, linewidths=0.6, color="#ff3b30", label="misses the optimum")
        what = "conditioned (one network)" if r["agent"] == "conditioned" else "family of 5 learners (nearest answers)"
        ax.set_title(f"{what}, {r['steps']:,} steps: optimal at {r['share']:.1%}", fontsize=10)
        ax.set_xlabel("deadline")
        ax.set_ylabel("debt")
        ax.legend(loc="lower right", fontsize=8, framealpha=0.85)
        fig.colorbar(im, ax=ax, label="treasure reached by the greedy path")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="dst,fruit-tree")
    p.add_argument("--steps", type=int, default=1_000_000, help="DST steps per agent")
    p.add_argument("--ft-steps", type=int, default=500_000, help="Fruit-Tree steps per agent")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", default="runs/conditioned", help="run directories (resumable) and the optima cache")
    p.add_argument("--budget", type=float, default=None, help="stop training after this many seconds (resumable)")
    p.add_argument("--grid-step", type=float, default=0.25, help="the DST held-out grid's spacing")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="hyper-parameter overrides")
    p.add_argument("--figure", default=None, help="write the DST debt x deadline maps (PNG) here")
    p.add_argument("--kinds", default="conditioned,family", help="which agents to train and score")
    p.add_argument("--dst-atoms", default="even", choices=["even", "treasures"],
                   help="DST's treasure axis: unit atoms over [0, 24] (the task's default) or one atom per treasure")
    args = p.parse_args()
    envs = [e.strip() for e in args.env.split(",") if e.strip()]
    unknown = set(envs) - {"dst", "fruit-tree"}
    if unknown:
        sys.exit(f"--env: unknown {sorted(unknown)}; allowed: dst, fruit-tree")
    out = Path(args.out)
    deadline = time.time() + args.budget if args.budget else float("inf")
    jobs = []
    kinds = {k.strip() for k in args.kinds.split(",") if k.strip()}
    if not kinds or kinds - {"conditioned", "family"}:
        sys.exit(f"--kinds: got {args.kinds!r}; allowed: conditioned, family (comma-separated)")
    for setup in [s for s in setups(envs, args.steps, args.ft_steps, args.dst_atoms) if s["kind"] in kinds]:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            jobs.append({**setup, "seed": seed, "overrides": parse_overrides(args.set), "deadline": deadline,
                         "out": str(out / setup["label"] / f"{setup['kind']}-seed{seed}")})
    print(f"{len(jobs)} training runs, {args.jobs} at a time, into {out}", flush=True)
    with mp.get_context("spawn").Pool(args.jobs) as pool:
        results = pool.map(train_one, jobs, chunksize=1)
    rows = [evaluate(r, args.grid_step, out) for r in results]
    print()
    print("| task | agent | seed | steps | optimal share | points | median regret | worst regret | policy-map share "
          "| training s | /distribution ms |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['label']} | {r['agent']} | {r['seed']} | {r['steps']}{'' if r['finished'] else ' (unfinished)'} "
              f"| {r['share']:.3f} | {r['points']} | {r['median_regret']:.3g} | {r['worst_regret']:.3g} "
              f"| {r['policy_map']:.3f} | {r['wall_s']:.0f} | {r['latency_ms']:.1f} |")
    print()
    for label in sorted({r["label"] for r in rows}):
        for kind in ("conditioned", "family"):
            mine = [r for r in rows if r["label"] == label and r["agent"] == kind]
            if mine:
                shares = [r["share"] for r in mine]
                hit = sum(s >= 0.97 for s in shares)
                print(f"{label} {kind}: optimal share median {statistics.median(shares):.3f} "
                      f"(min {min(shares):.3f}), >= 0.97 for {hit} of {len(mine)} seeds")
    (out / "results.json").write_text(json.dumps(rows))
    if args.figure and any(r["label"].startswith("dst") for r in rows):
        dst_maps(rows, args.grid_step, Path(args.figure))
        print(f"maps: {args.figure}")


if __name__ == "__main__":
    main()
