"""``mocdqn inspect``: the learned return distribution per action at a decision point (and the true one)."""
from __future__ import annotations

import numpy as np

from ..evaluation import greedy_path, total_variation, true_return_distribution
from ..io.checkpoint import load
from ..learn.particles import energy_distance
from .args import CLIError, floats, fmt, parse_state, print_json


def add_parser(sub) -> None:
    ins = sub.add_parser("inspect", help="the learned return distribution per action at a state")
    ins.add_argument("dir")
    ins.add_argument("--state", required=True, help="observation, comma-separated (toy: 0..5; fruit-tree/DST: row,col; "
                                                    "another environment: its flattened observation, e.g. "
                                                    "--state=-0.52,0 where it starts with a minus sign)")
    ins.add_argument("--accrued", help="accumulated return, one per objective (default: along the greedy path, else 0)")
    ins.add_argument("--t", type=int, help="time step (default: along the greedy path, else 0)")
    ins.add_argument("--utility", help="score actions with this utility instead of the learner's")
    ins.add_argument("--learner", type=int, help="learner index (multi-policy agents)")
    ins.add_argument("--truth", action="store_true",
                     help="also the exact distribution each learned one estimates (the action, then the learner's own greedy "
                          "policy through the exact model) and the total variation between them")
    ins.add_argument("--json", action="store_true")
    ins.set_defaults(run=cmd_inspect)


def cmd_inspect(args) -> int:
    agent = load(args.dir)
    obs = parse_state(agent.task, args.state)
    accrued = floats("accrued", args.accrued)
    t = args.t
    source = "given"
    if args.truth and not agent.task.has_exact_model:
        raise CLIError(f"truth: {agent.task.name} has no exact model, so no true distribution to compare with")
    if (accrued is None or t is None) and not agent.task.has_exact_model:
        accrued = accrued if accrued is not None else [0.0] * agent.task.n_objectives
        t = t if t is not None else 0
        source = "default (no exact model: no greedy path to read them from)"
    if accrued is None or t is None:
        path = greedy_path(agent, utility=args.utility, learner=args.learner)
        hit = next((s for s in path if np.array_equal(np.asarray(s.obs), obs)), None)
        if hit is not None:
            accrued = accrued if accrued is not None else list(hit.accrued)
            t = t if t is not None else hit.t
            source = "greedy path"
        else:
            accrued = accrued if accrued is not None else [0.0] * agent.task.n_objectives
            t = t if t is not None else 0
            source = "default (state not on the greedy path)"
    if t < 0:
        raise CLIError(f"t: must be >= 0, got {t}")
    dist = agent.return_distribution(obs, accrued, t, utility=args.utility, learner=args.learner)
    truth = exact_truths(agent, obs, dist) if args.truth else None
    if args.json:
        out = dist.to_json()
        out["state"] = obs.tolist()
        out["accrued_source"] = source
        if truth is not None:
            metric = "energy_distance" if dist.particles is not None else "tv"
            out["truth"] = [None if x is None else {"points": x[0].tolist(), "probs": x[1].tolist(), metric: x[2]}
                            for x in truth]
        print_json(out)
        return 0
    names = agent.task.objective_names
    print(f"state {obs.tolist()}, accrued {fmt(dist.accrued)} ({source}), t={dist.t}")
    print(f"learner {dist.learner} [{dist.learner_utility.spec}], scored by {dist.utility.spec} ({dist.answered_by})")
    for a in range(len(dist.action_names)):
        mark = "  <- ESR-greedy" if a == dist.greedy_action else ""
        er = ", ".join(f"{n}={x:.4g}" for n, x in zip(names, dist.expected_return[a]))
        print(f"  {agent.task.action_names[a]:<6s} E[Z]=({er})  E[u]={dist.expected_utility[a]:.4f}{mark}")
        if dist.particles is not None:
            pts = dist.particles[a]
            sd = ", ".join(f"{n}={x:.3g}" for n, x in zip(names, pts.std(0)))
            print(f"         {len(pts)} particles, standard deviation ({sd}); e.g. "
                  + "; ".join(fmt(z) for z in pts[:: max(1, len(pts) // 4)][:4]))
        else:
            top = np.argsort(dist.probs[a])[::-1][:5]
            atoms = "; ".join(f"{fmt(dist.atoms[k])}: {dist.probs[a, k]:.3f}" for k in top if dist.probs[a, k] > 0.01)
            print(f"         most probable atoms: {atoms}")
        if truth is not None and truth[a] is not None:
            points, probs, gap = truth[a]
            shown = "; ".join(f"{fmt(z)}: {p:.3f}" for z, p in sorted(zip(points, probs), key=lambda zp: -zp[1])[:5])
            what = "energy distance" if dist.particles is not None else "total variation"
            print(f"         true: {shown}  ({what} {gap:.4f})")
    return 0

def exact_truths(agent, obs, dist) -> list:
    """Per action (None if illegal): the exact distribution its learned one estimates, and the total variation
    (a particle agent: the energy distance) between them."""
    task = agent.task
    state = next((s for s in task.states() if np.array_equal(np.asarray(task.observation(s)), obs)), None)
    if state is None:
        raise CLIError(f"state: {obs.tolist()} is not a reachable state of {task.name}")
    out = []
    for a in range(len(dist.action_names)):
        truth = true_return_distribution(agent, state, a, dist.accrued, dist.t, learner=dist.learner) if dist.legal[a] else None
        if truth is None:
            out.append(None)
        elif dist.particles is not None:          # points against the exact distribution: the energy distance
            out.append((*truth, energy_distance(dist.particles[a], None, *truth)))
        else:
            out.append((*truth, total_variation(agent.support, dist.probs[a], *truth)))
    return out
