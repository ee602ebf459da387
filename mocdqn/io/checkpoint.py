"""Checkpoints: a directory with ``config.json`` and safetensors weights. No pickle, ever.

Layout::

    DIR/config.json                      what the agent is (format, version, task, utilities, support, hyper-parameters, steps)
    DIR/weights-<steps>.safetensors      online network (and target network, for resuming)
    DIR/trainer-<steps>.safetensors      optional: optimiser moments, replay rows and RNG state, so
                                         that ``mocdqn train --resume`` continues the run
    DIR/metrics.jsonl, DIR/eval.csv      training logs (see mocdqn.io.metrics)
    DIR/timeline.safetensors             snapshots of the learned distributions at the start state
                                         during training (see :class:`Timeline`)

Writes are atomic and ordered so that a crash at any instant leaves a loadable
checkpoint: the new weights file is written under a temporary name, flushed and
renamed; only then is ``config.json`` (which names the weights file and its SHA-256)
replaced the same way; the previous weights and trainer files are deleted last, with any
that an interrupted save left unreferenced.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import json
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load as st_load
from safetensors.torch import save as st_save

from ..core import Support, SupportError
from ..envs import TaskError, make_task
from ..learn.agent import Agent, network_dims
from ..learn.config import Config, ConfigError
from ..learn.network import DistributionNetwork
from ..utilities import UtilityError, condition
from ..utilities import utility as make_utility
from ..utilities.utility import python_functions
from ..version import __version__
from .files import atomic_write_bytes

FORMAT = "mocdqn-checkpoint"
FORMAT_VERSION = 1
CONFIG_NAME = "config.json"
TIMELINE_NAME = "timeline.safetensors"
TIMELINE_MAX_BYTES = 64 * 2**20


_ORPHAN = re.compile(r"(weights|trainer)-\d{9}\.safetensors")   # what save() writes, and only that


class CheckpointError(ValueError):
    """A checkpoint cannot be loaded; the message names the file and the reason."""


def save(agent: Agent, directory: str | Path, *, target: DistributionNetwork | None = None,
         extra: dict[str, Any] | None = None,
         trainer_state: tuple[dict[str, torch.Tensor], dict] | None = None) -> Path:
    """Save ``agent`` (and optionally the target network and the trainer's state) to ``directory``.

    Returns the config path. ``trainer_state`` is :meth:`mocdqn.learn.trainer.Trainer.state`.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    trainer_entry = None
    if trainer_state is not None:
        t_tensors, t_meta = trainer_state
        t_blob = st_save(t_tensors, metadata={"format": FORMAT + "-trainer", "version": str(FORMAT_VERSION)})
        trainer_name = f"trainer-{agent.steps:09d}.safetensors"
        atomic_write_bytes(directory / trainer_name, t_blob)
        trainer_entry = {"file": trainer_name, "sha256": hashlib.sha256(t_blob).hexdigest(), **t_meta}
    tensors = {f"online.{k}": v.detach().contiguous().clone() for k, v in agent.network.state_dict().items()}
    if target is not None:
        tensors.update({f"target.{k}": v.detach().contiguous().clone() for k, v in target.state_dict().items()})
    blob = st_save(tensors, metadata={"format": FORMAT, "version": str(FORMAT_VERSION)})
    weights_name = f"weights-{agent.steps:09d}.safetensors"
    atomic_write_bytes(directory / weights_name, blob)
    config = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "mocdqn_version": __version__,
        "saved_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "algorithm": agent.algorithm,
        "task": agent.task.to_json(),
        "objective_names": list(agent.task.objective_names),
        "action_names": list(agent.task.action_names),
        "utilities": [u.to_json() for u in agent.utilities],
        "conditioning": None if agent.conditioning is None else agent.conditioning.to_json(),
        "support": agent.support.to_json(),
        "config": agent.config.to_json(),
        "network": {"n_learners": agent.n_learners, "n_inputs": agent.n_inputs, "n_actions": agent.task.n_actions,
                    "n_atoms": agent.network.n_atoms, "hidden": list(agent.config.hidden)},
        "steps": agent.steps,
        "seed": agent.seed,
        "weights": weights_name,
        "weights_sha256": hashlib.sha256(blob).hexdigest(),
        "metadata": agent.metadata,
    }
    if extra:
        config.update(extra)
    if trainer_entry is not None:
        config["trainer"] = trainer_entry
    atomic_write_bytes(directory / CONFIG_NAME, (json.dumps(config, indent=2) + "\n").encode())
    # only now are the previous weights and trainer files unreferenced; so is anything an
    # interrupted save left behind (files written before a crash kept the config from naming them)
    keep = {weights_name, trainer_entry["file"] if trainer_entry else None}
    for old in directory.iterdir():
        if _ORPHAN.fullmatch(old.name) and old.name not in keep:
            old.unlink(missing_ok=True)
    return directory / CONFIG_NAME


def load_trainer_state(directory: str | Path) -> tuple[dict[str, torch.Tensor], dict]:
    """The trainer state saved with the checkpoint in ``directory`` (tensors, JSON), checked against its SHA-256."""
    directory = Path(directory)
    cfg = read_config(directory)
    entry = cfg.get("trainer")
    cpath = directory / CONFIG_NAME
    if not isinstance(entry, dict) or "file" not in entry:
        raise CheckpointError(f"{cpath}: has no trainer state to resume from (written by `mocdqn train`, "
                              f"not by an export or the dashboard)")
    tpath = directory / Path(str(entry["file"])).name  # never follow a path out of the directory
    if not tpath.is_file():
        raise CheckpointError(f"{tpath}: trainer state named in config.json is missing")
    blob = tpath.read_bytes()
    if hashlib.sha256(blob).hexdigest() != entry.get("sha256"):
        raise CheckpointError(f"{tpath}: trainer state does not match config.json (SHA-256 differs)")
    try:
        tensors = st_load(blob)
    except (SafetensorError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{tpath}: not a readable safetensors file ({e})") from None
    return tensors, entry


def read_config(directory: str | Path) -> dict:
    """Parse and validate ``config.json`` (without loading weights)."""
    directory = Path(directory)
    path = directory / CONFIG_NAME
    if not directory.is_dir():
        raise CheckpointError(f"{directory}: not a checkpoint directory (it does not exist or is not a directory)")
    if not path.is_file():
        raise CheckpointError(f"{path}: missing; a checkpoint directory holds config.json and a weights file")
    try:
        config = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise CheckpointError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a mocdqn checkpoint (format should be {FORMAT!r})")
    version = config.get("version")
    if not isinstance(version, int):
        raise CheckpointError(f"{path}: 'version' must be an integer, got {version!r}")
    if version > FORMAT_VERSION:
        raise CheckpointError(f"{path}: checkpoint format version {version} is newer than this mocdqn "
                              f"({__version__}) reads (<= {FORMAT_VERSION}); upgrade mocdqn")
    for key in ("task", "utilities", "support", "config", "weights", "network"):
        if key not in config:
            raise CheckpointError(f"{path}: missing field {key!r}")
    return config


def load(directory: str | Path, *, utilities: Mapping[str, Callable] | None = None) -> Agent:
    """Load an agent from a checkpoint directory written by :func:`save`.

    ``utilities``: ``{"python:<name>": fn}``, the Python functions of an agent trained with utilities given
    as functions (config.json records only their names; no code is imported from a file): each is
    checked again and takes its recorded name. Without it such a checkpoint is refused, naming the function.
    """
    agent, _ = load_with_target(directory, utilities=utilities)
    return agent


def load_with_target(directory: str | Path, *, utilities: Mapping[str, Callable] | None = None
                     ) -> tuple[Agent, DistributionNetwork | None]:
    """Load the agent and, when the checkpoint has it, the target network (for resuming); ``utilities``: as
    :func:`load`."""
    directory = Path(directory)
    functions = python_functions(utilities, "utilities")
    cfg = read_config(directory)
    cpath = directory / CONFIG_NAME
    try:
        task = make_task(**cfg["task"])
        support = Support.from_json(cfg["support"])
        utilities = [make_utility(u, n_objectives=task.n_objectives, functions=functions) for u in cfg["utilities"]]
        config = Config.from_json(cfg["config"])
        conditioning = None if cfg.get("conditioning") is None else condition(cfg["conditioning"], task.n_objectives)
    except (TaskError, SupportError, UtilityError, ConfigError, TypeError) as e:
        raise CheckpointError(f"{cpath}: {e}") from None
    weights_name = Path(str(cfg["weights"])).name  # never follow a path out of the directory
    wpath = directory / weights_name
    if not wpath.is_file():
        raise CheckpointError(f"{wpath}: weights file named in config.json is missing")
    blob = wpath.read_bytes()
    expected_sha = cfg.get("weights_sha256")
    if expected_sha and hashlib.sha256(blob).hexdigest() != expected_sha:
        raise CheckpointError(f"{wpath}: weights do not match config.json (SHA-256 differs: truncated, corrupted or replaced)")
    try:
        tensors = st_load(blob)
    except (SafetensorError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{wpath}: not a readable safetensors file ({e})") from None
    dims = network_dims(task, support, len(utilities), config, conditioning)
    net_cfg = cfg["network"]
    if not isinstance(net_cfg, dict):
        raise CheckpointError(f"{cpath}: 'network' must be an object, got {type(net_cfg).__name__}")
    implied = {"n_learners": dims["n_learners"], "n_inputs": dims["n_in"], "n_actions": dims["n_actions"],
               "n_atoms": dims["n_atoms"], "hidden": list(dims["hidden"])}
    for key, value in implied.items():
        if net_cfg.get(key) != value:
            raise CheckpointError(f"{cpath}: network.{key} is {net_cfg.get(key)!r} but the task/support/config imply {value!r}")
    online = {k[len("online."):]: v for k, v in tensors.items() if k.startswith("online.")}
    target_sd = {k[len("target."):]: v for k, v in tensors.items() if k.startswith("target.")}
    # Shapes only (the meta device allocates nothing): a config.json that does not match its weights
    # is refused before a network of the size it claims is built, however large that is.
    with torch.device("meta"):
        shapes = DistributionNetwork(**dims).state_dict()
    _check_state(shapes, online, wpath)
    if target_sd:
        _check_state(shapes, target_sd, wpath)
    try:
        agent = Agent(task, support, [] if conditioning is not None else utilities, config, seed=int(cfg.get("seed", 0)),
                      steps=int(cfg.get("steps", 0)), algorithm=cfg.get("algorithm"), metadata=cfg.get("metadata"),
                      conditioning=conditioning)
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"{cpath}: {e}") from None
    agent.network.load_state_dict(online)
    target = None
    if target_sd:
        target = DistributionNetwork(**dims)
        target.load_state_dict(target_sd)
    return agent, target


def _check_state(own: dict[str, torch.Tensor], state: dict[str, torch.Tensor], wpath: Path) -> None:
    """``state`` (from the weights file) has exactly the tensors ``own`` has, of the same shapes, all finite."""
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    if missing or unexpected:
        raise CheckpointError(f"{wpath}: tensors do not match config.json (missing {missing[:3]}, unexpected {unexpected[:3]})")
    for k, v in state.items():
        if tuple(v.shape) != tuple(own[k].shape):
            raise CheckpointError(f"{wpath}: tensor {k} has shape {tuple(v.shape)}, config.json implies {tuple(own[k].shape)}")
        if not torch.isfinite(v).all():
            raise CheckpointError(f"{wpath}: tensor {k} holds non-finite values")


# --------------------------------------------------------------------------- timeline
@dataclass(frozen=True)
class Timeline:
    """Snapshots of every learner's learned distributions at one decision point during training.

    ``probs[s, m, a]`` is learner ``m``'s distribution of action ``a`` at ``(state, accrued, t)``
    after ``steps[s]`` environment steps (stored as float16: a snapshot is for looking at, not
    for resuming). A particle agent's timeline holds its points instead, ``particles[s, m, a]``
    ``[N, d]`` (``probs`` None: binned on the agent's support by whoever draws them).
    """

    steps: np.ndarray        # [S] int64
    probs: np.ndarray | None  # [S, M, A, K] float32
    state: tuple
    accrued: list
    t: int
    particles: np.ndarray | None = None   # [S, M, A, N, d] float32

    @property
    def snapshots(self) -> np.ndarray:
        """What was stored per snapshot: ``probs``, or a particle agent's ``particles``."""
        return self.probs if self.particles is None else self.particles


def timeline_snapshot(agent: Agent, state: Any = None, accrued=None, t: int = 0) -> np.ndarray:
    """``[M, A, K]`` float32: every learner's distributions at ``state`` (default: the start state); a
    particle agent's points ``[M, A, N, d]``."""
    task = agent.task
    state = task.initial_state() if state is None else state
    obs = np.asarray(task.observation(state))[None]
    acc = np.zeros((1, task.n_objectives), dtype=np.float32) if accrued is None else np.asarray(accrued, np.float32)[None]
    with torch.no_grad():
        x = agent.features(obs, acc, np.array([t]))
        p = agent.points(x) if agent.particle_based else agent.probs(x)  # [M, 1, A, N, d] or [M, 1, A, K]
    return p[:, 0].numpy().astype(np.float32)


def save_timeline(directory: str | Path, steps: list[int], snapshots: list[np.ndarray], state: Any,
                  accrued=None, t: int = 0) -> Path:
    """Write (atomically, replacing) the timeline of ``snapshots`` (each ``[M, A, K]``, or a particle agent's
    ``[M, A, N, d]``) taken at ``steps``."""
    directory = Path(directory)
    stacked = np.stack(snapshots)
    tensors = {"steps": torch.as_tensor(np.asarray(steps, dtype=np.int64)),
               "particles" if stacked.ndim == 5 else "probs": torch.as_tensor(stacked.astype(np.float16))}
    meta = {"format": FORMAT + "-timeline", "version": str(FORMAT_VERSION),
            "state": json.dumps(list(state) if isinstance(state, (tuple, list)) else state),
            "accrued": json.dumps(None if accrued is None else [float(x) for x in accrued]), "t": str(int(t))}
    path = directory / TIMELINE_NAME
    atomic_write_bytes(path, st_save(tensors, metadata=meta))
    return path


def load_timeline(directory: str | Path) -> Timeline | None:
    """The checkpoint's training timeline, or None when it has none. Raises CheckpointError when
    the file exists but is unreadable."""
    path = Path(directory) / TIMELINE_NAME
    if not path.is_file():
        return None
    if path.stat().st_size > TIMELINE_MAX_BYTES:
        raise CheckpointError(f"{path}: larger than {TIMELINE_MAX_BYTES} bytes; not a mocdqn timeline")
    blob = path.read_bytes()
    try:
        tensors = st_load(blob)
        header_len = int.from_bytes(blob[:8], "little")
        meta = json.loads(blob[8:8 + header_len]).get("__metadata__", {}) or {}
        if meta.get("format") != FORMAT + "-timeline":
            raise ValueError("metadata.format is not a mocdqn timeline")
        steps = tensors["steps"].numpy().astype(np.int64)
        particles = tensors["particles"].float().numpy() if "particles" in tensors else None
        probs = None if particles is not None else tensors["probs"].float().numpy()
        state = json.loads(meta.get("state", "null"))
        accrued = json.loads(meta.get("accrued", "null"))
        t = int(meta.get("t", "0"))
    except (SafetensorError, ValueError, KeyError, RuntimeError, TypeError) as e:
        raise CheckpointError(f"{path}: not a readable mocdqn timeline ({e})") from None
    if particles is not None:
        if particles.ndim != 5 or len(steps) != particles.shape[0] or not np.isfinite(particles).all():
            raise CheckpointError(f"{path}: particles must be finite, [S, M, A, N, d] with S = len(steps), "
                                  f"got {list(particles.shape)}")
    elif probs.ndim != 4 or len(steps) != probs.shape[0]:
        raise CheckpointError(f"{path}: probs must be [S, M, A, K] with S = len(steps), got {list(probs.shape)}")
    return Timeline(steps, probs, tuple(state) if isinstance(state, list) else state, accrued, t, particles)
