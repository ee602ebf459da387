"""``mocdqn train``: MO-CDQN, Distributed MO-CDQN or a baseline, with checkpoints and Ctrl-C handling."""
from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from .. import algorithms
from ..baselines import train_baseline
from ..io.metrics import write_baseline_logs
from ..training import train_run
from ..utilities import UtilityError, condition, describe_utilities
from .args import CLIError, add_config_args, add_task_args, config_from_args, support_from_args, task_from_args
from .codes import EXIT_INTERRUPTED

ALGORITHMS = algorithms.ALGORITHMS


def add_parser(sub) -> None:
    tr = sub.add_parser("train", help="train MO-CDQN (or Distributed MO-CDQN with several --utility)",
                        formatter_class=argparse.RawDescriptionHelpFormatter,
                        epilog="utilities:\n" + describe_utilities())
    add_task_args(tr)
    tr.add_argument("--utility", action="append", default=[],
                    help="utility spec or JSON, e.g. product, 'dst-debt:debt=20,deadline=19'; repeat for several learners")
    tr.add_argument("--family", action="append", default=[],
                    help="a family of utilities, one learner each: ranges lo..hi[/step] or alternatives a|b, "
                         "e.g. 'dst-debt:debt=20,deadline=15..19' (five learners)")
    tr.add_argument("--condition", default=None, metavar="SPEC",
                    help="train one agent conditioned on a utility's parameters over ranges lo..hi (weights: simplex), "
                         "so that every value in them is answered by a policy learned for it, e.g. "
                         "'dst-debt:debt=5..23.7,deadline=10..25' or 'weighted:w=simplex' (instead of --utility/--family)")
    tr.add_argument("--steps", type=int, required=True, help="environment steps (> 0)")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--out", required=True, help="checkpoint directory (created; config.json + safetensors + logs)")
    tr.add_argument("--algo", default=None, choices=ALGORITHMS,
                    help="mo-cdqn (one --utility) or distributed (one learner per --utility), default from the "
                         "count; or a baseline: eupg, mocac, nsw-q (one --utility; writes OUT/eval.csv and "
                         "OUT/baseline.json, no checkpoint)")
    tr.add_argument("--v-min", help="support lower bounds, one per objective (default per environment)")
    tr.add_argument("--v-max", help="support upper bounds")
    tr.add_argument("--n-atoms", help="atoms per objective (>= 2)")
    tr.add_argument("--atoms", action="append", default=[], metavar="OBJECTIVE=V,V,...",
                    help="an objective's atoms at these values (strictly increasing; repeatable, one objective each; "
                         "by name or index) instead of evenly spaced, e.g. the returns a task can pay: "
                         "treasure=0,0.7,8.2,11.5,14,15.1,16.1,19.6,20.3,22.4,23.7 on Deep-Sea-Treasure")
    tr.add_argument("--tensorboard", action="store_true", help="also write TensorBoard logs (needs the extra)")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.add_argument("--resume", action="store_true",
                    help="continue the run checkpointed in --out (same arguments; --steps is the whole budget); "
                         "starts it if --out holds none. Every checkpoint of `mocdqn train` keeps the trainer's state")
    tr.add_argument("--overwrite", action="store_true",
                    help="start over in an --out that already holds a checkpoint (without it, or --resume, that is an error)")
    add_config_args(tr)
    tr.set_defaults(run=cmd_train)


def cmd_train(args) -> int:
    if args.steps is None or args.steps <= 0:
        raise CLIError(f"steps: must be a whole number > 0, got {args.steps}")
    task = task_from_args(args)
    conditioning = None
    if args.condition is not None:
        if args.utility or args.family:
            raise CLIError("condition: a conditioned agent learns every utility of its ranges; give --condition "
                           "alone, without --utility or --family")
        if args.algo not in (None, "conditioned"):
            raise CLIError(f"algo: --condition trains a conditioned MO-CDQN agent, not {args.algo}")
        try:
            conditioning = condition(args.condition, task.n_objectives)
        except UtilityError as e:
            raise CLIError(str(e)) from None
        utilities, algo = [], "conditioned"
    else:
        utilities = algorithms.gather_utilities([("utility", "utility", u) for u in args.utility] +
                                                [("family", "family", f) for f in args.family], task.n_objectives)
        if not utilities:
            raise CLIError("utility: give at least one --utility SPEC, --family SPEC or --condition SPEC")
        algo = algorithms.choose(args.algo, len(utilities))
    if algo in algorithms.BASELINES:
        if args.resume:
            raise CLIError(f"resume: --algo {algo} runs are not resumable (only mo-cdqn and distributed are)")
        return _train_baseline(args, task, utilities[0], algo)
    config = config_from_args(args, task)
    support = support_from_args(args, task, config)
    if task.support_note and not (args.v_min or args.v_max or args.atoms):
        print("support (derived; stored in the checkpoint):\n  " + "\n  ".join(task.support_note))
    if args.resume and args.overwrite:
        raise CLIError("overwrite: give --resume (continue the run in --out) or --overwrite (start over), not both")
    held = Path(args.out) / "config.json"
    if held.is_file() and not (args.resume or args.overwrite):
        raise CLIError(f"out: {args.out} already holds a checkpoint; --resume continues that run, --overwrite "
                       f"starts over (its checkpoint and logs are replaced), or choose another --out")
    if args.tensorboard:
        try:
            import torch.utils.tensorboard  # noqa: F401 - the optional extra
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
                           algorithm=None if conditioning is not None else algo, conditioning=conditioning,
                           should_stop=lambda: stop["requested"], resumable=True, resume=args.resume)
    except KeyboardInterrupt:
        print(f"interrupted; the last complete checkpoint in {args.out} is loadable", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGINT, previous)
    if conditioning is not None:
        print(f"conditioned on {conditioning.spec}; evaluated at {len(result.evaluations)} probe utilities:")
    for ev in result.evaluations:
        who = "probe" if conditioning is not None else "learner"
        print(f"{who} {ev.learner} [{ev.utility}]: {ev.describe()}")
    warning = result.clipped_warning(task.objective_names)
    if warning:
        print(warning, file=sys.stderr)
    print(f"checkpoint: {args.out} ({result.agent.steps} steps)")
    return EXIT_INTERRUPTED if result.interrupted else 0


def _train_baseline(args, task, u, algo: str) -> int:
    """A baseline run: the same environments, utilities and evaluation against the exact optimum."""
    eval_every = getattr(args, "hp_eval_every", None) or 1000
    out = Path(args.out) if args.out else None

    def on_eval(step: int, evals) -> None:
        for ev in evals:
            print(f"step {step}: {ev.describe()}", flush=True)

    result = train_baseline(algo, task, u, args.steps, args.seed, on_eval=on_eval, eval_every=eval_every)
    if out is not None:
        write_baseline_logs(out, algo, task, u, args.steps, args.seed, result.history)
    (last,) = result.evaluations
    print(f"{algo} [{u.spec}]: {last.describe()}" + (f"; logs in {out}" if out else ""))
    return 0
