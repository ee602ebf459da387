"""Training runs started from the dashboard: one worker process each, watched by one thread each.

The server process never trains: a run is validated here (before anything is allocated), then
`run_worker.main` trains in a "spawn" child with one torch thread, reporting through a Queue.
A child that dies without saying "done" (e.g. SIGKILL) marks its run failed with the reason; a child
whose server dies (however: SIGKILL included) stops with a checkpoint and ends within seconds
(`run_worker.exit_with_server`). Every checkpoint of a run holds the trainer's state, so that a failed or
cancelled run can be resumed from it, under its id and in its folder, up to its budget (`RunManager.resume`).
"""
from __future__ import annotations

import asyncio
import contextlib
import datetime as _dt
import json
import logging
import math
import multiprocessing as mp
import os
import queue as _queue
import shutil
import signal
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import mocdqn
from mocdqn import algorithms
from mocdqn.core import MAX_ATOMS
from mocdqn.io.checkpoint import CONFIG_NAME, CheckpointError, read_config
from mocdqn.io.files import atomic_write_bytes
from mocdqn.utilities import MAX_FAMILY, UtilityError, condition

from ..errors import from_library
from . import run_worker
from .errors import Busy, Invalid, LimitReached, NotFound, OutsideFolder, Unavailable
from .registry import Registry

ACTIVE = ("queued", "running")
RESUMABLE = ("failed", "cancelled")     # the endings a run can be resumed from (with a checkpoint short of its budget)
RECORD_NAME = "run.json"   # each run's record, beside its logs: runs outlive a server restart
RECORD_VERSION = 1
log = logging.getLogger("mocdqn.app.runs")
CANCEL_GRACE_S = 20.0   # a cancelled worker saves and exits within this, or is terminated


@dataclass
class Run:
    id: str
    spec: dict
    out: Path
    steps_total: int
    created: str
    status: str = "queued"
    steps_done: int = 0
    evaluations: list = field(default_factory=list)
    agent_id: str | None = None
    error: str | None = None
    events: list = field(default_factory=list)        # [(kind, payload)], replayed to every SSE client
    process: object = None
    stop: object = None
    cancel_requested: bool = False
    cancelled_at: float = 0.0
    resume_step: int | None = None      # the step of the checkpoint a resume continues from (an ended, resumable run)
    event_base: int = 0                 # the SSE id of events[0]: the events of earlier attempts, before a resume
    cond: threading.Condition = field(default_factory=threading.Condition)
    listeners: list = field(default_factory=list)      # [(event loop, asyncio.Event)] of the open event streams

    def info(self) -> dict:
        # under the run's lock: a reader never sees half of one change (status "finished" before its agent_id)
        with self.cond:
            return self._info()

    def _info(self) -> dict:
        return {"id": self.id, "status": self.status, "steps_done": self.steps_done, "steps_total": self.steps_total,
                "evaluations": list(self.evaluations), "agent_id": self.agent_id, "error": self.error,
                "created": self.created, "resumable": self.resumable,
                "resume_step": self.resume_step if self.resumable else None}

    @property
    def resumable(self) -> bool:
        """Failed or cancelled with a checkpoint (holding the trainer's state) short of its budget."""
        return self.status in RESUMABLE and self.resume_step is not None

    @contextlib.contextmanager
    def subscribe(self):
        """An `asyncio.Event` of the calling loop, set whenever an event is appended (for the SSE stream)."""
        changed = asyncio.Event()
        listener = (asyncio.get_running_loop(), changed)
        with self.cond:
            self.listeners.append(listener)
        try:
            yield changed
        finally:
            with self.cond:
                self.listeners.remove(listener)

    def notify(self) -> None:
        """Wake every open event stream (called with ``cond`` held, after the event log changed)."""
        for loop, changed in self.listeners:
            try:
                loop.call_soon_threadsafe(changed.set)
            except RuntimeError:    # that stream's loop has closed; its stream unsubscribes as it unwinds
                pass

    @property
    def finished(self) -> bool:
        return self.status not in ACTIVE

    @property
    def ended(self) -> bool:
        """Its worker is gone and the watcher has said so; a cancelled run may still be saving until then."""
        return bool(self.events) and self.events[-1][0] == "done"

    @property
    def pid(self) -> int | None:
        return getattr(self.process, "pid", None)


def build_spec(req: dict, max_steps: int) -> dict:
    """Validate a POST /api/runs body into the worker's spec; raises Invalid naming the field."""
    steps = req["steps"]
    if steps > max_steps:
        raise Invalid("steps", f"steps: at most {max_steps:,} environment steps per run (max_steps), got {steps:,}")
    try:
        task = mocdqn.make_task(req["env"], objectives=req.get("objectives"), map=req.get("map"))
    except mocdqn.TaskError as e:
        raise from_library(e) from None
    d = task.n_objectives
    conditioning = None
    if req.get("condition") is not None:
        if req.get("utility") is not None or req.get("utilities") or req.get("family"):
            raise Invalid("condition", "condition: a conditioned agent learns every utility of its ranges; give "
                                       "condition alone, without utility, utilities or family")
        if req.get("algo") not in (None, "conditioned"):
            raise Invalid("algo", f"algo: condition trains a conditioned MO-CDQN agent, not {req.get('algo')}")
        try:
            conditioning = condition(req["condition"], d)
        except UtilityError as e:
            raise from_library(e, "condition") from None
    elif req.get("algo") == "conditioned":
        raise Invalid("algo", "algo: 'conditioned' needs condition, e.g. 'dst-debt:debt=5..23.7,deadline=10..25'")
    listed = req.get("utilities") or []
    if len(listed) > MAX_FAMILY:        # before parsing them: a 1 MB body holds 100,000 utilities
        raise from_library(algorithms.too_many_learners("utilities", len(listed)), "utilities")
    items = ([("utility", "utility", req["utility"])] if req.get("utility") is not None else []) + \
        [(f"utilities.{k}", "utility", u) for k, u in enumerate(listed)] + \
        ([("family", "family", req["family"])] if req.get("family") else [])
    try:
        utilities = algorithms.gather_utilities(items, d, duplicates_field="utilities")
    except algorithms.FieldError as e:
        raise from_library(e, e.field) from None
    if conditioning is not None:
        utilities, algo = [conditioning.home], "conditioned"
    elif not utilities:
        raise Invalid("utility", "utility: give a utility, utilities [...], a family or a condition, e.g. 'product'")
    else:
        try:
            algo = algorithms.choose(req.get("algo"), len(utilities))
        except algorithms.AlgorithmError as e:
            raise from_library(e) from None
    base = task.default_support()
    values = req.get("values")
    if values is not None and len(values) != d:
        raise Invalid("values", f"values: needs {d} entries (one per objective, a list of atoms or null), got {len(values)}")
    n_atoms = list(req.get("n_atoms") or base["n_atoms"])
    if values is not None and len(n_atoms) == d:     # an axis given by its atoms has as many as it lists
        n_atoms = [len(v) if v is not None else n for v, n in zip(values, n_atoms)]
    if len(n_atoms) != d:
        raise Invalid("n_atoms", f"n_atoms: needs {d} values (one per objective), got {len(n_atoms)}")
    if any(n < 2 for n in n_atoms):
        raise Invalid("n_atoms", f"n_atoms: every objective needs >= 2 atoms, got {n_atoms}")
    total = math.prod(n_atoms)      # checked before anything is allocated
    if total > MAX_ATOMS:
        raise Invalid("n_atoms", f"n_atoms: the joint grid would have {total:,} atoms; allowed at most {MAX_ATOMS:,} "
                                       "(the product over objectives)")
    if total * len(utilities) > MAX_ATOMS:     # every learner has its own output layer of A x K logits
        raise Invalid("n_atoms", f"n_atoms: {len(utilities)} learners x {total:,} joint atoms = "
                                       f"{total * len(utilities):,} network outputs per action; allowed at most "
                                       f"{MAX_ATOMS:,} (fewer atoms or learners)")
    support = {"v_min": req.get("v_min") or base["v_min"], "v_max": req.get("v_max") or base["v_max"], "n_atoms": n_atoms}
    if values is not None:
        # bounds of an axis given by its atoms are its first and last (the request's or the default's give way)
        for key, pick in (("v_min", 0), ("v_max", -1)):
            support[key] = [v[pick] if v is not None else x for v, x in zip(values, support[key])]
        support["values"] = values
    try:
        support = mocdqn.Support(**support, n_objectives=d).to_json()
    except mocdqn.SupportError as e:
        raise from_library(e) from None
    config = {}
    if steps < mocdqn.default_config(task.name).learning_starts * 2:
        # a short demo run still learns something and reports more than once
        config["learning_starts"] = max(1, steps // 5)
    cfg = mocdqn.default_config(task.name, **config)
    if cfg.eval_every > steps:
        config["eval_every"] = max(1, steps // 2)
    return {"env": task.name, "objectives": list(task.objectives), "map": task.map, "steps": int(steps),
            "seed": int(req.get("seed") or 0), "utilities": [u.to_json() for u in utilities],
            "algorithm": algo, "support": support,
            "condition": None if conditioning is None else conditioning.spec,
            "config": config}


def resume_point(out: Path, steps_total: int) -> tuple[int | None, str]:
    """The step the checkpoint in the run folder ``out`` would be resumed from, or None and why not.

    Reads ``config.json`` only (JSON, nothing unpickled) and checks that the trainer state it names
    is there; the worker checks that file's SHA-256 as it loads it.
    """
    if not (out / CONFIG_NAME).is_file():
        return None, "it has no checkpoint to resume from (it stopped before its first evaluation)"
    try:
        cfg = read_config(out)
    except CheckpointError as e:
        return None, f"its checkpoint does not load ({e})"
    steps = cfg.get("steps")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        return None, f"its checkpoint's {CONFIG_NAME} gives no step count"
    if steps >= steps_total:
        return None, f"its checkpoint is already complete ({steps:,} of {steps_total:,} steps)"
    entry = cfg.get("trainer")
    if not isinstance(entry, dict) or not isinstance(entry.get("file"), str):
        return None, (f"its checkpoint (step {steps:,}) holds no trainer state to resume from "
                      "(it was written before dashboard runs saved one); start a new run")
    name = Path(entry["file"]).name     # never a path out of the folder
    if not (out / name).is_file():
        return None, f"the trainer state its checkpoint (step {steps:,}) names, {name}, is missing"
    return steps, ""


class RunManager:
    def __init__(self, registry: Registry, checkpoints_dir: Path, max_concurrent: int, max_steps: int):
        self.registry = registry
        self.root = Path(checkpoints_dir) / "dashboard-runs"
        self.max_concurrent = max_concurrent
        self.max_steps = max_steps
        self._runs: dict[str, Run] = {}
        self._lock = threading.Lock()
        self._ctx = mp.get_context("spawn")
        self._restore()

    # ------------------------------------------------------------------ records
    def _save_record(self, run: Run) -> None:
        """Write the run's record atomically into its folder (a crash leaves the previous one)."""
        data = {"version": RECORD_VERSION, "spec": run.spec, **run.info()}
        try:
            atomic_write_bytes(run.out / RECORD_NAME, (json.dumps(data, indent=1) + "\n").encode())
        except OSError as e:   # a full disk must not take the watcher down: the run itself is unaffected
            log.warning("run %s: could not write its record: %s", run.id, e)

    def _restore(self) -> None:
        """Reload the records of the runs a previous server started. A run that was still training
        when that server stopped is marked failed (its worker went with it); its last checkpoint stays.
        Unreadable records are skipped with a warning, never a failed start."""
        for path in sorted(self.root.glob(f"*/{RECORD_NAME}")):
            try:
                data = json.loads(path.read_text())
                if data.get("version") != RECORD_VERSION or data.get("id") != path.parent.name:
                    raise ValueError("not a run record of this version and folder")
                run = Run(data["id"], data["spec"], path.parent, int(data["steps_total"]), str(data["created"]),
                          status=str(data["status"]), steps_done=int(data["steps_done"]),
                          evaluations=list(data["evaluations"]), error=data.get("error"))
            except (OSError, ValueError, KeyError, TypeError) as e:
                log.warning("%s: skipped, not a readable run record (%s)", path, e)
                continue
            if run.status in ACTIVE:
                run.status = "failed"
                run.error = "run: the server stopped while this run was training; its last checkpoint is kept"
            if run.status == "finished":
                try:
                    run.agent_id = self.registry.register_directory(f"run-{run.id}", run.out, "run",
                                                                    f"dashboard-runs/{run.id}").id
                except Exception as e:  # noqa: BLE001 - a damaged checkpoint: say so in the run
                    run.status, run.error = "failed", f"run: finished, but its checkpoint did not load: {e}"
            self._refresh_resume(run)
            run.events.append(("done", run.info()))
            self._runs[run.id] = run
            if run.status != data["status"]:   # only a changed ending is rewritten: start-up stays read-only
                self._save_record(run)

    # ------------------------------------------------------------------ queries
    def list(self) -> list[Run]:
        with self._lock:
            return list(self._runs.values())

    def get(self, run_id: str) -> Run:
        with self._lock:
            run = self._runs.get(run_id)
        if run is None:
            raise NotFound("run", f"run: unknown run {run_id!r}")
        return run

    def _inside(self, run: Run) -> bool:
        """Whether the run's folder is a folder of the runs directory (not a symbolic link leading out)."""
        try:
            return run.out.resolve().parent == self.root.resolve()
        except (OSError, RuntimeError):
            return False

    def _refresh_resume(self, run: Run) -> str:
        """Set ``run.resume_step`` from its folder (None unless it ended failed or cancelled); returns why
        it cannot be resumed ("" when it can)."""
        if run.status not in RESUMABLE:
            why = f"it is {run.status}"
            step = None
        elif not self._inside(run):
            step, why = None, "its folder leads outside the runs directory (a symbolic link?)"
        else:
            step, why = resume_point(run.out, run.steps_total)
        run.resume_step = step
        return why

    # ------------------------------------------------------------------ control
    def start(self, req: dict) -> Run:
        spec = build_spec(req, self.max_steps)
        with self._lock:
            # a cancelled run counts until its worker has gone: the limit is on training processes
            active = sum(1 for r in self._runs.values() if not r.ended)
            if active >= self.max_concurrent:
                raise LimitReached("runs", f"runs: at most {self.max_concurrent} runs may train at once "
                                            f"(max_concurrent_runs); {active} are running or stopping: wait or cancel one")
            run_id = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%d-%H%M%S-") + uuid.uuid4().hex[:6]
            run = Run(run_id, spec, self.root / run_id, spec["steps"],
                      _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), stop=self._ctx.Event())
            self._runs[run_id] = run       # with its stop Event: a DELETE may come before its worker starts
        self._launch(run)
        return run

    def resume(self, run_id: str) -> Run:
        """Train a failed or cancelled run on from its last checkpoint up to its budget, under the same id
        and in the same folder (its logs truncated to that checkpoint's step and continued). It counts
        towards max_concurrent_runs as a new run does. Raises NotFound, Busy (it is queued, running or
        still stopping, finished, has no checkpoint holding the trainer's state short of its budget, or a
        worker of an earlier server still holds its folder), OutsideFolder or LimitReached."""
        run = self.get(run_id)
        with self._lock:
            if not run.finished:
                raise Busy("run", f"run: {run_id!r} is {run.status}; only a failed or cancelled run can be resumed")
            if not run.ended:
                raise Busy("run", f"run: {run_id!r} is still stopping (its worker is saving a checkpoint); "
                                  "resume it once it has ended (event: done)")
            if run.status == "finished":
                raise Busy("run", f"run: {run_id!r} is finished ({run.steps_done:,} of {run.steps_total:,} steps); "
                                  "there is nothing to resume")
            if not self._inside(run):
                raise OutsideFolder("run", f"run: the folder of {run_id!r} leads outside the runs directory "
                                           "(a symbolic link?); it is not trained into")
            why = self._refresh_resume(run)
            if run.resume_step is None:
                raise Busy("run", f"run: {run_id!r} cannot be resumed: {why}")
            if run_worker.folder_in_use(run.out):
                raise Busy("run", f"run: {run_id!r}: a training process of an earlier server still writes into its "
                                  "folder (it ends within seconds of that server); try again then")
            active = sum(1 for r in self._runs.values() if not r.ended)
            if active >= self.max_concurrent:
                raise LimitReached("runs", f"runs: at most {self.max_concurrent} runs may train at once "
                                            f"(max_concurrent_runs); {active} are running or stopping: wait or cancel one")
            step = run.resume_step
            with run.cond:
                # a new event log, which replays the curve so far: the SSE ids go on from the last attempt's
                run.event_base += len(run.events)
                run.evaluations = [e for e in run.evaluations if int(e.get("steps", 0)) <= step]
                run.events = [("eval", row) for row in run.evaluations]
                run.status, run.error, run.agent_id, run.steps_done, run.resume_step = "queued", None, None, step, None
                run.cancel_requested, run.cancelled_at, run.stop = False, 0.0, self._ctx.Event()
        self._launch(run, resume=True)
        return run

    def _launch(self, run: Run, resume: bool = False) -> None:
        """Start the run's worker (``resume``: from the checkpoint in its folder) and the thread watching it;
        ``run.stop`` is set up already (a cancel before the worker starts stops it at its first pass)."""
        run.out.mkdir(parents=True, exist_ok=True)
        q = self._ctx.Queue()
        # the worker watches this process (the server) and ends with it, however it ends
        run.process = self._ctx.Process(target=run_worker.main, args=(run.spec, str(run.out), run.stop, q),
                                        kwargs={"parent": os.getpid(), "resume": resume},
                                        name=f"mocdqn-run-{run.id}", daemon=True)
        try:
            run.process.start()
        except OSError as e:        # no memory or processes left: say so, do not leave a "running" ghost
            self._set(run, status="failed", error=f"run: could not start a training process ({e})")
            self._refresh_resume(run)
            self._set(run, ("done", run.info()))
            raise Unavailable("runs", f"runs: could not start a training process ({e})") from None
        self._set(run, status="running")
        self._save_record(run)
        threading.Thread(target=self._watch, args=(run, q), name=f"watch-{run.id}", daemon=True).start()

    def cancel_or_delete(self, run_id: str) -> Run:
        """Cancel a queued/running run; delete an ended one: its record, its agent and its folder (logs, checkpoint)."""
        run = self.get(run_id)
        if not run.finished:
            run.cancel_requested = True
            run.cancelled_at = time.monotonic()
            run.stop.set()
            self._set(run, status="cancelled")
            return run
        if not run.ended:
            raise Busy("run", f"run: {run_id!r} is still stopping (its worker is saving a checkpoint); "
                                       "delete it once it has ended (event: done)")
        with self._lock:
            self._runs.pop(run_id, None)
        if run.agent_id is not None:
            self.registry.remove(run.agent_id)
        shutil.rmtree(run.out, ignore_errors=True)
        return run

    def shutdown(self, timeout: float = 5.0) -> None:
        for run in self.list():
            if run.stop is not None and not run.finished:
                run.cancel_requested = True
                run.stop.set()
        for run in self.list():
            p = run.process
            if p is not None and p.is_alive():
                p.join(timeout)
                if p.is_alive():
                    p.terminate()
                    p.join(1.0)

    # ------------------------------------------------------------------ watching
    def _set(self, run: Run, event: tuple | None = None, **changes) -> None:
        with run.cond:
            for k, v in changes.items():
                if k == "status" and run.status == "cancelled" and v == "running":
                    continue
                setattr(run, k, v)
            if event is not None:
                run.events.append(event)
                run.notify()
            run.cond.notify_all()

    def _watch(self, run: Run, q) -> None:
        proc = run.process
        outcome = None
        while outcome is None:
            if run.cancel_requested and run.cancelled_at and time.monotonic() - run.cancelled_at > CANCEL_GRACE_S \
                    and proc.is_alive():
                if hasattr(signal, "SIGUSR1"):
                    os.kill(proc.pid, signal.SIGUSR1)     # leave its stack in worker-stack.txt
                    time.sleep(0.5)
                proc.terminate()      # it had its chance to save a checkpoint and leave
            try:
                kind, payload = q.get(timeout=0.25)
            except _queue.Empty:
                if not proc.is_alive():
                    # drain what it managed to send before dying
                    try:
                        kind, payload = q.get(timeout=0.5)
                    except _queue.Empty:
                        outcome = ("died", _death_reason(proc.exitcode))
                        break
                else:
                    continue
            if kind == "progress":
                self._set(run, ("progress", payload), steps_done=payload["steps_done"])
            elif kind == "eval":
                with run.cond:
                    run.evaluations.append(payload)
                    run.steps_done = max(run.steps_done, int(payload.get("steps", 0)))
                self._save_record(run)   # with each checkpoint: what a crash of the server would leave
                self._set(run, ("eval", payload))
            else:
                outcome = (kind, payload)
        proc.join(5.0)
        if proc.is_alive():           # said "done" but does not exit: do not leave it behind
            proc.terminate()
            proc.join(2.0)
        kind, payload = outcome
        if kind == "done":
            if run.cancel_requested:
                self._set(run, status="cancelled", steps_done=payload["steps"])
            else:
                try:
                    entry = self.registry.register_directory(f"run-{run.id}", run.out, "run",
                                                             f"dashboard-runs/{run.id}")
                    self._set(run, status="finished", steps_done=payload["steps"], agent_id=entry.id)
                except Exception as e:  # noqa: BLE001 - whatever went wrong, say it in the run
                    self._set(run, status="failed", error=f"run: finished, but its checkpoint did not load: {e}")
        elif kind == "error":
            self._set(run, status="failed" if not run.cancel_requested else "cancelled", error=f"run: training failed: {payload}")
        else:
            self._set(run, status="failed" if not run.cancel_requested else "cancelled", error=payload)
        self._refresh_resume(run)
        self._save_record(run)
        self._set(run, ("done", run.info()))


def _death_reason(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"run: the training process was killed ({name}, exit code {code})"
    return f"run: the training process exited with code {code} before finishing"
