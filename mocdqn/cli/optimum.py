"""``mocdqn optimum``: the exact ESR optimum of a task and utility, and an optimal trajectory."""
from __future__ import annotations

from ..exact.oracle import exact_optimum
from ..utilities import utility
from .args import add_task_args, fmt, print_json, task_from_args


def add_parser(sub) -> None:
    op = sub.add_parser("optimum", help="the exact ESR optimum and an optimal trajectory (enumeration)")
    add_task_args(op)
    op.add_argument("--utility", required=True)
    op.add_argument("--json", action="store_true")
    op.set_defaults(run=cmd_optimum)


def cmd_optimum(args) -> int:
    task = task_from_args(args)
    u = utility(args.utility, n_objectives=task.n_objectives)
    opt = exact_optimum(task, u)
    if args.json:
        out = {"task": task.to_json(), "objective_names": list(task.objective_names), "utility": u.to_json()}
        out.update(opt.to_json())
        print_json(out)
        return 0
    names = task.objective_names
    print(f"{task.name} [{', '.join(names)}], gamma {list(task.gamma)}, utility {u.spec}")
    print(f"exact ESR optimum: {opt.value:.6g} (worst policy: {opt.worst:.6g})")
    print(f"optimal first action: {task.action_names[opt.first_action]}")
    print("optimal trajectory:")
    for s in opt.trajectory:
        print(f"  t={s.t:<3d} state={s.state} action={task.action_names[s.action]:<6s} reward={fmt(s.reward)}")
    print(f"final return: {dict(zip(names, [round(x, 6) for x in opt.final_return]))}")
    return 0
