"""``mocdqn reproduce``: the paper's experiments (Sec. 5.3) as resumable sweeps of independent runs.

    mocdqn reproduce table1 --seeds 5 --jobs 2 --out results
    mocdqn reproduce all --quick                       # about ten minutes on two cores
    mocdqn reproduce fig3c --backend ray --address auto

An experiment is a list of :class:`RunSpec` (one algorithm, task, utility set, budget and
seed each; :func:`plan`). A run is a pure function of its spec (:func:`execute`), so the
same sweep runs in a local process pool or as Ray tasks, and its result is written by the
driver, atomically, to ``OUT/runs/<run id>.json`` as soon as it arrives (:mod:`.store`). A
restarted sweep skips every run whose result file exists for the same spec: an interrupted
sweep restarts only the unfinished runs. When an experiment's runs are all present,
:func:`mocdqn.experiments.report.report` writes its outputs.

Every score is the greedy policy's ESR on a fresh environment, judged against the exact
optimum of its utility (:mod:`mocdqn.exact.oracle`), never against the paper's numbers.
"""
from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import platform
import re
import signal
import socket
import statistics
import threading
import time
from collections.abc import Callable, Generator, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from filelock import FileLock, Timeout

from ..algorithms import ALGORITHMS
from ..envs import make_task
from ..io.files import atomic_write_bytes
from ..learn.agent import Agent
from ..training import train_algorithm
from ..utilities import utility as make_utility
from ..version import __version__
from .protocols import BACKENDS, ReproduceError, RunSpec
from .store import RESULT_VERSION, load_result, write_result


# ------------------------------------------------------------------------------------------- one run
def execute(spec_json: dict) -> dict:
    """Run one spec (in whatever process or Ray worker it lands) and return its result as JSON.

    One torch thread: the sweep runs one run per core. The result holds the learning curve
    (``[{"steps", "learner", "utility", "greedy_esr", "optimum", "fraction"}]``), the final
    evaluation, the greedy first action at the start state, and for MO-CDQN agents on two
    objectives the learned distribution per action at the start state (Figure 2).
    """
    torch.set_num_threads(1)
    spec = RunSpec.from_json(spec_json)
    task = make_task(spec.env, **spec.task)
    utilities = [make_utility(u, n_objectives=task.n_objectives) for u in spec.utilities]
    t0 = time.perf_counter()
    start_obs = task.observation(task.initial_state())
    out: dict[str, Any] = {"version": RESULT_VERSION, "spec": spec.to_json(), "key": spec.key()}
    if spec.algo not in ALGORITHMS:
        raise ReproduceError(f"algo: unknown {spec.algo!r}; allowed: {', '.join(ALGORITHMS)}")
    result = train_algorithm(spec.algo, task, utilities, steps=spec.steps, seed=spec.seed, eval_every=spec.eval_every,
                             eval_episodes=spec.eval_episodes, config=spec.config)
    policy = result.policy
    out["first_action"] = [int(policy.act(start_obs, np.zeros(task.n_objectives), 0, greedy=True, learner=m))
                           for m in range(policy.n_learners)]
    if isinstance(policy, Agent) and task.n_objectives == 2:
        dists = []
        for m in range(policy.n_learners):
            d = policy.return_distribution(start_obs, None, 0, learner=m)
            dists.append({"learner": m, "utility": d.utility.spec, "greedy_action": d.greedy_action,
                          "action_names": list(d.action_names), "objective_names": list(d.objective_names),
                          "axes": [policy.support.axis(j).tolist() for j in range(2)],
                          "grids": [d.marginal(a, (0, 1)).tolist() for a in range(d.probs.shape[0])],
                          "expected_return": d.expected_return.tolist(),
                          "expected_utility": d.expected_utility.tolist()})
        out["distributions"] = dists
    out["curve"] = [e.curve_row() for e in result.history]
    out["wall_s"] = time.perf_counter() - t0
    out["machine"] = machine()
    return out


def machine() -> dict:
    """Where a run ran, stored with its result: its wall-clock means little without the CPU, and
    float results agree bit for bit only on the same CPU kernels and versions."""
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
    wall_s: float
    not_started: list[str] = field(default_factory=list)   # left by a drain (SIGUSR1), for the next call
    over_budget: list[str] = field(default_factory=list)   # of those, left because they would not fit the budget


def _exit_with_parent(parent: int) -> None:
    """Pool-worker initializer: the worker ends as soon as the sweep's process is gone.

    A worker otherwise outlives a driver killed by a signal it cannot catch (SIGKILL, the
    OOM killer) and keeps its core busy with a run whose result nobody will write.
    """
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
STATUS_NAME = ".sweep.json"


@contextlib.contextmanager
def sweep_lock(out: Path) -> Iterator[Callable[[dict[str, float]], None]]:
    """Hold ``out/.sweep.lock`` for one sweep: a second ``mocdqn reproduce`` into the same folder
    is refused at once, naming the one that holds it, instead of running the same runs twice.

    An OS file lock (``filelock``): it is released when its process ends, however it ends, so a
    crash or a kill never leaves a stale lock behind. Yields ``publish(running)``: it records who
    holds the lock and the runs in flight (run id -> start, epoch seconds) in ``out/.sweep.json``,
    for :func:`sweep_status` (``--list`` shows them).
    """
    lock = FileLock(out / LOCK_NAME)
    try:
        lock.acquire(timeout=1.0)   # `--list` (sweep_status) holds it for an instant
    except Timeout:
        who = _read_status(out)
        by = (f"pid {who['pid']} on {who.get('host', '?')}, since {who.get('started', '?')}"
              if "pid" in who else "another process")
        raise ReproduceError(f"out: another `mocdqn reproduce` ({by}) is running into {out}; wait for it, "
                             f"drain it (kill -USR1 <its pid>), or choose another --out") from None
    try:
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S %Z")}

        def publish(running: dict[str, float]) -> None:
            atomic_write_bytes(out / STATUS_NAME, (json.dumps({**me, "running": running}) + "\n").encode())

        publish({})
        yield publish
    finally:
        lock.release()


def _read_status(out: Path) -> dict:
    try:
        data = json.loads((out / STATUS_NAME).read_text() or "{}")
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def sweep_status(out: str | Path) -> dict | None:
    """The sweep running into ``out`` right now (``{"pid", "host", "started", "running": {run id:
    start}}``), or None when none holds its lock (a status file left by an ended sweep says nothing)."""
    out = Path(out)
    if not (out / LOCK_NAME).exists():
        return None
    lock = FileLock(out / LOCK_NAME)
    try:
        lock.acquire(timeout=0)
    except Timeout:
        return _read_status(out)
    lock.release()
    return None


def run_sweep(specs: Sequence[RunSpec], out: str | Path, *, jobs: int = 1, backend: str = "local",
              address: str | None = None, on_result: Callable[[RunSpec, dict], None] | None = None,
              drain: threading.Event | None = None, budget_s: float | None = None) -> SweepReport:
    """Run every spec without a stored result and store each result as it arrives (the reports of
    complete experiments are :func:`mocdqn.experiments.report.report`'s job).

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
        return _run_sweep(specs, out, jobs, backend, address, on_result, drain, budget_s, publish)


def _announced(feed: Iterable[RunSpec], running: dict[str, float], publish) -> Iterator[RunSpec]:
    """``feed``, recording each run as in flight at the moment a backend takes it."""
    for spec in feed:
        running[spec.run_id] = time.time()
        publish(running)
        yield spec


def _run_sweep(specs, out: Path, jobs, backend, address, on_result, drain, budget_s, publish) -> SweepReport:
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
            write_result(out, spec, res)
            executed.append(spec.run_id)
            estimate.add(spec, float(res["wall_s"]))
            if on_result is not None:
                on_result(spec, res)
    finally:
        stream.close()  # an exception here (Ctrl-C, SIGTERM) stops the backend's runs now, not at exit
    finished = set(executed) | set(failed)
    not_started = [s.run_id for s in todo if s.run_id not in finished]
    return SweepReport(executed, skipped, failed, time.perf_counter() - t0, not_started, over_budget)
