"""Training runs: seeding, logging, checkpoints and resuming around the trainer (`train_run`), and the
public `mocdqn.train`."""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import algorithms
from .baselines import train_baseline
from .baselines.mocac import MOCACConfig
from .core import Support
from .envs import Task, make_task
from .evaluation import Evaluation, TrainResult, learner_evaluations
from .io.checkpoint import (
    CONFIG_NAME,
    CheckpointError,
    load_timeline,
    load_trainer_state,
    load_with_target,
    save,
    save_timeline,
    timeline_snapshot,
)
from .io.metrics import MetricsLogger, truncate_logs
from .learn.agent import Agent
from .learn.config import Config, default_config
from .learn.trainer import Trainer, new_agent
from .utilities import utility as make_utility


class _Stop(Exception):
    pass


class ResumeError(ValueError):
    """A run cannot be resumed as asked; the message names the argument and what the checkpoint holds."""


def _numbers_config(config) -> dict:
    """The hyper-parameters that decide a run's numbers (where its targets are computed does not)."""
    return {k: v for k, v in config.to_json().items() if k != "targets_process"}


def _resumed(fresh: Agent, out, steps: int):
    """The agent, trainer and timeline of the checkpoint in ``out``, which must be ``fresh``'s run."""
    agent, target = load_with_target(out, utilities={u.spec: u for u in fresh.utilities if u.is_python})
    what = {"task": (agent.task.to_json(), fresh.task.to_json()),
            "conditioning": (agent.conditioning and agent.conditioning.spec, fresh.conditioning and fresh.conditioning.spec),
            "utilities": ([u.to_json() for u in agent.utilities], [u.to_json() for u in fresh.utilities]),
            "support": (agent.support.to_json(), fresh.support.to_json()),
            "config": (_numbers_config(agent.config), _numbers_config(fresh.config)),
            "seed": (agent.seed, fresh.seed), "algorithm": (agent.algorithm, fresh.algorithm)}
    for name, (stored, given) in what.items():
        if stored != given:
            raise ResumeError(f"resume: {out} holds a run with another {name} ({stored!r}, asked for {given!r}); "
                             f"resume with the same arguments, or train into a new directory")
    if agent.steps >= steps:
        raise ResumeError(f"steps: the run in {out} is already at {agent.steps} steps; give a larger budget to continue")
    tensors, meta = load_trainer_state(out)
    if target is None:
        raise CheckpointError(f"{out}: the checkpoint has no target network to resume from")
    trainer = Trainer(agent, seed=agent.seed, evaluate=learner_evaluations(agent.config.eval_episodes, agent.seed))
    trainer.target.load_state_dict(target.state_dict())
    try:
        trainer.load_state(tensors, meta, agent.steps)
    except (ValueError, KeyError, TypeError, RuntimeError) as e:
        raise CheckpointError(f"{out}: trainer state cannot be restored: {e}") from None
    return agent, trainer, load_timeline(out)


def train_run(task, utilities: Sequence, *, steps: int, seed: int = 0, config: Config | None = None,
              support: Support | None = None, out: str | Path | None = None, tensorboard: bool = False,
              progress: bool = False, algorithm: str | None = None, should_stop: Callable[[], bool] | None = None,
              on_eval: Callable[[int, list[Evaluation]], None] | None = None, resumable: bool = False,
              resume: bool = False, on_progress: Callable[[int], None] | None = None,
              conditioning=None) -> TrainResult:
    """Train, log and checkpoint: the CLI's and the dashboard's entry point.

    With ``out``, metrics go to ``out/metrics.jsonl`` and ``out/eval.csv`` and a checkpoint
    is written at every evaluation and at the end (atomically). ``should_stop`` is polled
    after every pass of the training loop (up to ``config.n_envs`` environment steps); when it
    returns True the run saves a checkpoint and returns with ``interrupted=True``.
    ``on_progress(step)`` is called after every pass with the environment steps done.

    ``resumable``: every checkpoint also holds the trainer's state (:meth:`Trainer.state`).
    ``resume``: if ``out`` holds such a checkpoint of the same run (task, utilities, support,
    hyper-parameters, seed), training continues from its step to ``steps`` (the whole
    budget, which the step-size and exploration schedules span), its logs truncated to that
    step and continued; without a checkpoint in ``out`` the run starts from the beginning.
    A resumed run starts a new episode, so it is not bit-identical to an uninterrupted one.

    ``conditioning`` (a :class:`~mocdqn.utilities.Conditioning` or its spec, with ``utilities`` empty):
    train one agent conditioned on the utility's parameters over the conditioning's ranges.
    """
    if isinstance(steps, bool) or not isinstance(steps, int) or steps <= 0:
        raise ValueError(f"steps: must be a whole number > 0, got {steps!r}")
    config = config or default_config(task.name)
    utilities = [make_utility(u, n_objectives=task.n_objectives) for u in utilities]
    agent = new_agent(task, utilities, config, support, seed=seed, algorithm=algorithm, conditioning=conditioning)
    trainer = Trainer(agent, seed=seed, evaluate=learner_evaluations(config.eval_episodes, seed))
    start, wall_offset, earlier_timeline = 0, 0.0, None
    if resume:
        if out is None:
            raise ResumeError("resume: needs out, the directory of the run to continue")
        if (Path(out) / CONFIG_NAME).is_file():
            agent, trainer, earlier_timeline = _resumed(agent, out, steps)
            start = agent.steps
            wall_offset = truncate_logs(out, start)
        resumable = True
    logger = (MetricsLogger(out, task.objective_names, tensorboard=tensorboard, append=start > 0,
                            wall_clock_offset=wall_offset) if out is not None else None)
    bar = None
    if progress:
        bar = tqdm(total=steps, initial=start, unit="step", dynamic_ncols=True, desc=f"{agent.algorithm} {task.name}")
    state = {"last_eval": "", "loss": float("nan"), "step": start, "clipped": None}
    t0 = time.perf_counter()

    def on_step(step: int, tr: Trainer) -> None:
        before, state["step"] = state["step"], step
        if bar is not None:
            bar.update(step - before)
            if step // 100 > before // 100:
                if tr.last_stats is not None:
                    state["loss"] = float(tr.last_stats.loss.mean())
                bar.set_postfix_str(f"ep {tr.episodes} loss {state['loss']:.3f} eps {tr.epsilon(step):.2f}{state['last_eval']}")
        if on_progress is not None:
            on_progress(step)
        if step // 1000 > before // 1000 and tr.clipped_rows:
            clipped = state["clipped"] = tr.clipped_fraction()
            if logger is not None:
                logger.log(step, {f"support/clipped_{side}/{name}": float(clipped[j, k])
                                  for j, name in enumerate(task.objective_names) for k, side in enumerate(("below", "above"))})
        if logger is not None and step // 1000 > before // 1000 and tr.last_stats is not None:
            logger.log(step, {"losses/cross_entropy": float(tr.last_stats.loss.mean()),
                              "losses/grad_norm": float(tr.last_stats.grad_norm.mean()),
                              "charts/epsilon": tr.epsilon(step), "charts/episodes": tr.episodes,
                              "charts/steps_per_second": (step - start) / max(time.perf_counter() - t0, 1e-9)})
        if should_stop is not None and should_stop():
            raise _Stop

    timeline: dict[str, list] = {"steps": [], "probs": []}
    if earlier_timeline is not None:
        keep = earlier_timeline.steps <= start
        timeline["steps"] = [int(x) for x in earlier_timeline.steps[keep]]
        timeline["probs"] = [p.astype(np.float32) for p in earlier_timeline.snapshots[keep]]

    def snapshot(step: int) -> None:
        timeline["steps"].append(step)
        timeline["probs"].append(timeline_snapshot(agent))
        save_timeline(out, timeline["steps"], timeline["probs"], task.initial_state())

    if out is not None and not timeline["steps"]:
        snapshot(0)

    def eval_hook(step: int, evals: list[Evaluation], tr: Trainer) -> None:
        fr = [e.fraction_greedy for e in evals]
        if any(f is None for f in fr):       # no exact model: the Monte-Carlo ESR
            state["last_eval"] = " | ESR " + ", ".join(f"{e.greedy.esr:.3f}" for e in evals[:5])
        else:
            state["last_eval"] = f" | ESR/opt {min(fr):.3f}" if len(fr) > 1 else f" | ESR {evals[0].greedy.esr:.3f}/{evals[0].optimum:.3f}"
        if logger is not None:
            logger.log_eval(step, evals)
        if not task.has_exact_model:
            # what the dashboard lists of a task whose states it cannot enumerate
            agent.metadata["visited"] = tr.visited_states()
        if out is not None:
            if not timeline["steps"] or timeline["steps"][-1] != step:
                snapshot(step)
            save(agent, out, target=tr.target, extra={"episodes": tr.episodes,
                                                      "evaluations": [e.to_json() for e in evals]},
                 trainer_state=tr.state() if resumable else None)
        history.extend(evals)
        if on_eval is not None:
            on_eval(step, evals)

    interrupted = False
    history: list[Evaluation] = []
    try:
        trainer.run(steps - start, on_step=on_step, on_eval=eval_hook, start=start)
    except _Stop:
        interrupted = True
        eval_hook(agent.steps, trainer.evaluate(agent), trainer)
    finally:
        trainer.close()
        if bar is not None:
            bar.close()
        if logger is not None:
            logger.close()
    # the last 1000-step window's (the untrained network's first targets spread over the whole grid, so
    # early windows clip some mass on any support)
    clipped = state["clipped"] if state["clipped"] is not None else trainer.clipped_fraction()
    return TrainResult(agent, history, interrupted, time.perf_counter() - t0, Path(out) if out else None, clipped=clipped)


def train_algorithm(algorithm: str, task: Task, utilities: Sequence, *, steps: int, seed: int = 0,
                    eval_every: int, eval_episodes: int,
                    on_eval: Callable[[int, list[Evaluation]], None] | None = None,
                    config: dict | None = None) -> TrainResult:
    """Any algorithm of :mod:`mocdqn.algorithms` on ``task``, evaluated every ``eval_every`` steps (MO-CDQN
    with the task's tuned hyper-parameters, a baseline with its defaults), no files written.

    ``config``: overrides of those: MO-CDQN's :class:`Config` fields; for MOCAC ``atoms_per_objective``, its
    critic's grid (the task's default box with that many atoms per objective)."""
    algorithm = algorithms.choose(algorithm, len(utilities))
    overrides = dict(config or {})
    if algorithm in algorithms.BASELINES:
        baseline_config = None
        if overrides:
            if algorithm != "mocac" or set(overrides) != {"atoms_per_objective"}:
                raise ValueError(f"config: {algorithm} takes no overrides here (MOCAC: atoms_per_objective), "
                                 f"got {sorted(overrides)}")
            box = task.default_support()
            box["n_atoms"] = [int(overrides["atoms_per_objective"])] * task.n_objectives
            baseline_config = MOCACConfig(support=Support(**box))
        return train_baseline(algorithm, task, make_utility(utilities[0], n_objectives=task.n_objectives), steps, seed,
                              config=baseline_config, on_eval=on_eval, eval_every=eval_every,
                              eval_episodes=eval_episodes)
    config = default_config(task.name, eval_every=eval_every, eval_episodes=eval_episodes, **overrides)
    return train_run(task, utilities, steps=steps, seed=seed, config=config, algorithm=algorithm, on_eval=on_eval)


def train(task, utility=None, *, utilities=None, condition=None, steps: int, seed: int = 0,
          config: Config | None = None, support: Support | None = None, out=None, progress: bool = False,
          **task_kwargs) -> Agent:
    """Train MO-CDQN (one utility), Distributed MO-CDQN (``utilities=[...]``) or a utility-conditioned agent
    (``condition="dst-debt:debt=5..23.7,deadline=10..25"``); returns the agent.

    ``task`` is a :class:`Task`, an environment name or Gymnasium id, or an env object made from one
    (`make_task`; then ``objectives=``, ``map=``, ``gamma=``, ``horizon=`` may be given). With ``out``,
    logs and checkpoints go there.
    """
    if not isinstance(task, Task):
        task = make_task(task, **task_kwargs)
    if sum(x is not None for x in (utility, utilities, condition)) != 1:
        raise ValueError("utility: give exactly one of utility=, utilities=[...] or condition=")
    us = [utility] if utility is not None else list(utilities or [])
    return train_run(task, us, steps=steps, seed=seed, config=config, support=support, out=out,
                     progress=progress, conditioning=condition).agent
