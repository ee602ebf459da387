"""Training throughput, before and after, side by side in one run: env steps/s, ms per update, time to 0.99.

    python benchmarks/throughput.py [--before v0.2.0] [--threads 1] [--seeds 5] [--rows ft3,dst,family,table1]
                                    [--repeats 3] [--thread] [--scale 1.0] [--skip-time-to-optimum] [--budget SECONDS]

"Before" is the code of a git tag or any revision (default ``v0.2.0``, the last version before the
speed work; a clone without its tags uses the tag's known commit), extracted with ``git archive`` into a
temporary directory; "after" is this checkout (``--thread``: also with its targets computed in a second
thread instead of a second process). Every measurement runs in a fresh process
(``benchmarks/_throughput_worker.py``) against one of them, with ``--threads`` torch threads; the
variants alternate ``--repeats`` times and the medians are printed, so that a slow spell of a shared
machine (this one's speed varies by a third from minute to minute) falls on all of them.

Per row (the README's own commands, their tuned hyper-parameters, the same update-to-data ratio):

* **env steps/s**: the training loop as it runs (acting, replay, gradient steps; no evaluation).
* **ms/update**: one gradient step alone (target network, bootstrap choice, projection, loss,
  backward, Adam), best of three rounds on batches of the run's replay.
* **time to 0.99**: wall-clock until every learner's greedy policy is at 0.99 of its exact optimum
  (evaluations every ``eval_every`` steps included in the time), median over ``--seeds`` seeds;
  a seed that does not get there within the row's step budget counts as not reached.

Rows: ``ft3`` Fruit-Tree 3 objectives, product (update every 4 steps); ``dst`` Deep-Sea-Treasure,
debt 20 / deadline 19 (every 2 steps); ``family`` the shipped DST family of 5 learners (39 x 26
atoms, thermometer time); ``table1`` Fruit-Tree 2 objectives with the five Table-1 learners.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from mocdqn.experiments.paper import DST_DEADLINE_FAMILY, DST_FAMILY_CONFIG, DST_FAMILY_SUPPORT, TABLE1_UTILITIES  # noqa: E402
from mocdqn.utilities import expand_family  # noqa: E402

WORKER = Path(__file__).resolve().parent / "_throughput_worker.py"

#: name -> (label, job, steps for throughput, updates timed, max steps and eval_every for time to 0.99)
ROWS = {
    "ft3": ("Fruit-Tree 3 obj, product (M=1)",
            dict(env="fruit-tree", task={"objectives": "0,1,2"}, utilities=["product"]), 20_000, 200, 60_000, 1_000),
    "dst": ("DST, debt 20 / deadline 19 (M=1)",
            dict(env="deep-sea-treasure", utilities=["dst-debt:debt=20,deadline=19"]), 10_000, 200, 100_000, 2_000),
    "family": ("DST family, deadlines 15..19 (M=5)",
               dict(env="deep-sea-treasure", utilities=[u.spec for u in expand_family(DST_DEADLINE_FAMILY, 2)],
                    support=DST_FAMILY_SUPPORT, config=DST_FAMILY_CONFIG), 5_000, 50, 200_000, 10_000),
    "table1": ("Fruit-Tree 2 obj, Table 1 u1..u5 (M=5)",
               dict(env="fruit-tree", task={"objectives": "0,1"}, utilities=list(TABLE1_UTILITIES)), 10_000, 100,
               60_000, 1_000),
}


#: the commits of the tags "before" may name, for a clone that has not fetched its tags
KNOWN_TAGS = {"v0.2.0": "c8252e2", "v0.4.0": "e8b7d56"}


def extract(tag: str, into: Path) -> Path:
    """The ``mocdqn`` package of git ``tag`` (or any revision), extracted under ``into``; exits with a clear
    message if it is not in this clone."""
    rev = tag
    if tag in KNOWN_TAGS and subprocess.run(["git", "-C", str(ROOT), "rev-parse", "-q", "--verify", f"refs/tags/{tag}"],
                                            capture_output=True).returncode != 0:
        rev = KNOWN_TAGS[tag]
    try:
        data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, "mocdqn"],
                              check=True, capture_output=True).stdout
    except (subprocess.CalledProcessError, FileNotFoundError) as e:
        msg = e.stderr.decode().strip() if isinstance(e, subprocess.CalledProcessError) else str(e)
        sys.exit(f"--before: cannot extract git tag {tag!r} ({msg}); fetch the tags (git fetch --tags) or pass "
                 f"--before none to measure this checkout alone")
    path = into / tag
    path.mkdir(parents=True)
    tar_path = into / f"{tag}.tar"
    tar_path.write_bytes(data)
    with tarfile.open(tar_path) as tar:
        tar.extractall(path, filter="data")
    return path


def measure(code: Path, job: dict, threads: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(code), "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
    done = subprocess.run([sys.executable, str(WORKER), json.dumps({**job, "threads": threads})], env=env,
                          capture_output=True, text=True, cwd=str(code))
    if done.returncode != 0:
        raise RuntimeError(f"worker failed ({code}):\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def fmt_time(results: list[dict], seeds: int) -> str:
    times = [r["reached"][1] for r in results if r["reached"]]
    steps = [r["reached"][0] for r in results if r["reached"]]
    if len(times) * 2 <= seeds:  # the median seed did not get there
        return f"not reached ({len(times)}/{seeds} seeds)"
    # median over all seeds, the ones that never got there counting as slowest
    ordered = sorted(times) + [float("inf")] * (seeds - len(times))
    med = statistics.median(ordered)
    med_steps = int(statistics.median(sorted(steps) + [10**12] * (seeds - len(steps))))
    return f"{med:.1f} s (median steps {med_steps}, {len(times)}/{seeds} seeds)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--before", default="v0.2.0", help="git tag of the code to compare with (none: skip)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads of every measured process")
    parser.add_argument("--seeds", type=int, default=5, help="seeds of the time to 0.99")
    parser.add_argument("--rows", default="ft3,dst,family,table1")
    parser.add_argument("--scale", type=float, default=1.0, help="scale the throughput runs' steps")
    parser.add_argument("--skip-time-to-optimum", action="store_true")
    parser.add_argument("--time-before", action="store_true",
                        help="also measure the time to 0.99 of the before code (slow: minutes per seed)")
    parser.add_argument("--repeats", type=int, default=3, help="throughput runs per variant (medians are printed)")
    parser.add_argument("--thread", action="store_true",
                        help="also measure this checkout with its targets in a thread (targets_process=off)")
    parser.add_argument("--budget", type=float, default=None, help="stop starting new measurements after this many seconds")
    args = parser.parse_args()
    rows = [r.strip() for r in args.rows.split(",") if r.strip()]
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        sys.exit(f"--rows: unknown {unknown}; allowed: {', '.join(ROWS)}")
    if args.threads < 1:
        sys.exit("--threads: must be >= 1")
    if args.repeats < 1:
        sys.exit("--repeats: must be >= 1")
    t_start = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="mocdqn-throughput-"))
    try:
        versions = {"after": ROOT}
        if args.before != "none":
            versions = {"before": extract(args.before, tmp), "after": ROOT}
        variants = {which: (code, {}) for which, code in versions.items()}
        if args.thread:
            variants["after, thread"] = (ROOT, {"targets_process": "off"})
        print(f"{os.cpu_count()} cores, {args.threads} torch thread(s) per process; before = {args.before}, "
              f"after = this checkout; medians of {args.repeats} runs each, the variants alternating", flush=True)
        table = []
        for name in rows:
            label, job, steps, updates, max_steps, eval_every = ROWS[name]
            line = {"row": label}
            runs: dict[str, list[dict]] = {which: [] for which in variants}
            for rep in range(args.repeats):
                # the variants alternate, so that a slow spell of a shared machine falls on all of them
                for which, (code, extra) in variants.items():
                    if args.budget is not None and time.perf_counter() - t_start > args.budget:
                        print(f"--budget: {args.budget:.0f} s spent; stopping", flush=True)
                        break
                    cfg = {**job.get("config", {}), **extra}
                    r = measure(code, {**job, "config": cfg, "mode": "throughput",
                                       "steps": max(1_000, int(steps * args.scale)), "updates": updates, "seed": 0},
                                args.threads)
                    runs[which].append(r)
                    print(f"  {label} [{which}, run {rep + 1}]: {r['steps_per_s']:.0f} env steps/s, "
                          f"{r['ms_per_update']:.2f} ms/update ({r['steps']} steps, {r['gradient_steps']} updates, "
                          f"{r['wall_s']:.1f} s)", flush=True)
            for which, rs in runs.items():
                if rs:
                    line[which] = {"steps_per_s": statistics.median(r["steps_per_s"] for r in rs),
                                   "ms_per_update": statistics.median(r["ms_per_update"] for r in rs)}
            for which, code in versions.items():
                if which == "before" and not args.time_before:
                    continue
                if args.skip_time_to_optimum:
                    break
                results = []
                for seed in range(args.seeds):
                    if args.budget is not None and time.perf_counter() - t_start > args.budget:
                        break
                    r = measure(code, {**job, "mode": "time", "max_steps": max_steps, "eval_every": eval_every,
                                       "seed": seed}, args.threads)
                    results.append(r)
                    got = f"step {r['reached'][0]} at {r['reached'][1]:.1f} s" if r["reached"] else "not reached"
                    print(f"    time to 0.99 [{which}] seed {seed}: {got} "
                          f"(last evaluation {r['last']})", flush=True)
                if results:
                    line[f"time_{which}"] = fmt_time(results, len(results))
            table.append(line)
        print()
        th = " after, thread |" if args.thread else ""
        print(f"| run | env steps/s before | after |{th} speed-up | ms/update before | after |{th} speed-up | "
              f"time to 0.99 after | before |")
        print("|---|---|---|" + ("---|" if args.thread else "") + "---|---|---|" + ("---|" if args.thread else "")
              + "---|---|---|")
        for line in table:
            b, a, t = line.get("before"), line.get("after"), line.get("after, thread")
            sps = lambda r: f"{r['steps_per_s']:.0f}" if r else "-"            # noqa: E731
            ms = lambda r: f"{r['ms_per_update']:.2f}" if r else "-"           # noqa: E731
            up1 = f"{a['steps_per_s'] / b['steps_per_s']:.1f}x" if a and b else "-"
            up2 = f"{b['ms_per_update'] / a['ms_per_update']:.1f}x" if a and b else "-"
            t1 = f" {sps(t)} |" if args.thread else ""
            t2 = f" {ms(t)} |" if args.thread else ""
            print(f"| {line['row']} | {sps(b)} | {sps(a)} |{t1} {up1} | {ms(b)} | {ms(a)} |{t2} {up2} | "
                  f"{line.get('time_after', '-')} | {line.get('time_before', '-')} |")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
