"""``mocdqn demo``: MO-CDQN on the toy MO-MDP under the paper's protocol, evaluated and drawn."""
from __future__ import annotations

from pathlib import Path

from ..envs import make_task
from ..io.figures import figure2
from ..learn.config import default_config
from ..training import train_run
from ..utilities import utility


def add_parser(sub) -> None:
    demo = sub.add_parser("demo", help="train the toy MO-MDP (paper protocol), evaluate, draw Figure 2")
    demo.add_argument("--out", default="runs/demo-toy")
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(run=cmd_demo)


def cmd_demo(args) -> int:
    task = make_task("toy")
    u = utility("product", n_objectives=2)
    steps = 2 * 1250  # the paper's 1,250 two-step episodes
    print(f"training MO-CDQN on the toy MO-MDP, product utility, {steps} steps -> {args.out}")
    result = train_run(task, [u], steps=steps, seed=args.seed, config=default_config("toy"), out=args.out, progress=True)
    ev = result.evaluations[0]
    print(f"greedy ESR {ev.greedy.esr:.3f} vs exact optimum {ev.optimum:.3f}; softmax ESR {ev.softmax.esr:.3f}")
    dist = result.agent.return_distribution(task.observation(task.initial_state()), None, 0)
    print(f"greedy first action: {task.action_names[dist.greedy_action]} (E[u] per action: {dist.expected_utility.round(3).tolist()})")
    png = figure2(result.agent, Path(args.out) / "figure2.png")
    print(f"Figure 2: {png}")
    return 0
