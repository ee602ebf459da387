"""The training process of a dashboard run (started with the multiprocessing "spawn" context).

Imports only mocdqn (and torch), so that a child starts fast; it talks to the server through a Queue of
``(kind, payload)`` messages: ``progress``, ``eval``, ``done`` or ``error``.

A worker never outlives its server: it watches the server's pid (:func:`exit_with_server`) and, once
that process is gone however it ended (SIGKILL and the OOM killer included), stops at its next pass
with a checkpoint and exits, or exits hard after :data:`EXIT_GRACE_S`. While it trains it holds an
exclusive lock on its folder's ``worker.lock`` (:func:`lock_folder`), released by the kernel however
it ends, so that no second process (a resume started by the next server) writes into the same folder.
"""
from __future__ import annotations

import faulthandler
import fcntl
import math
import os
import signal
import threading
import time
import traceback
from pathlib import Path

import torch

import mocdqn
from mocdqn.core import Support
from mocdqn.io.checkpoint import read_config
from mocdqn.learn.config import Config
from mocdqn.training import train_run

#: after its server is gone, a worker stops at its next pass with a checkpoint, or exits hard this much later
EXIT_GRACE_S = 5.0
#: how often a worker looks whether its server is still there
PARENT_POLL_S = 0.25
#: the exit code of a worker whose server went away
ORPHANED_EXIT = 1
LOCK_NAME = "worker.lock"
#: how long a starting worker waits for another process to release its folder (an earlier server's
#: worker, which ends within EXIT_GRACE_S of that server)
LOCK_WAIT_S = 2 * EXIT_GRACE_S


def evaluation_row(step: int, evals) -> dict:
    rows = []
    for e in evals:
        frac = e.fraction_greedy
        rows.append({"learner": e.learner, "utility": e.utility, "esr": float(e.greedy.esr),
                     "optimum": None if e.optimum is None else float(e.optimum),
                     "ci95": float(e.greedy.ci95) if math.isfinite(e.greedy.ci95) else None,
                     "fraction": float(frac) if frac is not None and math.isfinite(frac) else None})
    return {"steps": int(step), "learners": rows}


def exit_with_server(parent: int, orphaned: threading.Event, grace: float = EXIT_GRACE_S) -> threading.Thread:
    """End this process once ``parent`` (the server that started it) is gone.

    A daemon thread polls ``os.getppid()`` (as the pool workers of :mod:`mocdqn.experiments.runner` do;
    not prctl's PDEATHSIG, which fires when the *thread* that started the child ends, and the server
    starts runs from its request threads). Once the parent has changed it sets ``orphaned`` (training
    stops at its next pass and writes its checkpoint) and ``grace`` seconds later ends the process with
    ``os._exit`` if it is still there: a checkpoint cut short leaves the previous one, written atomically.
    """
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        orphaned.set()
        time.sleep(grace)
        os._exit(ORPHANED_EXIT)

    thread = threading.Thread(target=watch, name="exit-with-server", daemon=True)
    thread.start()
    return thread


def lock_folder(out: Path):
    """An exclusive lock on ``out/worker.lock``: the open file that holds it (closing it or the process
    ending releases it), or None when another process holds it."""
    f = open(out / LOCK_NAME, "a")  # noqa: SIM115 - held open for as long as the lock is
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return None
    return f


def folder_in_use(out: Path) -> bool:
    """Whether a training process (of this server or an earlier one) holds the run folder ``out``."""
    if not (out / LOCK_NAME).is_file():
        return False
    try:
        lock = lock_folder(out)
    except OSError:      # a folder this server cannot write to: its worker will say so itself
        return False
    if lock is None:
        return True
    lock.close()
    return False


def _hold_folder(out: Path, wait: float = LOCK_WAIT_S):
    """The lock of :func:`lock_folder`, waiting up to ``wait`` seconds for another process to release it."""
    deadline = time.monotonic() + wait
    while (lock := lock_folder(out)) is None:
        if time.monotonic() > deadline:
            raise RuntimeError(f"run: another training process still writes into {out} (it holds {LOCK_NAME}); "
                               "resume this run once it has ended")
        time.sleep(0.2)
    return lock


def main(spec: dict, out: str, stop, queue, parent: int | None = None, resume: bool = False) -> None:
    """Train ``spec`` (validated by the server) into ``out``; ``stop`` is a multiprocessing Event.

    ``parent``: the server's pid; once that process is gone this one stops with a checkpoint and ends
    (:func:`exit_with_server`). Every checkpoint holds the trainer's state, so that a failed or cancelled
    run can be resumed; ``resume``: continue from the checkpoint in ``out`` up to ``spec["steps"]``, with
    the hyper-parameters that checkpoint was trained with.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C in the server's terminal is the server's: it sets stop
    orphaned = threading.Event()
    if parent is not None:
        exit_with_server(parent, orphaned)
    if hasattr(signal, "SIGUSR1"):   # `kill -USR1 <pid>` writes where a stuck worker is to <out>/worker-stack.txt
        Path(out).mkdir(parents=True, exist_ok=True)
        stack_file = open(Path(out) / "worker-stack.txt", "w")  # noqa: SIM115 - open for the process's life
        faulthandler.register(signal.SIGUSR1, file=stack_file, all_threads=True)
    try:
        Path(out).mkdir(parents=True, exist_ok=True)
        lock = _hold_folder(Path(out))  # noqa: F841 - held until the process ends
        torch.set_num_threads(1)
        task = mocdqn.make_task(spec["env"], objectives=spec.get("objectives"), map=spec.get("map"))
        conditioning = spec.get("condition")
        utilities = [] if conditioning else [mocdqn.utility(u, n_objectives=task.n_objectives) for u in spec["utilities"]]
        if resume:    # the run's own hyper-parameters, even where this mocdqn's defaults have changed since
            config = Config.from_json(read_config(out)["config"])
        else:
            config = mocdqn.default_config(task.name, **spec.get("config", {}))
        support = Support(**spec["support"]) if spec.get("support") else None
        total = int(spec["steps"])
        every = max(1, total // 100)
        last = {"n": 0}

        def on_progress(step: int) -> None:
            # about every 1 % of the budget (the loop moves up to n_envs steps at a time), and the end
            if (step // every > last["n"] // every or step == total) and not orphaned.is_set():
                queue.put(("progress", {"steps_done": step, "steps_total": total}))
            last["n"] = step

        def should_stop() -> bool:
            return orphaned.is_set() or stop.is_set()

        def on_eval(step: int, evals) -> None:
            if not orphaned.is_set():
                queue.put(("eval", evaluation_row(step, evals)))

        result = train_run(task, utilities, steps=total, seed=int(spec.get("seed", 0)), config=config,
                           support=support, out=out, algorithm=None if conditioning else spec.get("algorithm"),
                           conditioning=conditioning, resumable=True, resume=resume,
                           should_stop=should_stop, on_eval=on_eval, on_progress=on_progress)
        if orphaned.is_set():
            os._exit(ORPHANED_EXIT)    # its checkpoint is written; nobody reads the queue any more
        queue.put(("done", {"interrupted": bool(result.interrupted), "steps": int(result.agent.steps)}))
    except BaseException as e:  # the server must learn why; the process ends anyway
        if orphaned.is_set():
            os._exit(ORPHANED_EXIT)
        queue.put(("error", f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}"))
