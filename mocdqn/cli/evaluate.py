"""``mocdqn evaluate``: a checkpoint's learners against the exact optimum, on a clean environment."""
from __future__ import annotations

from ..evaluation import evaluate
from ..io.checkpoint import load
from ..utilities import UtilityError
from ..utilities import utility as make_utility
from .args import CLIError, print_json


def add_parser(sub) -> None:
    ev = sub.add_parser("evaluate", help="evaluate a checkpoint against the exact optimum")
    ev.add_argument("dir")
    ev.add_argument("--episodes", type=int, default=10)
    ev.add_argument("--seed", type=int, default=10_000)
    ev.add_argument("--utility", action="append", default=[],
                    help="evaluate at this utility too (a conditioned agent: the policy conditioned on it); repeatable. "
                         "Default: every learner, a conditioned agent at its probe utilities")
    ev.add_argument("--json", action="store_true")
    ev.set_defaults(run=cmd_evaluate)


def cmd_evaluate(args) -> int:
    if args.episodes <= 0:
        raise CLIError(f"episodes: must be a whole number > 0, got {args.episodes}")
    agent = load(args.dir)
    if args.utility:
        try:
            chosen = [(agent.resolve(u)[0], make_utility(u, agent.task.n_objectives)) for u in args.utility]
        except (UtilityError, ValueError) as e:
            raise CLIError(str(e)) from None
        evals = [evaluate(agent, m, args.episodes, seed=args.seed, utility=u, label=j) for j, (m, u) in enumerate(chosen)]
    elif agent.conditioning is not None:
        evals = [evaluate(agent, 0, args.episodes, seed=args.seed, utility=u, label=j)
                 for j, u in enumerate(agent.conditioning.probes())]
    else:
        evals = [evaluate(agent, m, args.episodes, seed=args.seed) for m in range(agent.n_learners)]
    if args.json:
        print_json({"dir": str(args.dir), "steps": agent.steps, "objective_names": list(agent.task.objective_names),
                     "evaluations": [e.to_json() for e in evals]})
        return 0
    print(f"{args.dir}: {agent.algorithm} on {agent.task.name} ({', '.join(agent.task.objective_names)}), {agent.steps} steps")
    for ev in evals:
        who = "utility" if args.utility else "probe" if agent.conditioning is not None else "learner"
        print(f"{who} {ev.learner} [{ev.utility}]: {ev.describe()}, {args.episodes} episodes")
    return 0
