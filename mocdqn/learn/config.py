"""Hyper-parameters of MO-CDQN: one frozen dataclass, documented per field.

The field docstrings become the CLI's ``--help``. Per-environment defaults live in each
environment's folder (``mocdqn/envs/<name>/defaults.py``) and are applied by
:func:`default_config`; anything given explicitly overrides them.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from ..envs import environment, environment_names


class ConfigError(ValueError):
    """A hyper-parameter is invalid; the message names it and what is allowed."""


@dataclass(frozen=True)
class Config:
    """MO-CDQN hyper-parameters (paper Sec. 4, Alg. 2-3; READING-NOTES items 2-4)."""

    hidden: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the return-distribution network (ReLU MLP)."""
    time_features: str = "linear"
    """How the time step enters the network: "linear" (t / horizon), "onehot" (one input per step 0..horizon) or "thermometer" (input k is 1 when t >= k)."""
    learning_rate: float = 5e-4
    """Adam step size (at the start of training)."""
    learning_rate_end: float | None = None
    """If set, the step size decays linearly to this value over the training budget (annealing the noise of fitting stochastic targets)."""
    batch_size: int = 64
    """Transitions per gradient step."""
    buffer_size: int = 100_000
    """Replay capacity (transitions, each stored once and shared by every learner)."""
    learning_starts: int = 1_000
    """Environment steps collected before the first gradient step."""
    train_frequency: int = 1
    """Environment steps between gradient steps."""
    gradient_steps: int = 1
    """Gradient steps each time training happens."""
    bootstrap_from: str = "own"
    """Whose continuation a learner's target bootstraps from: "own" (the paper: its own greedy action under its own utility) or "all" (generalised policy improvement across the learners: the action and the learner whose learned distribution at s' scores best under this learner's utility, so a learner takes over another's better continuation; with one learner the same as "own")."""
    n_step: int = 1
    """Multi-step targets: up to n stored rewards before bootstrapping, cut for each learner at the first stored action that is not its own greedy action (so each learner's target follows its own greedy policy); 1 = one-step."""
    prioritized_replay: float = 0.0
    """Priority exponent alpha of proportional prioritised replay (rows drawn by their last cross-entropy^alpha); 0 = uniform replay."""
    priority_correction: float = 0.4
    """Importance-sampling exponent beta of prioritised replay at the start; it anneals to 1 over the training budget."""
    relabel_fraction: float = 0.0
    """Fraction of each batch whose accumulated return and time are taken from another random transition (valid: the dynamics ignore them; see mocdqn.replay)."""
    tau: float = 0.01
    """Soft target update rate: theta' <- tau * theta + (1 - tau) * theta'."""
    double_dqn: bool = False
    """Select the bootstrap action a* with the online network (Double DQN) instead of the target network."""
    temperature: float = 1.0
    """Softmax temperature of the behaviour policy, in utility units (max subtracted before exp)."""
    epsilon_start: float = 1.0
    """Initial weight of uniform exploration mixed into the softmax policy."""
    epsilon_end: float = 0.05
    """Final weight of uniform exploration."""
    exploration_fraction: float = 0.5
    """Fraction of the training budget over which epsilon decays linearly."""
    exploration_duration: float = 1.0
    """Zeta exponent of how long an exploratory action is repeated (temporally-extended epsilon); 1 = one step, 2 = the usual choice."""
    max_grad_norm: float = 10.0
    """Gradient-norm clip, per learner."""
    eval_every: int = 5_000
    """Environment steps between evaluations (and checkpoints when training to a directory)."""
    eval_episodes: int = 10
    """Episodes per evaluation of each policy (greedy and softmax)."""
    snapshot_every: int = 0
    """Keep a snapshot of the learned distributions at the start state every this many steps (0: off)."""

    def __post_init__(self) -> None:
        def positive_int(name: str, allow_zero: bool = False) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if allow_zero else 1):
                bound = ">= 0" if allow_zero else ">= 1"
                raise ConfigError(f"{name}: must be a whole number {bound}, got {v!r}")

        for name in ("batch_size", "buffer_size", "train_frequency", "gradient_steps", "eval_every", "eval_episodes", "n_step"):
            positive_int(name)
        if self.n_step > 32:
            raise ConfigError(f"n_step: must be <= 32, got {self.n_step!r}")
        for name in ("learning_starts", "snapshot_every"):
            positive_int(name, allow_zero=True)
        if self.bootstrap_from not in ("own", "all"):
            raise ConfigError(f"bootstrap_from: must be 'own' or 'all', got {self.bootstrap_from!r}")
        if self.time_features not in ("linear", "onehot", "thermometer"):
            raise ConfigError(f"time_features: must be 'linear', 'onehot' or 'thermometer', got {self.time_features!r}")
        if not self.hidden or any(isinstance(h, bool) or not isinstance(h, int) or h < 1 for h in self.hidden):
            raise ConfigError(f"hidden: must be one or more layer widths >= 1, got {self.hidden!r}")
        if any(h > 4096 for h in self.hidden):
            raise ConfigError(f"hidden: layer widths must be <= 4096, got {self.hidden!r}")

        def in_range(name: str, lo: float, hi: float, lo_open: bool = False) -> None:
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            ok = ok and (v > lo if lo_open else v >= lo) and v <= hi
            if not ok:
                bracket = "(" if lo_open else "["
                raise ConfigError(f"{name}: must be in {bracket}{lo}, {hi}], got {v!r}")

        in_range("learning_rate", 0.0, 1.0, lo_open=True)
        if self.learning_rate_end is not None:
            in_range("learning_rate_end", 0.0, 1.0)
        in_range("tau", 0.0, 1.0, lo_open=True)
        in_range("relabel_fraction", 0.0, 1.0)
        in_range("prioritized_replay", 0.0, 1.0)
        in_range("priority_correction", 0.0, 1.0)
        in_range("temperature", 0.0, 1e6, lo_open=True)
        in_range("epsilon_start", 0.0, 1.0)
        in_range("epsilon_end", 0.0, 1.0)
        in_range("exploration_fraction", 0.0, 1.0)
        if self.exploration_duration != 1.0:
            in_range("exploration_duration", 1.0, 100.0, lo_open=True)
        in_range("max_grad_norm", 0.0, 1e9, lo_open=True)

    def replace(self, **changes: Any) -> Config:
        return dataclasses.replace(self, **changes)

    def to_json(self) -> dict:
        out = dataclasses.asdict(self)
        out["hidden"] = list(self.hidden)
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Config:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"config: unknown hyper-parameter(s) {sorted(unknown)}; allowed: {', '.join(sorted(known))}")
        data = dict(data)
        if "hidden" in data:
            data["hidden"] = tuple(data["hidden"])
        return cls(**data)


def field_docs() -> dict[str, str]:
    """Field name -> its docstring (the attribute docstring under each field)."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(Config))
    docs: dict[str, str] = {}
    body = tree.body[0].body  # type: ignore[attr-defined]
    for node, nxt in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant):
            docs[node.target.id] = str(nxt.value.value)  # type: ignore[union-attr]
    return docs


def default_config(task_name: str, **overrides: Any) -> Config:
    """The tuned defaults of ``task_name`` (a canonical task name; its folder's ``defaults.py``), with
    ``overrides`` (those not None)."""
    base = dict(environment(task_name).config) if task_name in environment_names() else {}
    base.update({k: v for k, v in overrides.items() if v is not None})
    known = {f.name for f in fields(Config)}
    unknown = set(base) - known
    if unknown:
        raise ConfigError(f"config: unknown hyper-parameter(s) {sorted(unknown)}; allowed: {', '.join(sorted(known))}")
    return Config(**base)
