"""The ``mocdqn`` command line.

    mocdqn train ENV --utility SPEC --steps N --seed S --out DIR [--objectives 0,1,2] [--map NAME] [hyper-parameters]
    mocdqn evaluate DIR --episodes N [--json]
    mocdqn optimum ENV --utility SPEC [--objectives ...] [--map NAME] [--gamma G] [--json]
    mocdqn inspect DIR --state ... [--accrued ...] [--t T] [--utility SPEC] [--truth] [--json]
    mocdqn figure2 DIR --out PNG [--state ...] [--objectives 0,1]
    mocdqn demo [--out DIR]

Bad input gets a one-line error naming the parameter and what is allowed, exit status 2.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class CLIError(ValueError):
    pass


def _known_errors() -> tuple[type[BaseException], ...]:
    from .checkpoint import CheckpointError
    from .config import ConfigError
    from .envs import TaskError
    from .reproduce import ReproduceError
    from .support import SupportError
    from .training import ResumeError
    from .utilities import UtilityError

    return (CLIError, CheckpointError, ConfigError, ReproduceError, ResumeError, TaskError, SupportError, UtilityError)


def _floats(name: str, text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(x) for x in str(text).replace(" ", "").split(",") if x != ""]
    except ValueError:
        raise CLIError(f"{name}: expected comma-separated numbers, got {text!r}") from None


def _ints(name: str, text: str | None) -> list[int] | None:
    if text is None:
        return None
    try:
        return [int(x) for x in str(text).replace(" ", "").split(",") if x != ""]
    except ValueError:
        raise CLIError(f"{name}: expected comma-separated whole numbers, got {text!r}") from None


def _add_task_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("env", help="environment: toy, fruit-tree, deep-sea-treasure (alias dst)")
    p.add_argument("--objectives", help="objective indices to keep, e.g. 0,1,2 (fruit-tree; default 0,1,2)")
    p.add_argument("--map", help="deep-sea-treasure map: default, concave, mirrored, mocac")
    p.add_argument("--gamma", help="discount, one value or one per objective (default per environment)")
    p.add_argument("--horizon", type=int, help="episode time limit in steps (default per environment)")


def _task_from_args(args):
    from .envs import make_task

    gamma = _floats("gamma", args.gamma)
    if gamma is not None and len(gamma) == 1:
        gamma = gamma[0]
    return make_task(args.env, objectives=_ints("objectives", args.objectives), map=args.map, gamma=gamma,
                     horizon=args.horizon)


def _add_config_args(p: argparse.ArgumentParser) -> None:
    from .config import Config, field_docs

    docs = field_docs()
    g = p.add_argument_group("hyper-parameters (defaults per environment, see mocdqn.config.ENV_DEFAULTS)")
    for f in dataclasses.fields(Config):
        flag = "--" + f.name.replace("_", "-")
        help_text = docs.get(f.name, "")
        if f.type in ("bool", bool):
            g.add_argument(flag, dest=f"hp_{f.name}", action=argparse.BooleanOptionalAction, default=None, help=help_text)
        elif f.name == "hidden":
            g.add_argument(flag, dest=f"hp_{f.name}", default=None, help=help_text + " Comma-separated, e.g. 256,256.")
        elif f.type in ("str", str):
            g.add_argument(flag, dest=f"hp_{f.name}", default=None, metavar="STR", help=help_text)
        else:
            typ = int if f.type in ("int", int) else float
            g.add_argument(flag, dest=f"hp_{f.name}", type=typ, default=None, metavar=typ.__name__.upper(), help=help_text)


def _config_from_args(args, task):
    from .config import default_config

    overrides: dict[str, Any] = {}
    for key, value in vars(args).items():
        if key.startswith("hp_") and value is not None:
            name = key[3:]
            if name == "hidden":
                value = tuple(_ints("hidden", value) or ())
            overrides[name] = value
    return default_config(task.name, **overrides)


def _support_from_args(args, task):
    from .support import Support

    base = task.default_support()
    d = task.n_objectives
    v_min = _floats("v-min", args.v_min) or base["v_min"]
    v_max = _floats("v-max", args.v_max) or base["v_max"]
    n_atoms = _ints("n-atoms", args.n_atoms) or base["n_atoms"]
    return Support(v_min=v_min, v_max=v_max, n_atoms=n_atoms, n_objectives=d)


def build_parser() -> argparse.ArgumentParser:
    from .utilities import describe_utilities

    parser = argparse.ArgumentParser(prog="mocdqn", description="Distributional multi-objective RL under ESR (MO-CDQN).",
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="utilities:\n" + describe_utilities())
    sub = parser.add_subparsers(dest="command", required=True)

    tr = sub.add_parser("train", help="train MO-CDQN (or Distributed MO-CDQN with several --utility)",
                        formatter_class=argparse.RawDescriptionHelpFormatter,
                        epilog="utilities:\n" + describe_utilities())
    _add_task_args(tr)
    tr.add_argument("--utility", action="append", default=[],
                    help="utility spec or JSON, e.g. product, 'dst-debt:debt=20,deadline=19'; repeat for several learners")
    tr.add_argument("--family", action="append", default=[],
                    help="a family of utilities, one learner each: ranges lo..hi[/step] or alternatives a|b, "
                         "e.g. 'dst-debt:debt=20,deadline=15..19' (five learners)")
    tr.add_argument("--steps", type=int, required=True, help="environment steps (> 0)")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--out", required=True, help="checkpoint directory (created; config.json + safetensors + logs)")
    tr.add_argument("--algo", default=None, choices=["mo-cdqn", "distributed", "eupg", "mocac", "nsw-q"],
                    help="mo-cdqn (one --utility) or distributed (one learner per --utility), default from the "
                         "count; or a baseline: eupg, mocac, nsw-q (one --utility; writes OUT/eval.csv and "
                         "OUT/baseline.json, no checkpoint)")
    tr.add_argument("--v-min", help="support lower bounds, one per objective (default per environment)")
    tr.add_argument("--v-max", help="support upper bounds")
    tr.add_argument("--n-atoms", help="atoms per objective (>= 2)")
    tr.add_argument("--tensorboard", action="store_true", help="also write TensorBoard logs (needs the extra)")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.add_argument("--resume", action="store_true",
                    help="continue the run checkpointed in --out (same arguments; --steps is the whole budget); "
                         "starts it if --out holds none. Every checkpoint of `mocdqn train` keeps the trainer's state")
    tr.add_argument("--overwrite", action="store_true",
                    help="start over in an --out that already holds a checkpoint (without it, or --resume, that is an error)")
    _add_config_args(tr)

    ev = sub.add_parser("evaluate", help="evaluate a checkpoint against the exact optimum")
    ev.add_argument("dir")
    ev.add_argument("--episodes", type=int, default=10)
    ev.add_argument("--seed", type=int, default=10_000)
    ev.add_argument("--json", action="store_true")

    op = sub.add_parser("optimum", help="the exact ESR optimum and an optimal trajectory (enumeration)")
    _add_task_args(op)
    op.add_argument("--utility", required=True)
    op.add_argument("--json", action="store_true")

    ins = sub.add_parser("inspect", help="the learned return distribution per action at a state")
    ins.add_argument("dir")
    ins.add_argument("--state", required=True, help="observation, comma-separated (toy: 0..5; fruit-tree/DST: row,col)")
    ins.add_argument("--accrued", help="accumulated return, one per objective (default: along the greedy path, else 0)")
    ins.add_argument("--t", type=int, help="time step (default: along the greedy path, else 0)")
    ins.add_argument("--utility", help="score actions with this utility instead of the learner's")
    ins.add_argument("--learner", type=int, help="learner index (multi-policy agents)")
    ins.add_argument("--truth", action="store_true",
                     help="also the exact distribution each learned one estimates (the action, then the learner's own greedy "
                          "policy through the exact model) and the total variation between them")
    ins.add_argument("--json", action="store_true")

    fig = sub.add_parser("figure2", help="draw the paper's Figure-2 heatmaps (PNG) from a checkpoint")
    fig.add_argument("dir")
    fig.add_argument("--out", required=True, help="PNG file to write")
    fig.add_argument("--state", help="observation (default: the start state)")
    fig.add_argument("--objectives", default="0,1", help="two objectives: Y axis, X axis (default 0,1)")

    demo = sub.add_parser("demo", help="train the toy MO-MDP (paper protocol), evaluate, draw Figure 2")
    demo.add_argument("--out", default="runs/demo-toy")
    demo.add_argument("--seed", type=int, default=0)

    exp = sub.add_parser("export", help="copy a checkpoint for inference only (no target network; with its "
                                        "timeline and logs), e.g. to ship it")
    exp.add_argument("dir", help="checkpoint directory to read")
    exp.add_argument("out", help="directory to write (created; must not hold another checkpoint)")

    rep = sub.add_parser("reproduce", help="the paper's experiments (Fig. 2, Fig. 3a-c, Table 1) as a resumable "
                                           "sweep, judged against the exact optimum")
    rep.add_argument("experiment", help="fig2, fig3a, fig3b, fig3c, table1 or all")
    rep.add_argument("--seeds", type=int, default=None, help="seeds per setting (default: the paper's protocol)")
    rep.add_argument("--quick", action="store_true", help="scaled-down budgets and seeds (all: about ten minutes)")
    rep.add_argument("--jobs", type=int, default=None, help="runs at a time, one core each (default: the cores)")
    rep.add_argument("--backend", default="local", help="local (process pool) or ray")
    rep.add_argument("--address", default=None, help="ray cluster address (default: start a local Ray instance)")
    rep.add_argument("--out", default="results", help="output folder (default results; rerun to resume)")
    rep.add_argument("--list", action="store_true", help="print the planned runs and which are stored (with their "
                                                        "results so far), run nothing")
    rep.add_argument("--markdown", action="store_true", help="with --list: the stored runs as a Markdown table")
    rep.add_argument("--budget", default=None, help="time for this sweep, e.g. 2h30m: start only the runs expected "
                                                    "to finish within it (from the stored runs' wall-clock)")

    srv = sub.add_parser("serve", help="start the dashboard (HTTP API + viser 3-D view)")
    srv.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1, loopback)")
    srv.add_argument("--port", type=int, default=8000, help="HTTP port (default 8000)")
    srv.add_argument("--viser-port", type=int, default=8081, help="viser port (default 8081; 0: any free port)")
    srv.add_argument("--checkpoints", default="runs", help="folder of user checkpoints and dashboard runs (default runs)")
    return parser


def _print_json(obj) -> None:
    print(json.dumps(obj, indent=2, default=_json_default))


def _json_default(o):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(type(o).__name__)


# ----------------------------------------------------------------- commands
def cmd_train(args) -> int:
    from .training import train_run
    from .utilities import expand_family, utility

    if args.steps is None or args.steps <= 0:
        raise CLIError(f"steps: must be a whole number > 0, got {args.steps}")
    task = _task_from_args(args)
    utilities = [utility(u, n_objectives=task.n_objectives) for u in args.utility]
    for fam in args.family:
        utilities.extend(expand_family(fam, n_objectives=task.n_objectives))
    if not utilities:
        raise CLIError("utility: give at least one --utility SPEC or --family SPEC")
    if len(set(utilities)) != len(utilities):
        raise CLIError("utility: the same utility is given twice; every learner needs its own")
    algo = args.algo or ("distributed" if len(utilities) > 1 else "mo-cdqn")
    if algo == "mo-cdqn" and len(utilities) != 1:
        raise CLIError(f"utility: --algo mo-cdqn trains one utility, got {len(utilities)}; use --algo distributed")
    if algo in BASELINES:
        if len(utilities) != 1:
            raise CLIError(f"utility: --algo {algo} trains one utility, got {len(utilities)}")
        if args.resume:
            raise CLIError(f"resume: --algo {algo} runs are not resumable (only mo-cdqn and distributed are)")
        return _train_baseline(args, task, utilities[0], algo)
    config = _config_from_args(args, task)
    support = _support_from_args(args, task)
    if args.resume and args.overwrite:
        raise CLIError("overwrite: give --resume (continue the run in --out) or --overwrite (start over), not both")
    held = Path(args.out) / "config.json"
    if held.is_file() and not (args.resume or args.overwrite):
        raise CLIError(f"out: {args.out} already holds a checkpoint; --resume continues that run, --overwrite "
                       f"starts over (its checkpoint and logs are replaced), or choose another --out")
    if args.tensorboard:
        try:
            import torch.utils.tensorboard  # noqa: F401
        except ImportError:
            raise CLIError("tensorboard: not installed; install the extra: pip install 'mocdqn[tensorboard]'") from None

    stop = {"requested": False}

    def on_sigint(signum, frame):
        if stop["requested"]:
            raise KeyboardInterrupt  # second Ctrl-C: leave now; the last complete checkpoint stays
        stop["requested"] = True
        print("\ninterrupt: finishing this step and saving a checkpoint (Ctrl-C again to quit at once)", file=sys.stderr)

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        result = train_run(task, utilities, steps=args.steps, seed=args.seed, config=config, support=support,
                           out=args.out, tensorboard=args.tensorboard, progress=not args.no_progress,
                           algorithm="mo-cdqn" if algo == "mo-cdqn" else "distributed-mo-cdqn",
                           should_stop=lambda: stop["requested"], resumable=True, resume=args.resume)
    except KeyboardInterrupt:
        print(f"interrupted; the last complete checkpoint in {args.out} is loadable", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGINT, previous)
    for ev in result.evaluations:
        print(f"learner {ev.learner} [{ev.utility}]: greedy ESR {ev.greedy.esr:.4f}, softmax ESR {ev.softmax.esr:.4f}, "
              f"optimum {ev.optimum:.4f}, fraction {ev.fraction_greedy:.4f}")
    print(f"checkpoint: {args.out} ({result.agent.steps} steps)")
    return EXIT_INTERRUPTED if result.interrupted else 0


BASELINES = ("eupg", "mocac", "nsw-q")


def _train_baseline(args, task, u, algo: str) -> int:
    """A baseline run: the same environments, utilities and evaluation against the exact optimum."""
    import csv

    from .baselines.common import train_baseline

    eval_every = getattr(args, "hp_eval_every", None) or 1000
    out = Path(args.out) if args.out else None

    def on_eval(row: dict) -> None:
        print(f"step {row['steps']}: greedy ESR {row['greedy_esr']:.4f} ({row['fraction']:.4f} of the optimum "
              f"{row['optimum']:.4f})", flush=True)

    result = train_baseline(algo, task, u, args.steps, args.seed, on_eval=on_eval, eval_every=eval_every)
    if out is not None:
        from .checkpoint import atomic_write_bytes

        names = list(task.objective_names)
        lines = [["steps", "greedy_esr", "optimum", "fraction", *[f"greedy_return/{n}" for n in names]]]
        lines += [[r["steps"], r["greedy_esr"], r["optimum"], r["fraction"], *r["mean_return"]] for r in result.rows]
        import io

        buf = io.StringIO()
        csv.writer(buf).writerows(lines)
        atomic_write_bytes(out / "eval.csv", buf.getvalue().encode())
        summary = {"algorithm": algo, "task": task.to_json(), "utility": u.to_json(), "steps": args.steps,
                   "seed": args.seed, "evaluations": result.rows}
        atomic_write_bytes(out / "baseline.json", (json.dumps(summary, indent=2) + "\n").encode())
    last = result.rows[-1]
    print(f"{algo} [{u.spec}]: greedy ESR {last['greedy_esr']:.4f}, optimum {last['optimum']:.4f}, "
          f"fraction {last['fraction']:.4f}" + (f"; logs in {out}" if out else ""))
    return 0


def cmd_evaluate(args) -> int:
    from .checkpoint import load
    from .evaluation import evaluate

    if args.episodes <= 0:
        raise CLIError(f"episodes: must be a whole number > 0, got {args.episodes}")
    agent = load(args.dir)
    evals = [evaluate(agent, m, args.episodes, seed=args.seed) for m in range(agent.n_learners)]
    if args.json:
        _print_json({"dir": str(args.dir), "steps": agent.steps, "objective_names": list(agent.task.objective_names),
                     "evaluations": [e.to_json() for e in evals]})
        return 0
    print(f"{args.dir}: {agent.algorithm} on {agent.task.name} ({', '.join(agent.task.objective_names)}), {agent.steps} steps")
    for ev in evals:
        print(f"learner {ev.learner} [{ev.utility}]: greedy ESR {ev.greedy.esr:.4f} ({ev.fraction_greedy:.4f} of optimum "
              f"{ev.optimum:.4f}), softmax ESR {ev.softmax.esr:.4f} ({ev.fraction_softmax:.4f}), {args.episodes} episodes")
    return 0


def cmd_optimum(args) -> int:
    from .oracle import exact_optimum
    from .utilities import utility

    task = _task_from_args(args)
    u = utility(args.utility, n_objectives=task.n_objectives)
    opt = exact_optimum(task, u)
    if args.json:
        out = {"task": task.to_json(), "objective_names": list(task.objective_names), "utility": u.to_json()}
        out.update(opt.to_json())
        _print_json(out)
        return 0
    names = task.objective_names
    print(f"{task.name} [{', '.join(names)}], gamma {list(task.gamma)}, utility {u.spec}")
    print(f"exact ESR optimum: {opt.value:.6g} (worst policy: {opt.worst:.6g})")
    print(f"optimal first action: {task.action_names[opt.first_action]}")
    print("optimal trajectory:")
    for s in opt.trajectory:
        print(f"  t={s.t:<3d} state={s.state} action={task.action_names[s.action]:<6s} reward={_fmt(s.reward)}")
    print(f"final return: {dict(zip(names, [round(x, 6) for x in opt.final_return]))}")
    return 0


def _fmt(vec) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in vec) + ")"


def _parse_state(task, text: str):
    import numpy as np

    values = _floats("state", text)
    obs = task.observation(task.initial_state())
    shape = np.asarray(obs).shape
    size = int(np.prod(shape)) if shape else 1
    if len(values) != size:
        raise CLIError(f"state: {task.name} observations have {size} value(s), got {len(values)}")
    arr = np.asarray(values, dtype=np.asarray(obs).dtype).reshape(shape)
    known = [np.asarray(task.observation(s)) for s in task.states()]
    if not any(np.array_equal(arr, k) for k in known):
        raise CLIError(f"state: {text!r} is not a reachable state of {task.name}")
    return arr


def cmd_inspect(args) -> int:
    import numpy as np

    from .checkpoint import load
    from .evaluation import greedy_path

    agent = load(args.dir)
    obs = _parse_state(agent.task, args.state)
    accrued = _floats("accrued", args.accrued)
    t = args.t
    source = "given"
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
    truth = _truth(agent, obs, dist) if args.truth else None
    if args.json:
        out = dist.to_json()
        out["state"] = obs.tolist()
        out["accrued_source"] = source
        if truth is not None:
            out["truth"] = [None if x is None else {"points": x[0].tolist(), "probs": x[1].tolist(), "tv": x[2]} for x in truth]
        _print_json(out)
        return 0
    names = agent.task.objective_names
    print(f"state {obs.tolist()}, accrued {_fmt(dist.accrued)} ({source}), t={dist.t}")
    print(f"learner {dist.learner} [{dist.learner_utility.spec}], scored by {dist.utility.spec} ({dist.answered_by})")
    for a in range(dist.probs.shape[0]):
        mark = "  <- ESR-greedy" if a == dist.greedy_action else ""
        er = ", ".join(f"{n}={x:.4g}" for n, x in zip(names, dist.expected_return[a]))
        print(f"  {agent.task.action_names[a]:<6s} E[Z]=({er})  E[u]={dist.expected_utility[a]:.4f}{mark}")
        top = np.argsort(dist.probs[a])[::-1][:5]
        atoms = "; ".join(f"{_fmt(dist.atoms[k])}: {dist.probs[a, k]:.3f}" for k in top if dist.probs[a, k] > 0.01)
        print(f"         most probable atoms: {atoms}")
        if truth is not None and truth[a] is not None:
            points, probs, tv = truth[a]
            shown = "; ".join(f"{_fmt(z)}: {p:.3f}" for z, p in sorted(zip(points, probs), key=lambda zp: -zp[1])[:5])
            print(f"         true: {shown}  (total variation {tv:.4f})")
    return 0


def _remaining(specs, stored: dict) -> str:
    """"N stored, M to run", and what the rest costs, estimated from the stored runs of the same
    algorithm, environment and budget (their median wall-clock, :class:`~mocdqn.reproduce.WallEstimator`)."""
    from .reproduce import WallEstimator

    estimate = WallEstimator(specs, stored)
    todo = [s for s in specs if stored[s.run_id] is None]
    guesses = [estimate(s) for s in todo]
    known = sum(g for g in guesses if g is not None)
    unknown = sum(g is None for g in guesses)
    text = f"{len(specs) - len(todo)} stored, {len(todo)} to run"
    if todo and known:
        text += (f"; about {known / 3600:.1f} core-hours for {len(todo) - unknown} of them at the stored runs' median "
                 f"wall-clock" + (f", {unknown} with no stored run to go by" if unknown else ""))
    elif todo:
        text += "; no stored run to estimate their cost by"
    return text


def _truth(agent, obs, dist) -> list:
    """Per action (None if illegal): the exact distribution its learned one estimates, and the TV."""
    import numpy as np

    from .evaluation import total_variation, true_return_distribution

    task = agent.task
    state = next((s for s in task.states() if np.array_equal(np.asarray(task.observation(s)), obs)), None)
    if state is None:
        raise CLIError(f"state: {obs.tolist()} is not a reachable state of {task.name}")
    out = []
    for a in range(dist.probs.shape[0]):
        truth = true_return_distribution(agent, state, a, dist.accrued, dist.t, learner=dist.learner) if dist.legal[a] else None
        out.append(None if truth is None else (*truth, total_variation(agent.support, dist.probs[a], *truth)))
    return out


def cmd_figure2(args) -> int:
    from .checkpoint import load
    from .plots import figure2

    agent = load(args.dir)
    obs = _parse_state(agent.task, args.state) if args.state else None
    objs = _ints("objectives", args.objectives)
    if len(objs) != 2 or any(not (0 <= o < agent.task.n_objectives) for o in objs) or objs[0] == objs[1]:
        raise CLIError(f"objectives: two different indices in 0..{agent.task.n_objectives - 1}, got {args.objectives}")
    path = figure2(agent, args.out, obs=obs, objectives=tuple(objs))
    print(f"wrote {path}")
    return 0


def cmd_demo(args) -> int:
    from .config import default_config
    from .envs import make_task
    from .plots import figure2
    from .training import train_run
    from .utilities import utility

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


def cmd_export(args) -> int:
    import shutil

    from .checkpoint import CONFIG_NAME, TIMELINE_NAME, load, read_config, save

    src, out = Path(args.dir), Path(args.out)
    if out.resolve() == src.resolve():
        raise CLIError("out: must differ from dir")
    if (out / CONFIG_NAME).exists():
        raise CLIError(f"out: {out} already holds a checkpoint; remove it first")
    agent = load(src)
    extra = {k: v for k, v in read_config(src).items() if k in ("episodes", "evaluations")}
    save(agent, out, extra=extra)
    for name in (TIMELINE_NAME, "metrics.jsonl", "eval.csv"):
        if (src / name).is_file():
            shutil.copyfile(src / name, out / name)
    size = sum(f.stat().st_size for f in out.iterdir() if f.is_file())
    print(f"wrote {out} ({size / 2**20:.1f} MiB, {agent.n_learners} learner(s), {agent.steps} steps)")
    return 0


def cmd_serve(args) -> int:
    from pydantic import ValidationError

    from app.server import run
    from app.settings import Settings

    try:
        settings = Settings(host=args.host, port=args.port, viser_port=args.viser_port, checkpoints_dir=args.checkpoints)
    except ValidationError as e:
        err = e.errors()[0]
        raise CLIError(f"{'.'.join(str(x) for x in err['loc'])}: {err['msg']}") from None
    return run(settings)


def cmd_reproduce(args) -> int:
    import os
    import signal
    import threading

    from .reproduce import (
        WallEstimator,
        describe_progress,
        load_result,
        parse_duration,
        plan,
        progress_markdown,
        run_progress,
        run_sweep,
        sweep_status,
        table1_markdown,
    )

    specs = plan(args.experiment, seeds=args.seeds, quick=args.quick)
    out = Path(args.out)
    if args.markdown and not args.list:
        raise CLIError("markdown: only with --list")
    if args.list:
        stored = {s.run_id: load_result(out, s) for s in specs}
        if args.markdown:
            print(progress_markdown(specs, stored), end="")
            print(f"\n({_remaining(specs, stored)})")
            table1 = [s for s in specs if s.experiment == "table1"]
            done = [stored[s.run_id] for s in table1 if stored[s.run_id] is not None]
            if done:
                print("\nTable 1:\n" if len(done) == len(table1) else "\nTable 1 so far:\n")
                print(table1_markdown(done, seeds_planned=max(s.seed for s in table1) + 1), end="")
            return 0
        status = sweep_status(out)
        running = (status or {}).get("running", {})
        estimate = WallEstimator(specs, stored)
        if status is not None:
            print(f"a sweep is running into {out}: pid {status.get('pid', '?')} on {status.get('host', '?')}, "
                  f"since {status.get('started', '?')}"
                  + (f"; {len(running)} run(s) in flight" if "running" in status else ""))
        for s in specs:
            line = f"{s.run_id:<45} {s.env:<18} {s.steps:>9,} steps  "
            if stored[s.run_id] is None and s.run_id in running:
                since = float(running[s.run_id])
                e = estimate(s)
                end = f", expected to end about {time.strftime('%H:%M', time.localtime(since + e))}" if e else ""
                print(line + f"running since {time.strftime('%H:%M', time.localtime(since))}{end}")
            elif stored[s.run_id] is None:
                print(line + "to run")
            else:
                p = run_progress(s, stored[s.run_id])
                final, when = describe_progress(p)
                print(line + f"stored  {final}; 0.99: {when}; {p['wall_s']:,.0f} s")
        print(_remaining(specs, stored))
        return 0
    budget = parse_duration(args.budget) if args.budget is not None else None
    jobs = args.jobs if args.jobs is not None else max(1, min(os.cpu_count() or 1, len(specs)))
    t0 = time.perf_counter()

    def on_result(spec, res):
        print(f"  done {spec.run_id} ({res['wall_s']:.0f} s)", flush=True)

    n_stored = sum(load_result(out, s) is not None for s in specs)
    print(f"reproduce {args.experiment}{' --quick' if args.quick else ''}: {len(specs)} runs "
          f"({n_stored} already stored in {out}), "
          + (f"one per CPU of the Ray cluster at {args.address}" if args.address else f"{jobs} at a time on the {args.backend} backend"),
          flush=True)
    drain = None
    if hasattr(signal, "SIGUSR1"):
        # kill -USR1 <pid>: finish the runs in flight, start no more (a session or a batch slot ends soon)
        drain = threading.Event()

        def on_usr1(signum, frame):  # noqa: ARG001 - signal handler signature
            if not drain.is_set():
                drain.set()
                print("  drain requested: the runs in flight finish, no further run starts", flush=True)

        signal.signal(signal.SIGUSR1, on_usr1)
        print(f"  (kill -USR1 {os.getpid()} to finish the runs in flight and start no more)", flush=True)
    rep = run_sweep(specs, out, jobs=jobs, backend=args.backend, address=args.address, on_result=on_result,
                    drain=drain, budget_s=budget)
    for run_id, why in rep.failed.items():
        print(f"  FAILED {run_id}: {why}", file=sys.stderr)
    for p in rep.outputs:
        print(f"wrote {p}")
    table = out / "table1" / "table1.md"
    if table in rep.outputs:
        print(table.read_text())
    if rep.over_budget:
        print(f"budget: {len(rep.over_budget)} run(s) would not have finished within {args.budget}; "
              f"the same command runs them")
    if len(rep.not_started) > len(rep.over_budget):
        print(f"drained: {len(rep.not_started) - len(rep.over_budget)} run(s) not started; the same command runs them")
    print(f"{len(rep.executed)} run(s) executed, {len(rep.skipped)} reused, {len(rep.failed)} failed, "
          f"{time.perf_counter() - t0:.0f} s")
    return 1 if rep.failed else 0


COMMANDS = {"train": cmd_train, "evaluate": cmd_evaluate, "optimum": cmd_optimum, "inspect": cmd_inspect,
            "figure2": cmd_figure2, "demo": cmd_demo, "export": cmd_export, "serve": cmd_serve,
            "reproduce": cmd_reproduce}


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except _known_errors() as e:
        print(f"mocdqn {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader went away (`mocdqn reproduce all --list | head`): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
