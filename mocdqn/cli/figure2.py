"""``mocdqn figure2``: the paper's Figure-2 heatmaps from a checkpoint."""
from __future__ import annotations

from ..io.checkpoint import load
from ..io.figures import figure2
from .args import CLIError, ints, parse_state


def add_parser(sub) -> None:
    fig = sub.add_parser("figure2", help="draw the paper's Figure-2 heatmaps (PNG) from a checkpoint")
    fig.add_argument("dir")
    fig.add_argument("--out", required=True, help="PNG file to write")
    fig.add_argument("--state", help="observation (default: the start state)")
    fig.add_argument("--objectives", default="0,1", help="two objectives: Y axis, X axis (default 0,1)")
    fig.set_defaults(run=cmd_figure2)


def cmd_figure2(args) -> int:
    agent = load(args.dir)
    obs = parse_state(agent.task, args.state) if args.state else None
    objs = ints("objectives", args.objectives)
    if len(objs) != 2 or any(not (0 <= o < agent.task.n_objectives) for o in objs) or objs[0] == objs[1]:
        raise CLIError(f"objectives: two different indices in 0..{agent.task.n_objectives - 1}, got {args.objectives}")
    path = figure2(agent, args.out, obs=obs, objectives=tuple(objs))
    print(f"wrote {path}")
    return 0
