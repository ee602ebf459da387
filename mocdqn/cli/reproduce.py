"""``mocdqn reproduce``: the paper's experiments as resumable sweeps; the reports once they are complete."""
from __future__ import annotations

import os
import signal
import sys
import threading
import time
from pathlib import Path

from ..experiments.protocols import plan
from ..experiments.report import describe_progress, progress_markdown, report, run_progress, table1_markdown
from ..experiments.runner import WallEstimator, parse_duration, run_sweep, sweep_status
from ..experiments.store import load_result
from .args import CLIError


def add_parser(sub) -> None:
    rep = sub.add_parser("reproduce", help="the paper's experiments (Fig. 2, Fig. 3a-c, Table 1) as a resumable "
                                           "sweep, judged against the exact optimum")
    rep.add_argument("experiment", help="fig2, fig3a, fig3b, fig3c, table1, all (the paper's), or ft6 (beyond it: 4 to 6 objectives)")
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
    rep.set_defaults(run=cmd_reproduce)


def cmd_reproduce(args) -> int:
    specs = plan(args.experiment, seeds=args.seeds, quick=args.quick)
    out = Path(args.out)
    if args.markdown and not args.list:
        raise CLIError("markdown: only with --list")
    if args.list:
        stored = {s.run_id: load_result(out, s) for s in specs}
        if args.markdown:
            print(progress_markdown(specs, stored), end="")
            print(f"\n({remaining(specs, stored)})")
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
        print(remaining(specs, stored))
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
    outputs = report(specs, out)
    for p in outputs:
        print(f"wrote {p}")
    table = out / "table1" / "table1.md"
    if table in outputs:
        print(table.read_text())
    if rep.over_budget:
        print(f"budget: {len(rep.over_budget)} run(s) would not have finished within {args.budget}; "
              f"the same command runs them")
    if len(rep.not_started) > len(rep.over_budget):
        print(f"drained: {len(rep.not_started) - len(rep.over_budget)} run(s) not started; the same command runs them")
    print(f"{len(rep.executed)} run(s) executed, {len(rep.skipped)} reused, {len(rep.failed)} failed, "
          f"{time.perf_counter() - t0:.0f} s")
    return 1 if rep.failed else 0


def remaining(specs, stored: dict) -> str:
    """"N stored, M to run", and what the rest costs, estimated from the stored runs of the same
    algorithm, environment and budget (their median wall-clock, :class:`~mocdqn.experiments.runner.WallEstimator`)."""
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
