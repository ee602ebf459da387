"""The next gradient step's targets computed in a second process (the second core, without the interpreter lock).

:meth:`mocdqn.learn.trainer.Trainer.update_overlapped` computes the next batch's targets while this
step's forward, backward and Adam run. In a second thread the two halves share Python's interpreter
lock, and a target computation is a few dozen small torch calls whose dispatch holds it: measured on
this project's 2-core machine (interleaved blocks of 100 updates, medians of 6), DST 5.18 ms per update
overlapped in a thread, 4.64 in two processes; Fruit-Tree 3 objectives 3.21 and 2.84 (the two
processes slow each other down: this machine's two vCPUs share more than a core's worth of cache and
memory bandwidth). :class:`TargetProcess` runs them in a process of its own:

* a fresh interpreter (``python -c`` calling :func:`main`, not a ``multiprocessing`` child: no
  copy of a process that has used OpenMP, no re-run of the caller's script, allowed inside a daemonic
  process such as a dashboard run);
* one file mapping shared by both (under ``/dev/shm``, removed as soon as both hold it) carries the
  target network's parameters, which the trainer soft-updates in place only after the targets it waits
  for are in, and two slots of targets and network inputs, used in turn;
* the batches go over the process's stdin as raw arrays of a few numeric types (nothing is
  unpickled), the replies are one line each on its stdout;
* the process rebuilds the agent from its JSON description (task, support, utilities, conditioning,
  config) and computes with :func:`mocdqn.learn.targets.one_step_targets`, one torch thread, as the
  thread does: the same numbers.

The trainer compares the first batch's targets with its own and keeps the thread if they differ
(an agent its description does not rebuild, a utility given as a Python function, say).
"""
from __future__ import annotations

import io
import json
import os
import select
import signal
import struct
import subprocess
import sys
import tempfile
import traceback
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..core import Support
from ..core.runtime import tune_allocator
from ..envs import make_task
from ..utilities import condition
from ..utilities import utility as make_utility
from .agent import Agent
from .config import Config
from .network import DistributionNetwork
from .replay import Batch
from .targets import CLIPPED_EVERY, one_step_targets

#: runs shorter than this keep the thread under "auto": the process takes about 2 s to start
AUTO_MIN_STEPS = 5_000

#: the batch fields the targets read, in the order they are sent
FIELDS = ("obs", "accrued", "t", "rewards", "next_obs", "dones", "theta")


def describe(agent) -> dict[str, Any]:
    """What :func:`rebuild` needs to make ``agent`` again in another process (JSON only)."""
    return {
        "task": agent.task.to_json(),
        "support": agent.support.to_json(),
        "utilities": [u.to_json() for u in agent.utilities] if agent.conditioning is None else [],
        "conditioning": None if agent.conditioning is None else agent.conditioning.to_json(),
        "config": agent.config.to_json(),
        "seed": agent.seed,
        "algorithm": agent.algorithm,
    }


def rebuild(desc: dict[str, Any]):
    """The agent of :func:`describe` (fresh weights)."""
    task = make_task(**desc["task"])
    conditioning = None if desc["conditioning"] is None else condition(desc["conditioning"], task.n_objectives)
    utilities = [make_utility(u, n_objectives=task.n_objectives) for u in desc["utilities"]]
    return Agent(task, Support.from_json(desc["support"]), utilities, Config.from_json(desc["config"]),
                 seed=desc["seed"], algorithm=desc["algorithm"], conditioning=conditioning)


class _Layout:
    """Where each tensor lives in the shared file (float32 elements): parameters, then the two slots."""

    def __init__(self, param_shapes: list[tuple[int, ...]], n_learners: int, batch_size: int, n_atoms: int,
                 n_in: int):
        self.param_shapes = [tuple(s) for s in param_shapes]
        self.params = int(sum(int(np.prod(s)) for s in self.param_shapes))
        self.target_shape = (2, n_learners, batch_size, n_atoms)
        self.x_shape = (2, batch_size, n_in)
        self.size = self.params + int(np.prod(self.target_shape)) + int(np.prod(self.x_shape))

    def to_json(self) -> dict:
        return {"param_shapes": [list(s) for s in self.param_shapes], "n_learners": self.target_shape[1],
                "batch_size": self.target_shape[2], "n_atoms": self.target_shape[3], "n_in": self.x_shape[2]}

    def views(self, buf: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor, torch.Tensor]:
        out, at = [], 0
        for shape in self.param_shapes:
            n = int(np.prod(shape))
            out.append(buf[at:at + n].view(shape))
            at += n
        nt = int(np.prod(self.target_shape))
        target = buf[at:at + nt].view(self.target_shape)
        x = buf[at + nt:self.size].view(self.x_shape)
        return out, target, x


#: the array types a batch is made of (anything else is refused: no object arrays cross the pipe)
_DTYPES = ("<f4", "<f8", "<i8", "<i4", "|b1", "|u1")


def _write_array(stream, a: np.ndarray | None) -> None:
    """``a`` as its type, shape and raw bytes (``np.save`` costs about 50 us per array to read back)."""
    if a is None:
        stream.write(struct.pack("<q", -1))
        return
    a = np.ascontiguousarray(a)
    code = a.dtype.str
    if code not in _DTYPES:
        raise ValueError(f"batch: arrays of type {code!r} cannot be sent; allowed: {', '.join(_DTYPES)}")
    stream.write(struct.pack("<qq", _DTYPES.index(code), a.ndim))
    stream.write(struct.pack(f"<{a.ndim}q", *a.shape))
    stream.write(a.tobytes())


def _read_exact(stream, n: int) -> bytes:
    data = stream.read(n)
    if data is None or len(data) != n:
        raise EOFError
    return data


def _read_array(stream) -> np.ndarray | None:
    (kind,) = struct.unpack("<q", _read_exact(stream, 8))
    if kind < 0:
        return None
    if kind >= len(_DTYPES):
        raise ValueError(f"batch: unknown array type {kind}")
    (ndim,) = struct.unpack("<q", _read_exact(stream, 8))
    shape = struct.unpack(f"<{ndim}q", _read_exact(stream, 8 * ndim))
    dtype = np.dtype(_DTYPES[kind])
    count = int(np.prod(shape))
    return np.frombuffer(bytearray(_read_exact(stream, count * dtype.itemsize)), dtype=dtype).reshape(shape)


def main() -> None:
    """The process: rebuild the agent over the shared parameters, then answer batches until stdin closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # Ctrl-C is the trainer's to handle; it closes our stdin
    torch.set_num_threads(1)
    if hasattr(os, "SCHED_BATCH"):
        # woken by each batch, the process must not preempt the trainer on its core (the scheduler's
        # wake-up preemption would put the two halves of a step on one core, the other one idle)
        try:
            os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
        except OSError:
            pass
    tune_allocator()                                    # as the trainer does (no page faults per step)
    stdin = sys.stdin.buffer
    # replies go to a private copy of stdout; anything else printed (a library's banner) goes to stderr
    stdout = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)

    def reply(msg: dict) -> None:
        try:
            stdout.write((json.dumps(msg) + "\n").encode())
            stdout.flush()
        except (BrokenPipeError, OSError):
            os._exit(0)                                  # the trainer is gone: nobody to answer

    try:
        (n,) = struct.unpack("<q", _read_exact(stdin, 8))
        init = json.loads(_read_exact(stdin, n))
        agent = rebuild(init["agent"])
        lay = init["layout"]
        layout = _Layout(lay["param_shapes"], lay["n_learners"], lay["batch_size"], lay["n_atoms"], lay["n_in"])
        buf = torch.from_file(init["path"], shared=True, size=layout.size, dtype=torch.float32)
        params, out_target, out_x = layout.views(buf)
        net = agent.network
        target = DistributionNetwork(net.n_learners, net.n_in, net.n_actions, net.n_atoms, net.hidden)
        for p, shared in zip(target.parameters(), params, strict=True):
            if p.shape != shared.shape:
                raise ValueError(f"shared parameter of shape {tuple(shared.shape)}, the network's {tuple(p.shape)}")
            p.requires_grad_(False)
            p.data = shared                             # the trainer's soft updates land here
        across = agent.config.bootstrap_from == "all"
        answered = 0                                    # batches answered (one in CLIPPED_EVERY counts its clipped mass)
        reply({"ready": True})
    except Exception:                                   # noqa: BLE001 - reported to the trainer
        reply({"error": traceback.format_exc()})
        return
    while True:
        try:
            (slot,) = struct.unpack("<q", _read_exact(stdin, 8))
            fields = {name: _read_array(stdin) for name in FIELDS}
        except (EOFError, OSError, struct.error):
            return
        try:
            B = len(fields["t"])
            batch = Batch(indices=np.zeros(B, dtype=np.int64), actions=np.zeros(B, dtype=np.int64),
                          relabelled=np.zeros(B, dtype=bool), **fields)
            answered += 1
            clipped = torch.zeros(agent.task.n_objectives, 2, dtype=torch.float64) if answered % CLIPPED_EVERY == 1 else None
            with torch.no_grad():
                out_target[slot, :, :B].copy_(one_step_targets(agent, target, batch, across, clipped=clipped))
                out_x[slot, :B].copy_(agent.features(batch.obs, batch.accrued, batch.t, batch.theta))
            reply({"slot": slot, "clipped": None if clipped is None else clipped.tolist()})
        except Exception:                               # noqa: BLE001
            reply({"error": traceback.format_exc()})


def _shared_dir() -> Path:
    shm = Path("/dev/shm")
    return shm if shm.is_dir() and os.access(shm, os.W_OK) else Path(tempfile.gettempdir())


class TargetProcess:
    """A second process that computes one-step targets and network inputs of batches, one at a time.

    Moves ``target_net``'s parameters into the shared file (in place: the same ``Parameter`` objects).
    ``submit(batch)`` sends a batch; ``result()`` waits for its ``(targets [M, B, K], x [B, n_in])``,
    views of the shared file valid until the second ``submit`` after it. Raises :class:`RuntimeError`
    with the process's traceback if it fails.
    """

    def __init__(self, agent, target_net: torch.nn.Module, batch_size: int):
        net = agent.network
        params = list(target_net.parameters())
        if any(p.dtype != torch.float32 for p in params):
            raise ValueError("target network: float32 parameters only")
        self.batch_size = batch_size
        # the targets' width: K atoms, or a particle agent's N * d coordinates (the network's output per action)
        layout = _Layout([tuple(p.shape) for p in params], net.n_learners, batch_size, net.n_atoms, net.n_in)
        path = _shared_dir() / f"mocdqn-targets-{os.getpid()}-{uuid.uuid4().hex}"
        self._proc = None
        try:
            buf = torch.from_file(str(path), shared=True, size=layout.size, dtype=torch.float32)
            views, self._target, self._x = layout.views(buf)
            with torch.no_grad():
                for p, shared in zip(params, views):
                    shared.copy_(p)
                    p.data = shared
            package_parent = str(Path(__file__).resolve().parents[2])
            env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                   "PYTHONPATH": os.pathsep.join(filter(None, [package_parent, os.environ.get("PYTHONPATH")]))}
            self._proc = subprocess.Popen([sys.executable, "-c", "from mocdqn.learn.target_worker import main; main()"],
                                          stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, env=env, close_fds=True)
            init = json.dumps({"agent": describe(agent), "layout": layout.to_json(), "path": str(path)}).encode()
            self._proc.stdin.write(struct.pack("<q", len(init)) + init)
            self._proc.stdin.flush()
        except Exception:
            path.unlink(missing_ok=True)
            self.close()
            raise
        self._path = path
        self._slot = 0
        self._pending: tuple[int, int] | None = None
        self._ready = False

    def ready(self, wait: bool = False) -> bool:
        """Whether the process has rebuilt its agent (without ``wait``: never blocks)."""
        if self._ready:
            return True
        if not wait:
            if not select.select([self._proc.stdout], [], [], 0)[0]:
                return False
        msg = self._recv()
        if not msg.get("ready"):
            raise RuntimeError(f"target process: unexpected reply {msg!r}")
        self._ready = True
        self._path.unlink(missing_ok=True)          # both processes hold the mapping; the name can go
        return True

    def _recv(self) -> dict:
        line = self._proc.stdout.readline() if self._proc is not None else b""
        if not line:
            code = None if self._proc is None else self._proc.poll()
            raise RuntimeError(f"target process: it exited (code {code})")
        msg = json.loads(line)
        if "error" in msg:
            raise RuntimeError(f"target process failed:\n{msg['error']}")
        return msg

    def submit(self, batch: Batch) -> None:
        if self._pending is not None:
            raise RuntimeError("target process: result() of the previous batch was not taken")
        B = len(batch.t)
        if B > self.batch_size:
            raise ValueError(f"batch: at most {self.batch_size} rows, got {B}")
        slot = self._slot
        self._slot = 1 - slot
        stream = io.BytesIO()
        stream.write(struct.pack("<q", slot))
        for name in FIELDS:
            _write_array(stream, getattr(batch, name))
        try:
            self._proc.stdin.write(stream.getvalue())
            self._proc.stdin.flush()
        except (BrokenPipeError, OSError) as e:
            raise RuntimeError(f"target process: it exited (code {self._proc.poll()})") from e
        self._pending = (slot, B)

    def result(self) -> tuple[torch.Tensor, torch.Tensor]:
        if self._pending is None:
            raise RuntimeError("target process: nothing submitted")
        slot, B = self._pending
        self._pending = None
        msg = self._recv()
        if msg.get("slot") != slot:
            raise RuntimeError(f"target process: expected slot {slot}, got {msg!r}")
        #: the batch's target mass off the grid, per objective (below, above)
        self.last_clipped = msg.get("clipped")
        return self._target[slot, :, :B], self._x[slot, :B]

    def close(self) -> None:
        """Stop the process (idempotent). The parameters stay where they are (still valid tensors)."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            proc.stdin.close()
        except OSError:
            pass
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
        proc.stdout.close()
        path = getattr(self, "_path", None)
        if path is not None:
            path.unlink(missing_ok=True)

    def __del__(self):
        try:
            self.close()
        except Exception:                               # noqa: BLE001 - interpreter shutdown
            pass

