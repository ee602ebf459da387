"""``mocdqn reproduce``: the paper's experiments (Sec. 5.3) as resumable sweeps of independent runs.

    mocdqn reproduce table1 --seeds 5 --jobs 2 --out results
    mocdqn reproduce all --quick                       # about ten minutes on two cores
    mocdqn reproduce fig3c --backend ray --address auto

An experiment is a list of :class:`RunSpec` (one algorithm, task, utility set, budget and
seed each; :func:`plan`). A run is a pure function of its spec (:func:`execute`), so the
same sweep runs in a local process pool or as Ray tasks, and its result is written by the
driver, atomically, to ``OUT/runs/<run id>.json`` as soon as it arrives. A restarted sweep
skips every run whose result file exists for the same spec: an interrupted sweep restarts
only the unfinished runs. When an experiment's runs are all present the driver writes its
outputs (:func:`report`): the learning curves as CSV, the figures as PNG and SVG (median and
quartile bands over seeds, the exact optimum as a dashed line), Table 1 as Markdown with
an exact-optimum column, and a ``summary.json``.

Every score is the greedy policy's ESR on a fresh environment, judged against the exact
optimum of its utility (:mod:`mocdqn.oracle`), never against the paper's numbers.
"""
from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import re
import statistics
import threading
import time
from collections.abc import Callable, Generator, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from .experiments import TABLE1_UTILITIES

EXPERIMENTS = ("fig2", "fig3a", "fig3b", "fig3c", "table1")
BACKENDS = ("local", "ray")
ALGORITHMS = ("mo-cdqn", "distributed", "eupg", "mocac", "nsw-q")
#: Legend names, in the order the figures and tables list them.
LABELS = {"distributed": "Distributed MO-CDQN", "mo-cdqn": "MO-CDQN", "eupg": "EUPG", "mocac": "MOCAC",
          "nsw-q": "NSW-Q-learning"}
RESULT_VERSION = 1

TOY_UTILITY = "product"                          # Sec. 5.3.1
DST_UTILITY = "dst-debt:debt=20,deadline=19"     # Sec. 5.3.2 (READING-NOTES items 9-10)
FT3_UTILITY = "product"                          # Sec. 5.3.2, objectives 0, 1, 2


class ReproduceError(ValueError):
    """A bad argument of ``reproduce``; the message names it and what is allowed."""


@dataclass(frozen=True)
class RunSpec:
    """One training run of a sweep: everything :func:`execute` needs, JSON-serialisable."""

    experiment: str
    algo: str
    env: str
    utilities: tuple[str, ...]
    steps: int
    seed: int
    eval_every: int
    eval_episodes: int
    task: dict = field(default_factory=dict)
    #: which learner's / utility's tag names the run (table1's single-policy runs: u1..u5)
    tag: str = ""

    @property
    def run_id(self) -> str:
        tag = f"-{self.tag}" if self.tag else ""
        return f"{self.experiment}/{self.algo}{tag}/seed-{self.seed}"

    def to_json(self) -> dict:
        out = asdict(self)
        out["utilities"] = list(self.utilities)
        return out

    @classmethod
    def from_json(cls, data: dict) -> RunSpec:
        data = dict(data)
        data["utilities"] = tuple(data["utilities"])
        return cls(**data)

    def key(self) -> str:
        """A digest of the spec: a stored result is reused only for exactly this spec."""
        return hashlib.sha256(json.dumps(self.to_json(), sort_keys=True).encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------------------ protocols
#: Budgets per experiment: (full, quick). Steps are environment steps.
PROTOCOLS: dict[str, dict[str, Any]] = {
    # Sec. 5.3.1: 1,250 two-step episodes, the average scalarised return recorded after every episode
    "fig2": {"full": dict(seeds=1, steps=2_500), "quick": dict(seeds=1, steps=2_500)},
    "fig3a": {"full": dict(seeds=5, steps=2_500, eval_every=2, eval_episodes=50),
              "quick": dict(seeds=2, steps=2_500, eval_every=50, eval_episodes=50)},
    # Sec. 5.3.2 DST: MO-CDQN 100k, baselines 200k, evaluation every 1k
    "fig3b": {"full": dict(seeds=5, steps=100_000, baseline_steps=200_000, eval_every=1_000, eval_episodes=5),
              "quick": dict(seeds=2, steps=40_000, baseline_steps=50_000, eval_every=2_500, eval_episodes=5)},
    # Sec. 5.3.2 Fruit-Tree: MO-CDQN 500k, baselines 1M, evaluation every 5k over 100 episodes, 11 seeds
    "fig3c": {"full": dict(seeds=11, steps=500_000, baseline_steps=1_000_000, eval_every=5_000, eval_episodes=100),
              "quick": dict(seeds=2, steps=40_000, baseline_steps=40_000, eval_every=2_500, eval_episodes=20)},
    # Sec. 5.3.3: single-policy 500k per utility, distributed 500k in all, on-policy baselines 1M, 5 repeats
    "table1": {"full": dict(seeds=5, steps=500_000, baseline_steps=1_000_000, eval_every=5_000, eval_episodes=10),
               "quick": dict(seeds=1, steps=25_000, baseline_steps=25_000, eval_every=5_000, eval_episodes=10)},
}


def plan(experiment: str, *, seeds: int | None = None, quick: bool = False) -> list[RunSpec]:
    """The runs of one experiment (or of ``"all"``) under the paper's protocol, or scaled down."""
    if experiment == "all":
        return [r for e in EXPERIMENTS for r in plan(e, seeds=seeds, quick=quick)]
    if experiment not in PROTOCOLS:
        raise ReproduceError(f"experiment: unknown {experiment!r}; allowed: {', '.join(EXPERIMENTS)}, all")
    if seeds is not None and (isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= 100):
        raise ReproduceError(f"seeds: must be a whole number in [1, 100], got {seeds!r}")
    p = PROTOCOLS[experiment]["quick" if quick else "full"]
    n = seeds or p["seeds"]
    runs: list[RunSpec] = []

    def add(algo, env, utilities, steps, task=None, tag="", eval_every=None, eval_episodes=None):
        for s in range(n):
            runs.append(RunSpec(experiment, algo, env, tuple(utilities), steps, s,
                                eval_every or p.get("eval_every", steps), eval_episodes or p.get("eval_episodes", 50),
                                dict(task or {}), tag))

    if experiment == "fig2":
        add("mo-cdqn", "toy", [TOY_UTILITY], p["steps"], eval_every=p["steps"], eval_episodes=50)
    elif experiment == "fig3a":
        for algo in ("mo-cdqn", "mocac", "eupg", "nsw-q"):
            add(algo, "toy", [TOY_UTILITY], p["steps"])
    elif experiment == "fig3b":
        add("mo-cdqn", "deep-sea-treasure", [DST_UTILITY], p["steps"])
        for algo in ("mocac", "eupg"):
            add(algo, "deep-sea-treasure", [DST_UTILITY], p["baseline_steps"])
    elif experiment == "fig3c":
        task = {"objectives": [0, 1, 2]}
        add("mo-cdqn", "fruit-tree", [FT3_UTILITY], p["steps"], task)
        for algo in ("mocac", "eupg"):
            add(algo, "fruit-tree", [FT3_UTILITY], p["baseline_steps"], task)
    elif experiment == "table1":
        task = {"objectives": [0, 1]}
        add("distributed", "fruit-tree", TABLE1_UTILITIES, p["steps"], task)
        for i, u in enumerate(TABLE1_UTILITIES, start=1):
            add("mo-cdqn", "fruit-tree", [u], p["steps"], task, tag=f"u{i}")
            for algo in ("eupg", "mocac"):
                add(algo, "fruit-tree", [u], p["baseline_steps"], task, tag=f"u{i}")
    return runs


# ------------------------------------------------------------------------------------------- one run
def execute(spec_json: dict) -> dict:
    """Run one spec (in whatever process or Ray worker it lands) and return its result as JSON.

    One torch thread: the sweep runs one run per core. The result holds the learning curve
    (``[{"steps", "learner", "utility", "greedy_esr", "optimum", "fraction"}]``), the final
    evaluation, the greedy first action at the start state, and for MO-CDQN agents on two
    objectives the learned distribution per action at the start state (Figure 2).
    """
    import numpy as np
    import torch

    torch.set_num_threads(1)
    from .config import default_config
    from .envs import make_task
    from .utilities import utility as make_utility

    spec = RunSpec.from_json(spec_json)
    task = make_task(spec.env, **spec.task)
    utilities = [make_utility(u, n_objectives=task.n_objectives) for u in spec.utilities]
    curve: list[dict] = []
    t0 = time.perf_counter()
    start_obs = task.observation(task.initial_state())
    out: dict[str, Any] = {"version": RESULT_VERSION, "spec": spec.to_json(), "key": spec.key()}
    if spec.algo in ("mo-cdqn", "distributed"):
        from .training import train_run

        config = default_config(task.name, eval_every=spec.eval_every, eval_episodes=spec.eval_episodes)

        def on_eval(step, evs):
            for e in evs:
                curve.append({"steps": step, "learner": e.learner, "utility": e.utility, "greedy_esr": e.greedy.esr,
                              "optimum": e.optimum, "fraction": e.fraction_greedy})

        result = train_run(task, utilities, steps=spec.steps, seed=spec.seed, config=config, on_eval=on_eval)
        agent = result.agent
        out["first_action"] = [int(agent.act(start_obs, None, 0, greedy=True, learner=m)) for m in range(agent.n_learners)]
        if task.n_objectives == 2:
            dists = []
            for m in range(agent.n_learners):
                d = agent.return_distribution(start_obs, None, 0, learner=m)
                dists.append({"learner": m, "utility": d.utility.spec, "greedy_action": d.greedy_action,
                              "action_names": list(d.action_names), "objective_names": list(d.objective_names),
                              "axes": [agent.support.axis(j).tolist() for j in range(2)],
                              "grids": [d.marginal(a, (0, 1)).tolist() for a in range(d.probs.shape[0])],
                              "expected_return": d.expected_return.tolist(),
                              "expected_utility": d.expected_utility.tolist()})
            out["distributions"] = dists
    elif spec.algo in ("eupg", "mocac", "nsw-q"):
        from .baselines.common import train_baseline

        def on_row(row):
            curve.append({"steps": row["steps"], "learner": 0, "utility": utilities[0].spec,
                          "greedy_esr": row["greedy_esr"], "optimum": row["optimum"], "fraction": row["fraction"]})

        res = train_baseline(spec.algo, task, utilities[0], spec.steps, spec.seed, on_eval=on_row,
                             eval_every=spec.eval_every, eval_episodes=spec.eval_episodes)
        out["first_action"] = [int(res.policy.act(start_obs, np.zeros(task.n_objectives), 0, greedy=True))]
    else:
        raise ReproduceError(f"algo: unknown {spec.algo!r}; allowed: {', '.join(ALGORITHMS)}")
    out["curve"] = curve
    out["wall_s"] = time.perf_counter() - t0
    out["machine"] = machine()
    return out


def machine() -> dict:
    """Where a run ran, stored with its result: its wall-clock means little without the CPU, and
    float results agree bit for bit only on the same CPU kernels and versions."""
    import os
    import platform

    import torch

    from . import __version__

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "torch_threads": torch.get_num_threads(), "torch": torch.__version__,
            "python": platform.python_version(), "mocdqn": __version__}


# -------------------------------------------------------------------------------------------- sweeps
@dataclass
class SweepReport:
    executed: list[str]
    skipped: list[str]
    failed: dict[str, str]
    outputs: list[Path]
    wall_s: float
    not_started: list[str] = field(default_factory=list)   # left by a drain (SIGUSR1), for the next call
    over_budget: list[str] = field(default_factory=list)   # of those, left because they would not fit the budget


def result_path(out: Path, spec: RunSpec) -> Path:
    return out / "runs" / f"{spec.run_id}.json"


def load_result(out: Path, spec: RunSpec) -> dict | None:
    """The stored result of ``spec``, or None if missing, unreadable or for another spec."""
    path = result_path(out, spec)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("key") != spec.key() or data.get("version") != RESULT_VERSION:
        return None
    return data


def _write_result(out: Path, spec: RunSpec, result: dict) -> None:
    from .checkpoint import atomic_write_bytes

    path = result_path(out, spec)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, (json.dumps(result) + "\n").encode())


def _exit_with_parent(parent: int) -> None:
    """Pool-worker initializer: the worker ends as soon as the sweep's process is gone.

    A worker otherwise outlives a driver killed by a signal it cannot catch (SIGKILL, the
    OOM killer) and keeps its core busy with a run whose result nobody will write.
    """
    import os
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


class _Terminated(SystemExit):
    """SIGTERM, raised in the driver so that the pool's runs in flight are stopped."""


def _raise_terminated(signum, frame) -> None:  # noqa: ARG001 - signal handler signature
    raise _Terminated(128 + signum)


def _feed(running: dict, waiting: Iterator[RunSpec], capacity: int, drain: threading.Event,
          submit: Callable[[RunSpec], Any]) -> None:
    """Submit runs from ``waiting`` until ``capacity`` are in flight (``running``: handle -> spec),
    none once ``drain`` is set: what lets both backends stop between runs."""
    while len(running) < capacity and not drain.is_set():
        s = next(waiting, None)
        if s is None:
            return
        running[submit(s)] = s


def _local_backend(specs: Iterable[RunSpec], jobs: int, drain: threading.Event | None = None
                   ) -> Generator[tuple[RunSpec, dict | BaseException], None, None]:
    """Run ``specs`` in a pool of ``jobs`` worker processes (in this process for one job).

    Runs are handed to the pool one at a time as workers free up, so that once ``drain`` is set
    no further run starts: the ones in flight finish and are yielded, the rest are left for the
    next sweep (``mocdqn reproduce`` sets it on SIGUSR1).
    """
    import multiprocessing as mp
    import os
    import signal
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    drain = drain if drain is not None else threading.Event()
    if jobs == 1:
        for s in specs:
            if drain.is_set():
                return
            try:
                yield s, execute(s.to_json())
            except Exception as exc:  # noqa: BLE001 - reported per run, the sweep goes on
                yield s, exc
        return
    # SIGTERM (kill, a batch system's time limit) takes the same path as Ctrl-C: the runs
    # in flight are stopped; results already written stay, and a restart resumes the rest.
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"),
                                 initializer=_exit_with_parent, initargs=(os.getpid(),)) as pool:
            waiting = iter(specs)
            running: dict = {}

            def fill() -> None:
                _feed(running, waiting, jobs, drain, lambda s: pool.submit(execute, s.to_json()))

            try:
                fill()
                while running:
                    # wake up now and then: a drain requested meanwhile must stop the next submission
                    done, _ = wait(list(running), timeout=1.0, return_when=FIRST_COMPLETED)
                    for fut in done:
                        s = running.pop(fut)
                        exc = fut.exception()
                        yield s, (exc if exc is not None else fut.result())
                    fill()
            except BaseException:
                for proc in list(getattr(pool, "_processes", {}).values()):
                    proc.terminate()  # stop the runs in flight; finished ones are already on disk
                raise
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _ray_backend(specs: Iterable[RunSpec], jobs: int, address: str | None, drain: threading.Event | None = None
                 ) -> Generator[tuple[RunSpec, dict | BaseException], None, None]:
    """Run ``specs`` as Ray tasks of one CPU each, on a local instance of ``jobs`` CPUs or the
    cluster at ``address``.

    As many runs are in flight as there are CPUs (``jobs``, or the cluster's when larger), and the
    next is submitted as one finishes: once ``drain`` is set no further run starts, as on the local
    backend, and the ones in flight finish and are yielded.
    """
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise ReproduceError("backend: 'ray' needs the ray extra: pip install 'mocdqn[ray]'") from exc
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        # one CPU per run: the run itself uses one torch thread
        remote = ray.remote(num_cpus=1, max_retries=0)(execute)
        drain = drain if drain is not None else threading.Event()
        capacity = max(jobs, int(ray.cluster_resources().get("CPU", jobs))) if address else jobs
        waiting = iter(specs)
        pending: dict = {}

        def fill() -> None:
            _feed(pending, waiting, capacity, drain, lambda s: remote.remote(s.to_json()))

        fill()
        while pending:
            # wake up now and then: a drain requested meanwhile must stop the next submission
            done, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
            for ref in done:
                s = pending.pop(ref)
                try:
                    yield s, ray.get(ref)
                except Exception as exc:  # noqa: BLE001
                    yield s, exc
            fill()
    finally:
        if started:
            ray.shutdown()


class WallEstimator:
    """What a run will take, from the stored runs' wall-clock: the median over the stored runs of
    the same algorithm, environment, budget and task, on any utility (the utility hardly changes
    a run's cost, and more runs make the median robust to one slowed by other work on the
    machine); None if there is none. Runs stored later (:meth:`add`) count at once."""

    def __init__(self, specs: Sequence[RunSpec], stored: dict[str, dict | None]):
        self._walls: dict[tuple, list[float]] = {}
        for spec in specs:
            if stored.get(spec.run_id) is not None:
                self.add(spec, float(stored[spec.run_id]["wall_s"]))

    @staticmethod
    def _kind(spec: RunSpec) -> tuple:
        return spec.algo, spec.env, spec.steps, json.dumps(spec.task, sort_keys=True)

    def add(self, spec: RunSpec, wall_s: float) -> None:
        self._walls.setdefault(self._kind(spec), []).append(wall_s)

    def __call__(self, spec: RunSpec) -> float | None:
        w = self._walls.get(self._kind(spec))
        return statistics.median(w) if w else None


#: ``--budget``: a run starts only if this multiple of its estimated wall-clock still fits.
BUDGET_MARGIN = 1.2
_DURATION = re.compile(r"(?:(\d+(?:\.\d+)?)h)?(?:(\d+(?:\.\d+)?)m)?(?:(\d+(?:\.\d+)?)s)?")


def parse_duration(text: str) -> float:
    """Seconds in ``"2h30m"``, ``"90m"``, ``"600s"``, ``"1.5h"`` (a unit is required)."""
    m = _DURATION.fullmatch(text.strip())
    if not text.strip() or m is None or not any(m.groups()):
        raise ReproduceError(f"budget: a duration like 2h30m, 90m or 600s, got {text!r}")
    h, mi, sec = (float(g) if g else 0.0 for g in m.groups())
    total = 3600 * h + 60 * mi + sec
    if total <= 0:
        raise ReproduceError(f"budget: must be more than zero, got {text!r}")
    return total


def _within(todo: Sequence[RunSpec], deadline: float, estimate: WallEstimator, left: list[str]) -> Iterator[RunSpec]:
    """``todo``, asked for one run at a time as a worker frees up: a run whose estimated wall-clock
    (times :data:`BUDGET_MARGIN`) would end after ``deadline`` is left (``left``) and the next is
    tried, so a shorter run can still use the time. A run of a kind never measured is started
    while time is left, none once the deadline has passed."""
    for spec in todo:
        e = estimate(spec)
        if time.monotonic() + BUDGET_MARGIN * (e or 0.0) >= deadline:
            left.append(spec.run_id)
            continue
        yield spec


LOCK_NAME = ".sweep.lock"


@contextlib.contextmanager
def sweep_lock(out: Path) -> Iterator[Callable[[dict[str, float]], None]]:
    """Hold ``out/.sweep.lock`` for one sweep: a second ``mocdqn reproduce`` into the same folder
    is refused at once, naming the one that holds it, instead of running the same runs twice.

    An OS file lock (``flock``): it is released when its process ends, however it ends, so a
    crash or a kill never leaves a stale lock behind. Without ``fcntl`` (Windows) no lock is taken.
    Yields ``publish(running)``: it records the runs in flight (run id -> start, epoch seconds)
    in the lock file, for :func:`sweep_status` (``--list`` shows them).
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield lambda running: None
        return
    import os
    import socket

    path = out / LOCK_NAME
    with open(path, "a+") as f:
        for attempt in range(10):   # `--list` (sweep_status) holds a shared lock for an instant
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError:
                if attempt < 9:
                    time.sleep(0.1)
        else:
            who = _read_status(f)
            by = (f"pid {who['pid']} on {who.get('host', '?')}, since {who.get('started', '?')}"
                  if "pid" in who else "another process")
            raise ReproduceError(f"out: another `mocdqn reproduce` ({by}) is running into {out}; wait for it, "
                                 f"drain it (kill -USR1 <its pid>), or choose another --out") from None
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S %Z")}

        def publish(running: dict[str, float]) -> None:
            f.seek(0)
            f.truncate()
            f.write(json.dumps({**me, "running": running}) + "\n")
            f.flush()

        publish({})
        try:
            yield publish
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def _read_status(f) -> dict:
    f.seek(0)
    try:
        data = json.loads(f.read() or "{}")
    except ValueError:   # caught between the truncate and the write
        return {}
    return data if isinstance(data, dict) else {}


def sweep_status(out: str | Path) -> dict | None:
    """The sweep running into ``out`` right now (``{"pid", "host", "started", "running": {run id:
    start}}``), or None when none holds its lock (a lock file left by an ended sweep says nothing)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    path = Path(out) / LOCK_NAME
    try:
        f = open(path)
    except OSError:
        return None
    with f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return _read_status(f)
        fcntl.flock(f.fileno(), fcntl.LOCK_UN)
        return None


def run_sweep(specs: Sequence[RunSpec], out: str | Path, *, jobs: int = 1, backend: str = "local",
              address: str | None = None, on_result: Callable[[RunSpec, dict], None] | None = None,
              write_reports: bool = True, drain: threading.Event | None = None,
              budget_s: float | None = None) -> SweepReport:
    """Run every spec without a stored result, store each result as it arrives, then write reports.

    ``drain`` (either backend): once set, no further run starts; the runs in flight finish and
    are stored, and the report lists the rest as ``not_started`` (the next call runs them).
    ``budget_s`` (a batch slot's or a session's time): a run starts only if it is expected to
    end within that many seconds of the sweep's start (:class:`WallEstimator`, with
    :data:`BUDGET_MARGIN`); the ones that would not are left, as ``over_budget``.
    """
    if budget_s is not None and (isinstance(budget_s, bool) or not budget_s > 0):
        raise ReproduceError(f"budget: must be more than zero seconds, got {budget_s!r}")
    if backend not in BACKENDS:
        raise ReproduceError(f"backend: unknown {backend!r}; allowed: {', '.join(BACKENDS)}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= 256:
        raise ReproduceError(f"jobs: must be a whole number in [1, 256], got {jobs!r}")
    if address is not None and backend != "ray":
        raise ReproduceError("address: only the ray backend takes an address")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with sweep_lock(out) as publish:
        return _run_sweep(specs, out, jobs, backend, address, on_result, write_reports, drain, budget_s, publish)


def _announced(feed: Iterable[RunSpec], running: dict[str, float], publish) -> Iterator[RunSpec]:
    """``feed``, recording each run as in flight at the moment a backend takes it."""
    for spec in feed:
        running[spec.run_id] = time.time()
        publish(running)
        yield spec


def _run_sweep(specs, out: Path, jobs, backend, address, on_result, write_reports, drain, budget_s,
               publish) -> SweepReport:
    t0 = time.perf_counter()
    stored = {s.run_id: load_result(out, s) for s in specs}
    todo = [s for s in specs if stored[s.run_id] is None]
    skipped = [s.run_id for s in specs if s not in todo]
    executed, failed = [], {}
    over_budget: list[str] = []
    estimate = WallEstimator(specs, stored)
    feed: Sequence[RunSpec] | Iterator[RunSpec] = todo
    if budget_s is not None:
        feed = _within(todo, time.monotonic() + budget_s, estimate, over_budget)
    in_flight: dict[str, float] = {}
    feed = _announced(feed, in_flight, publish)
    stream = _local_backend(feed, jobs, drain) if backend == "local" else _ray_backend(feed, jobs, address, drain)
    try:
        for spec, res in stream:
            in_flight.pop(spec.run_id, None)
            publish(in_flight)
            if isinstance(res, BaseException):
                failed[spec.run_id] = f"{type(res).__name__}: {res}"
                continue
            _write_result(out, spec, res)
            executed.append(spec.run_id)
            estimate.add(spec, float(res["wall_s"]))
            if on_result is not None:
                on_result(spec, res)
    finally:
        stream.close()  # an exception here (Ctrl-C, SIGTERM) stops the backend's runs now, not at exit
    outputs = report(specs, out) if write_reports else []
    finished = set(executed) | set(failed)
    not_started = [s.run_id for s in todo if s.run_id not in finished]
    return SweepReport(executed, skipped, failed, outputs, time.perf_counter() - t0, not_started, over_budget)


# ------------------------------------------------------------------------------------------- reports
def _quantiles(xs: list[float]) -> tuple[float, float, float]:
    xs = sorted(xs)
    if len(xs) == 1:
        return xs[0], xs[0], xs[0]
    q = statistics.quantiles(xs, n=4, method="inclusive")
    return q[0], statistics.median(xs), q[2]


def curve_table(results: list[dict]) -> dict[tuple[str, str], dict[int, list[float]]]:
    """``{(algo, utility): {step: [greedy ESR of every seed]}}``."""
    table: dict[tuple[str, str], dict[int, list[float]]] = {}
    for r in results:
        algo = r["spec"]["algo"]
        for row in r["curve"]:
            table.setdefault((algo, row["utility"]), {}).setdefault(int(row["steps"]), []).append(float(row["greedy_esr"]))
    return table


def _worst_by_step(result: dict) -> dict[int, float]:
    """``{evaluation step: the worst learner's fraction of its optimum}`` of one run, in step order."""
    worst: dict[int, float] = {}
    for row in result["curve"]:
        s = int(row["steps"])
        worst[s] = min(worst.get(s, math.inf), float(row["fraction"]))
    return dict(sorted(worst.items()))


def first_step_at(result: dict, fraction: float = 0.99) -> int | None:
    """The first evaluation step at which every learner of a run is at ``fraction`` of its optimum."""
    return next((s for s, f in _worst_by_step(result).items() if f >= fraction), None)


def _median_first_step(results: list[dict], fraction: float = 0.99) -> int | None:
    """The first step at which the median over seeds of the worst learner's fraction reaches ``fraction``."""
    by_step: dict[int, list[float]] = {}
    for r in results:
        for s, f in _worst_by_step(r).items():
            by_step.setdefault(s, []).append(f)
    n = len(results)
    return next((s for s in sorted(by_step) if len(by_step[s]) == n and statistics.median(by_step[s]) >= fraction), None)


def _write_csv(path: Path, results: list[dict]) -> Path:
    from .checkpoint import atomic_write_bytes

    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["experiment", "algo", "tag", "seed", "steps", "learner", "utility", "greedy_esr", "optimum", "fraction"])
    for r in sorted(results, key=lambda r: (r["spec"]["algo"], r["spec"]["tag"], r["spec"]["seed"])):
        sp = r["spec"]
        for row in r["curve"]:
            w.writerow([sp["experiment"], sp["algo"], sp["tag"], sp["seed"], row["steps"], row["learner"], row["utility"],
                        repr(float(row["greedy_esr"])), repr(float(row["optimum"])), repr(float(row["fraction"]))])
    atomic_write_bytes(path, buf.getvalue().encode())
    return path


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save_figure(fig, stem: Path) -> list[Path]:
    from .checkpoint import atomic_write_bytes

    paths = []
    for ext in ("png", "svg"):
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, dpi=150)
        atomic_write_bytes(stem.with_suffix(f".{ext}"), buf.getvalue())
        paths.append(stem.with_suffix(f".{ext}"))
    return paths


_TITLES = {"fig3a": "(a) toy MO-MDP, product", "fig3b": "(b) Deep-Sea-Treasure, debt 20 / deadline 19",
           "fig3c": "(c) Fruit-Tree, 3 objectives, product"}


def _plot_curves(ax, results: list[dict], title: str) -> None:
    table = curve_table(results)
    optimum = results[0]["curve"][-1]["optimum"] if results[0]["curve"] else None
    for algo in LABELS:
        for (a, _u), by_step in table.items():
            if a != algo:
                continue
            steps = sorted(by_step)
            q = [_quantiles(by_step[s]) for s in steps]
            line, = ax.plot(steps, [m for _, m, _ in q], label=LABELS[algo], lw=1.5)
            ax.fill_between(steps, [lo for lo, _, _ in q], [hi for _, _, hi in q], alpha=0.25, color=line.get_color(), lw=0)
    if optimum is not None:
        ax.axhline(optimum, ls="--", color="black", lw=1, label=f"exact optimum {optimum:.4g}")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("greedy ESR (median, quartiles)")
    ax.legend(fontsize=8)


def report(specs: Sequence[RunSpec], out: str | Path) -> list[Path]:
    """Write each experiment's outputs whose runs are all stored; return the paths written."""
    from .checkpoint import atomic_write_bytes

    out = Path(out)
    written: list[Path] = []
    by_exp: dict[str, list[RunSpec]] = {}
    for s in specs:
        by_exp.setdefault(s.experiment, []).append(s)
    complete: dict[str, list[dict]] = {}
    for exp, ss in by_exp.items():
        results = [load_result(out, s) for s in ss]
        if any(r is None for r in results):
            continue
        complete[exp] = results  # type: ignore[assignment]
        d = out / exp
        d.mkdir(parents=True, exist_ok=True)
        written.append(_write_csv(d / "curves.csv", complete[exp]))
        summary = summarise(exp, complete[exp])
        atomic_write_bytes(d / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())
        written.append(d / "summary.json")
        if exp == "fig2":
            written += _figure2(complete[exp][0], d / "fig2")
        elif exp in _TITLES:
            plt = _plt()
            fig, ax = plt.subplots(figsize=(6, 4))
            _plot_curves(ax, complete[exp], _TITLES[exp])
            fig.tight_layout()
            written += _save_figure(fig, d / exp)
            plt.close(fig)
        elif exp == "table1":
            atomic_write_bytes(d / "table1.md", table1_markdown(complete[exp]).encode())
            written.append(d / "table1.md")
    if complete:
        # and the experiments an earlier sweep into the same folder completed (reproduce fig2, then fig3a ...)
        earlier = {e: _stored_results(out, e) for e in EXPERIMENTS if e not in complete and (out / e / "summary.json").is_file()}
        atomic_write_bytes(out / "results.md", results_markdown({**complete, **{e: r for e, r in earlier.items() if r}}).encode())
        written.append(out / "results.md")
    if all(e in complete for e in _TITLES):
        plt = _plt()
        fig, axes = plt.subplots(1, 3, figsize=(16, 4.2))
        for ax, e in zip(axes, _TITLES):
            _plot_curves(ax, complete[e], _TITLES[e])
        fig.tight_layout()
        written += _save_figure(fig, out / "fig3")
        plt.close(fig)
    return written


def _stored_results(out: Path, experiment: str) -> list[dict]:
    """Every readable result stored under ``OUT/runs/<experiment>``."""
    found = []
    for path in sorted((out / "runs" / experiment).rglob("*.json")):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and data.get("version") == RESULT_VERSION:
            found.append(data)
    return found


def summarise(exp: str, results: list[dict]) -> dict:
    """Per algorithm (and utility): final greedy ESR median/quartiles, fraction of optimum,
    steps at which the median first reached 0.99, first actions, wall-clock."""
    from .oracle import fraction_of_optimum

    groups: dict[tuple[str, str], list[dict]] = {}
    for r in results:
        groups.setdefault((r["spec"]["algo"], r["spec"]["tag"]), []).append(r)
    rows = []
    order = list(LABELS)
    for (algo, tag), rs in sorted(groups.items(), key=lambda kv: (order.index(kv[0][0]) if kv[0][0] in order else 99, kv[0][1])):
        last = max(int(row["steps"]) for row in rs[0]["curve"])
        finals: dict[str, list[float]] = {}
        optimum: dict[str, float] = {}
        for r in rs:
            for row in r["curve"]:
                if int(row["steps"]) == last:
                    finals.setdefault(row["utility"], []).append(float(row["greedy_esr"]))
                    optimum[row["utility"]] = float(row["optimum"])
        per_u = {}
        for u, xs in finals.items():
            lo, med, hi = _quantiles(xs)
            per_u[u] = {"optimum": optimum[u], "median": med, "q1": lo, "q3": hi,
                        "median_fraction": fraction_of_optimum(med, optimum[u]), "seeds": len(xs)}
        rows.append({"algo": algo, "label": LABELS.get(algo, algo), "tag": tag, "steps": last, "utilities": per_u,
                     "first_step_median_at_099": _median_first_step(rs),
                     "first_step_at_099_per_seed": [first_step_at(r) for r in sorted(rs, key=lambda r: r["spec"]["seed"])],
                     "first_actions": [r["first_action"] for r in sorted(rs, key=lambda r: r["spec"]["seed"])],
                     "wall_s": [round(r["wall_s"], 1) for r in sorted(rs, key=lambda r: r["spec"]["seed"])]})
    return {"experiment": exp, "groups": rows}


_EXPERIMENT_NAMES = {"fig2": "Figure 2: toy MO-MDP, learned distributions at s0",
                     "fig3a": "Figure 3a: toy MO-MDP, product", "fig3b": "Figure 3b: Deep-Sea-Treasure, debt 20 / deadline 19",
                     "fig3c": "Figure 3c: Fruit-Tree, 3 objectives, product", "table1": "Table 1: Fruit-Tree, 2 objectives, u1..u5"}


def _fmt_step(s: int | None) -> str:
    return "not reached" if s is None else f"{s:,}"


def _fmt_k(s: int) -> str:
    return f"{s // 1000}k" if s % 1000 == 0 else f"{s:,}"


def run_progress(spec: RunSpec, result: dict, fraction: float = 0.99) -> dict:
    """One stored run at a glance, for a sweep still in progress: the final fraction of the
    exact optimum per learner, the first evaluation with every learner at ``fraction``
    (``reached``), the step from which no evaluation fell below it again (``settled``, None if
    the last one is below) and the wall-clock."""
    worst = _worst_by_step(result)
    last = max(worst, default=None)
    final = {row["utility"]: float(row["fraction"]) for row in result["curve"] if int(row["steps"]) == last}
    settled = None
    for s in reversed(worst):
        if worst[s] < fraction:
            break
        settled = s
    return {"run": spec.run_id, "steps": spec.steps, "shared": spec.algo == "distributed",
            "final": [(u, final[u]) for u in spec.utilities if u in final],
            "reached": next((s for s, f in worst.items() if f >= fraction), None), "settled": settled,
            "wall_s": float(result["wall_s"])}


class ProgressWords(NamedTuple):
    final: str     # "u1 only: 0.8074", or one fraction per learner
    reached: str   # "15k (and never below after)", "first at 5k, but below 0.99 at the end", "never"


def describe_progress(p: dict) -> ProgressWords:
    """``run_progress``'s final fractions and when 0.99 was reached, as words."""
    if len(p["final"]) == 1:
        u, f = p["final"][0]
        name = f"u{TABLE1_UTILITIES.index(u) + 1}" if p["run"].startswith("table1/") and u in TABLE1_UTILITIES else u
        final = f"{name} only: {f:.4f}" if p["run"].startswith("table1/") else f"{f:.4f}"
    else:
        final = ", ".join(f"{f:.4f}" for _, f in p["final"]) or "no evaluation"
    reached, settled = p["reached"], p["settled"]
    if reached is None:
        when = "never"
    elif settled == reached:
        when = f"{_fmt_k(reached)} (and never below after)"
    elif settled is not None:
        when = f"first at {_fmt_k(reached)}, for good from {_fmt_k(settled)}"
    else:
        when = f"first at {_fmt_k(reached)}, but below 0.99 at the end"
    return ProgressWords(final, when)


def progress_markdown(specs: Sequence[RunSpec], stored: dict[str, dict | None]) -> str:
    """The stored runs of a sweep in progress as a Markdown table (``mocdqn reproduce ... --list
    --markdown``): per run its budget, final fractions of the exact optimum, when every learner
    first reached 0.99 of it, and its wall-clock."""
    lines = ["| run | steps | final fraction of the exact optimum | every learner >= 0.99 from | wall-clock |",
             "|---|---|---|---|---|"]
    for s in specs:
        if stored.get(s.run_id) is None:
            continue
        p = run_progress(s, stored[s.run_id])
        final, when = describe_progress(p)
        lines.append(f"| `{p['run']}` | {p['steps']:,}{' shared' if p['shared'] else ''} | {final} | {when} "
                     f"| {p['wall_s']:,.0f} s |")
    return "\n".join(lines) + "\n"


def results_markdown(complete: dict[str, list[dict]]) -> str:
    """One Markdown report of every complete experiment: per algorithm (and utility) the budget,
    the final greedy ESR (median and quartiles over seeds) against the exact optimum, when the
    median first reached 0.99 of it, each seed's first greedy action and wall-clock."""
    lines = ["# mocdqn reproduce: results", ""]
    for exp in EXPERIMENTS:
        if exp not in complete:
            continue
        lines += [f"## {_EXPERIMENT_NAMES[exp]}", ""]
        if exp == "table1":
            lines += [table1_markdown(complete[exp]), "Steps at which each run first had every learner at 0.99 "
                      "of its optimum:", ""]
        lines += ["| algorithm | utility | steps | final greedy ESR, median [q1, q3] | exact optimum | fraction "
                  "| median first at 0.99 | per seed first at 0.99 | first action per seed | wall-clock per seed (s) |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for g in summarise(exp, complete[exp])["groups"]:
            for u, row in g["utilities"].items():
                seeds = ", ".join(_fmt_step(x) for x in g["first_step_at_099_per_seed"])
                actions = ", ".join("/".join(str(a) for a in fa) for fa in g["first_actions"])
                wall = ", ".join(f"{w:.0f}" for w in g["wall_s"])
                lines.append(f"| {g['label']} | `{u}` | {g['steps']:,} | {row['median']:.4f} [{row['q1']:.4f}, "
                             f"{row['q3']:.4f}] | {row['optimum']:.4f} | {row['median_fraction']:.3f} | "
                             f"{_fmt_step(g['first_step_median_at_099'])} | {seeds} | {actions} | {wall} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def table1_markdown(results: list[dict], seeds_planned: int | None = None) -> str:
    """Table 1: one row per utility, the exact optimum, and per algorithm the median final
    greedy ESR over seeds with its fraction of the optimum (from :func:`summarise`).

    With ``seeds_planned`` (a sweep in progress), a cell over fewer seeds says how many it has."""
    cell: dict[tuple[str, str], dict] = {}
    optimum: dict[str, float] = {}
    steps: dict[str, int] = {}
    seeds: dict[str, int] = {}
    for g in summarise("table1", results)["groups"]:
        steps[g["algo"]] = g["steps"]
        for u, row in g["utilities"].items():
            cell[(g["algo"], u)] = row
            optimum[u] = row["optimum"]
            seeds[g["algo"]] = max(seeds.get(g["algo"], 0), row["seeds"])
    algos = [a for a in ("distributed", "mo-cdqn", "eupg", "mocac") if a in steps]
    head = "| utility | exact optimum | " + " | ".join(
        f"{LABELS[a]} ({steps[a]:,} steps{' in all' if a == 'distributed' else ''})" for a in algos) + " |"
    lines = [head, "|" + "---|" * (2 + len(algos))]
    for i, u in enumerate(TABLE1_UTILITIES, start=1):
        cells = [f"u{i} `{u}`", f"{optimum[u]:.4f}" if u in optimum else "-"]
        for a in algos:
            row = cell.get((a, u))
            part = (f"; {row['seeds']} of {seeds_planned} seeds" if row is not None and seeds_planned
                    and row["seeds"] < seeds_planned else "")
            cells.append("-" if row is None else f"{row['median']:.4f} ({row['median_fraction']:.3f}{part})")
        lines.append("| " + " | ".join(cells) + " |")
    n = f"{seeds_planned} planned per cell" if seeds_planned else ", ".join(f"{LABELS[a]} {seeds[a]}" for a in algos)
    lines += ["", f"Median over seeds ({n}) of the final greedy ESR on Fruit-Tree depth 7, objectives 0 and 1, "
                  "gamma 0.99; in brackets the fraction of the exact optimum (1 = optimal)"
                  + ("; a dash: no seed stored yet." if seeds_planned else ".")]
    return "\n".join(lines) + "\n"


def _figure2(result: dict, stem: Path) -> list[Path]:
    """The paper's Figure 2 from a stored run: one heatmap per action at the start state."""
    plt = _plt()
    import numpy as np

    d = result["distributions"][0]
    ys, xs = (np.asarray(a) for a in d["axes"])
    dy = ys[1] - ys[0] if len(ys) > 1 else 1.0
    dx = xs[1] - xs[0] if len(xs) > 1 else 1.0
    n = len(d["grids"])
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.8), squeeze=False)
    for a, ax in enumerate(axes[0]):
        grid = np.asarray(d["grids"][a])
        # each cell spans [atom, atom + spacing[ on both axes, as the paper describes its squares
        mesh = ax.pcolormesh(np.append(xs, xs[-1] + dx), np.append(ys, ys[-1] + dy), grid, cmap="viridis",
                             vmin=0.0, vmax=max(1e-9, float(grid.max())), shading="flat")
        fig.colorbar(mesh, ax=ax, label="probability")
        er = ", ".join(f"{v:.2f}" for v in d["expected_return"][a])
        mark = " (ESR-greedy)" if a == d["greedy_action"] else ""
        ax.set_title(f"{d['action_names'][a]}{mark}\nE[Z]=({er}), E[u]={d['expected_utility'][a]:.2f}", fontsize=9)
        ax.set_xlabel(f"return: {d['objective_names'][1]}")
        ax.set_ylabel(f"return: {d['objective_names'][0]}")
    fig.suptitle(f"toy MO-MDP: learned Z(s0, a), utility {d['utility']} (seed {result['spec']['seed']})", fontsize=10)
    fig.tight_layout()
    paths = _save_figure(fig, stem)
    plt.close(fig)
    return paths
