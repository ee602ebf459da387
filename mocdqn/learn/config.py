"""Hyper-parameters of MO-CDQN: one frozen dataclass, documented per field.

The field docstrings become the CLI's ``--help``. Per-environment defaults live in each
environment's folder (``mocdqn/envs/<name>/defaults.py``) and are applied by
:func:`default_config`; anything given explicitly overrides them.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import fields
from typing import Annotated, Any, Literal

import gymnasium as gym
from pydantic import Field

from ..envs import environment, environment_names
from ..envs.generic import GENERIC_CONFIG
from .hyperparameters import ConfigError, Real, Whole, docs, hyperparameters


@hyperparameters()
class Config:
    """MO-CDQN hyper-parameters (paper Sec. 4, Alg. 2-3; READING-NOTES items 2-4); each field's type is its
    validation (:mod:`.hyperparameters`)."""

    hidden: tuple[Whole(1, 4096), ...] = Field((256, 256), min_length=1)
    """Hidden layer widths of the return-distribution network (ReLU MLP)."""
    time_features: Literal["linear", "onehot", "thermometer"] = "linear"
    """How the time step enters the network: "linear" (t / horizon), "onehot" (one input per step 0..horizon) or "thermometer" (input k is 1 when t >= k)."""
    representation: Literal["categorical", "particles"] = "categorical"
    """How the joint return distribution is represented: "categorical" (the paper: probabilities on a grid of atoms, one axis per objective; exact up to 3 objectives, its size grows exponentially with their number) or "particles" (n_particles equally weighted points in return space per action, trained with a maximum-mean-discrepancy loss: memory and time per update linear in the number of objectives)."""
    n_particles: Whole(2, 1024) = 64
    """Particles per action (representation "particles")."""
    particle_kernel: Literal["energy", "gaussian"] = "energy"
    """The kernel of the particles' MMD loss: "energy" (the energy distance, k(x, y) = -||x - y||, scale-free, its distributional Bellman operator a contraction: Wiltzer et al. 2024) or "gaussian" (a mixture of Gaussian kernels of bandwidths 0.02 to 2 on the support's scale, as MD3QN)."""
    learning_rate: Real(0.0, 1.0, lo_open=True) = 5e-4
    """Adam step size (at the start of training)."""
    learning_rate_end: Real(0.0, 1.0) | None = None
    """If set, the step size decays linearly to this value over the training budget (annealing the noise of fitting stochastic targets)."""
    batch_size: Whole(1) = 64
    """Transitions per gradient step."""
    buffer_size: Whole(1) = 100_000
    """Replay capacity (transitions, each stored once and shared by every learner)."""
    learning_starts: Whole(0) = 1_000
    """Environment steps collected before the first gradient step."""
    n_envs: Whole(1, 256) = 8
    """Environments stepped in lockstep, their actions chosen by one batched forward pass (they share the replay; every step counts toward the budget, train_frequency and the schedules)."""
    train_frequency: Whole(1) = 1
    """Environment steps between gradient steps."""
    gradient_steps: Whole(1) = 1
    """Gradient steps each time training happens."""
    overlap_targets: Annotated[bool, Field(strict=True)] = True
    """Compute the next gradient step's batch and targets in a second thread while this step's backward pass runs (that batch is drawn, and the target network read, one gradient step earlier; the same numbers on any machine); off for n_step > 1 and double_dqn, whose targets read what the step changes."""
    targets_process: Literal["auto", "on", "off"] = "auto"
    """Where overlapped targets are computed: "on" in a second process (a fresh interpreter sharing no lock with the gradient step: DST 5.2 -> 4.6 ms per update on this project's 2-core machine), "off" in a second thread, "auto" a process for runs of at least 5,000 steps (its start, about 2 s on the other core, is covered by the thread), else a thread. The same numbers either way."""
    bootstrap_from: Literal["own", "all"] = "own"
    """Whose continuation a learner's target bootstraps from: "own" (the paper: its own greedy action under its own utility) or "all" (generalised policy improvement across the learners: the action and the learner whose learned distribution at s' scores best under this learner's utility, so a learner takes over another's better continuation; with one learner the same as "own")."""
    n_step: Whole(1, 32) = 1
    """Multi-step targets: up to n stored rewards before bootstrapping, cut for each learner at the first stored action that is not its own greedy action (so each learner's target follows its own greedy policy); 1 = one-step."""
    prioritized_replay: Real(0.0, 1.0) = 0.0
    """Priority exponent alpha of proportional prioritised replay (rows drawn by their last cross-entropy^alpha); 0 = uniform replay."""
    priority_correction: Real(0.0, 1.0) = 0.4
    """Importance-sampling exponent beta of prioritised replay at the start; it anneals to 1 over the training budget."""
    relabel_fraction: Real(0.0, 1.0) = 0.0
    """Fraction of each batch whose accumulated return and time are taken from another random transition (valid: the dynamics ignore them; see mocdqn.learn.replay)."""
    theta_relabel_fraction: Real(0.0, 1.0) = 0.5
    """Conditioned agents: fraction of each batch whose utility parameters theta are drawn afresh from the trained ranges (the rest keep the behaviour theta of their episode)."""
    tau: Real(0.0, 1.0, lo_open=True) = 0.01
    """Soft target update rate: theta' <- tau * theta + (1 - tau) * theta'."""
    double_dqn: Annotated[bool, Field(strict=True)] = False
    """Select the bootstrap action a* with the online network (Double DQN) instead of the target network."""
    temperature: Real(0.0, 1e6, lo_open=True) = 1.0
    """Softmax temperature of the behaviour policy, in utility units (max subtracted before exp)."""
    epsilon_start: Real(0.0, 1.0) = 1.0
    """Initial weight of uniform exploration mixed into the softmax policy."""
    epsilon_end: Real(0.0, 1.0) = 0.05
    """Final weight of uniform exploration."""
    exploration_fraction: Real(0.0, 1.0) = 0.5
    """Fraction of the training budget over which epsilon decays linearly."""
    exploration_duration: Real(1.0, 100.0) = 1.0
    """Zeta exponent of how long an exploratory action is repeated (temporally-extended epsilon); 1 = one step, 2 = the usual choice."""
    max_grad_norm: Real(0.0, 1e9, lo_open=True) = 10.0
    """Gradient-norm clip, per learner."""
    eval_every: Whole(1) = 5_000
    """Environment steps between evaluations (and checkpoints when training to a directory)."""
    eval_episodes: Whole(1) = 10
    """Episodes per evaluation of each policy (greedy and softmax)."""
    snapshot_every: Whole(0) = 0
    """Keep a snapshot of the learned distributions at the start state every this many steps (0: off)."""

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
    """Field name -> its docstring (the CLI's ``--help``)."""
    return docs(Config)


def default_config(task_name: str, **overrides: Any) -> Config:
    """The tuned defaults of ``task_name`` (a canonical task name; its folder's ``defaults.py``), with
    ``overrides`` (those not None)."""
    if task_name in environment_names():
        base = dict(environment(task_name).config)
    elif task_name in gym.registry:       # any other Gymnasium environment (mocdqn.envs.generic)
        base = dict(GENERIC_CONFIG)
    else:
        base = {}
    base.update({k: v for k, v in overrides.items() if v is not None})
    known = {f.name for f in fields(Config)}
    unknown = set(base) - known
    if unknown:
        raise ConfigError(f"config: unknown hyper-parameter(s) {sorted(unknown)}; allowed: {', '.join(sorted(known))}")
    return Config(**base)
