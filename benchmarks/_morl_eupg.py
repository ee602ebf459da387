"""morl-baselines' EUPG as a baseline for the benchmarks: train it on an MO-Gymnasium env under a utility and
measure the ESR of its greedy policy (Monte-Carlo).

    python benchmarks/_morl_eupg.py resource-gathering-v0 --utility "expr:min(r1, r2) + c*r0; c=2" \\
        --steps 5000 --gamma 0.9 --horizon 100
    python benchmarks/_morl_eupg.py fruit-tree-v0 --env-kwargs '{"depth": 7}' --objectives 3 \\
        --utility product --steps 5000 --gamma 1 --horizon 7

morl-baselines is optional (``pip install morl-baselines==1.3.0``; it is not a dependency of mocdqn).

What morl-baselines 1.3.0's EUPG (``morl_baselines.single_policy.esr.eupg.EUPG``) does, read from its source:

- It calls its ``scalarization`` two ways: ``scalarization(episode_return, weights)`` with a NumPy ``[d]``
  (the episode's undiscounted return, only for its wandb log) and ``scalarization(future)`` with a torch
  ``[T, d]``, no weights, whose ``[T]`` result weights the log-probabilities of the policy gradient.
  :func:`run_morl_eupg` wraps the torch utility to answer both.
- ``future[t] = sum_{k >= t} gamma^(k-t) r_k``: the *discounted reward-to-go* from step t. The reward
  accrued before t is not added to it, although the policy network is conditioned on it (the paper's
  u(R_acc + future)); for a non-linear u and an env that pays before the last step, that is a different
  objective than the ESR. Where every reward comes on the episode's last step (Fruit-Tree,
  Resource-Gathering) the two coincide. There is no baseline; the network is updated once per episode
  (REINFORCE), and a budget that ends mid-episode leaves that last episode unused.
- The accrued reward the network sees in training is the *undiscounted* sum of the rewards so far
  (its own ``policy_eval_esr`` conditions on the discounted one instead).
- ``EUPG.eval`` samples from the policy; it has no greedy mode. The greedy policy measured here is the
  argmax of the same network's action probabilities, fed exactly as in training (observation as a float
  vector, an ``int`` of a ``Discrete`` space as ``[obs]``; the undiscounted accrued reward).
- Its ``seed`` seeds only an unused NumPy generator: the network's initialisation and action sampling use
  torch's global generator, which :func:`run_morl_eupg` seeds (``torch.manual_seed(seed)``).
"""
from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch

#: An evaluation episode's reset seed is seed + EVAL_SEED_OFFSET + episode: clear of the training stream.
EVAL_SEED_OFFSET = 1_000_003


def run_morl_eupg(env_id: str, env_kwargs: dict, utility: Callable[[torch.Tensor], torch.Tensor], steps: int, seed: int,
                  gamma: float, horizon: int, eval_episodes: int, *, objectives: int | Sequence[int] | None = None,
                  **eupg_kwargs: Any) -> dict:
    """Train morl-baselines' EUPG for `steps` env steps and Monte-Carlo-evaluate its greedy policy under `utility`.

    Args:
        env_id: a Gymnasium id (MO-Gymnasium's, or mocdqn's ``mocdqn/...``: importing mocdqn registers them).
        env_kwargs: keyword arguments of the env (e.g. ``{"depth": 7}``).
        utility: ``u(returns[..., d]) -> [...]``, torch in, torch out (e.g. ``mocdqn.utility("product")``).
        steps: training budget in env steps (EUPG's ``total_timesteps``).
        seed: seeds torch (network init, action sampling) and the env's first reset.
        gamma: EUPG's discount; also the evaluation's: an episode's return is ``sum_t gamma^t r_t``.
        horizon: the episode's time limit (``max_episode_steps``), in training and evaluation.
        eval_episodes: episodes of the greedy policy, each reset with its own seed.
        objectives: keep only these objectives (an int k: the first k; indices: those) through
            ``mocdqn.envs.KeepObjectives``; None keeps all.
        **eupg_kwargs: further EUPG arguments (``net_arch``, ``learning_rate``, ...); its defaults otherwise.

    Returns:
        ``{"greedy_esr_mean", "greedy_esr_ci95" (1.96 * sample std / sqrt(n) of u over the episodes; 0 for
        n = 1), "greedy_return_mean" (list, per objective), "steps", "episodes" (training episodes),
        "wall_clock_s" (training), "eval_wall_clock_s", "morl_baselines_version"}``.
    """
    os.environ.setdefault("WANDB_MODE", "disabled")      # log=False never starts wandb; keep it offline regardless
    import morl_baselines
    from morl_baselines.single_policy.esr.eupg import EUPG

    if steps < 1 or eval_episodes < 1 or horizon < 1:
        raise ValueError(f"steps, eval_episodes, horizon: must be >= 1, got {steps}, {eval_episodes}, {horizon}")
    env, eval_env = _make(env_id, env_kwargs, horizon, objectives), _make(env_id, env_kwargs, horizon, objectives)
    d = int(env.unwrapped.reward_space.shape[0])

    def scalarization(returns, weights=None):
        if isinstance(returns, torch.Tensor):
            return utility(returns)                                  # [T, d] -> [T]: the policy gradient's weights
        return float(utility(torch.as_tensor(np.asarray(returns), dtype=torch.float32)))   # [d]: its log only

    torch.manual_seed(seed)
    env.reset(seed=seed)                  # EUPG.train resets without a seed: it continues this stream
    env.action_space.seed(seed)
    agent = EUPG(env, scalarization=scalarization, weights=np.ones(d), gamma=gamma, log=False, seed=seed, **eupg_kwargs)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        agent.train(total_timesteps=steps)
    wall = time.perf_counter() - t0

    t0 = time.perf_counter()
    returns = np.stack([_greedy_episode(agent, eval_env, seed + EVAL_SEED_OFFSET + ep, gamma, d) for ep in range(eval_episodes)])
    with torch.no_grad():
        u = utility(torch.as_tensor(returns, dtype=torch.float32)).double().numpy().reshape(-1)
    ci = 1.96 * float(np.std(u, ddof=1)) / np.sqrt(len(u)) if len(u) > 1 else 0.0
    return {
        "greedy_esr_mean": float(np.mean(u)),
        "greedy_esr_ci95": ci,
        "greedy_return_mean": returns.mean(axis=0).tolist(),
        "steps": int(agent.global_step),
        "episodes": int(agent.num_episodes),
        "wall_clock_s": wall,
        "eval_wall_clock_s": time.perf_counter() - t0,
        "morl_baselines_version": morl_baselines.__version__,
    }


def _make(env_id: str, env_kwargs: dict, horizon: int, objectives):
    import mo_gymnasium

    import mocdqn  # noqa: F401  (registers mocdqn's ids)
    from mocdqn.envs import KeepObjectives

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = mo_gymnasium.make(env_id, max_episode_steps=horizon, **(env_kwargs or {}))
    if objectives is not None:
        env = KeepObjectives(env, k=objectives) if isinstance(objectives, int) else KeepObjectives(env, objectives=objectives)
    return env


@torch.no_grad()
def _greedy_episode(agent, env, seed: int, gamma: float, d: int) -> np.ndarray:
    """One episode of the argmax of EUPG's policy network; the discounted return [d]."""
    obs, _ = env.reset(seed=seed)
    accrued = np.zeros(d, dtype=np.float32)         # as EUPG.train conditions: the undiscounted sum so far
    ret, discount, done = np.zeros(d), 1.0, False
    while not done:
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32).reshape(agent.observation_shape), device=agent.device)
        probs = agent.net(x, torch.as_tensor(accrued, device=agent.device))[0]
        obs, r, terminated, truncated, _ = env.step(int(torch.argmax(probs)))
        r = np.asarray(r, dtype=np.float64)
        accrued += r.astype(np.float32)
        ret += discount * r
        discount *= gamma
        done = terminated or truncated
    return ret


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="morl-baselines' EUPG: train, then the greedy policy's ESR (Monte-Carlo)")
    parser.add_argument("env_id")
    parser.add_argument("--env-kwargs", default="{}", help="JSON object")
    parser.add_argument("--objectives", default=None, help="k (the first k) or indices 0,2,...")
    parser.add_argument("--utility", default="product", help="a mocdqn utility spec")
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--seed", type=int, nargs="+", default=[0])
    parser.add_argument("--gamma", type=float, default=1.0)
    parser.add_argument("--horizon", type=int, default=100)
    parser.add_argument("--eval-episodes", type=int, default=100)
    args = parser.parse_args(argv)
    import mocdqn

    objectives = None
    if args.objectives is not None:
        objectives = int(args.objectives) if "," not in args.objectives else [int(i) for i in args.objectives.split(",")]
    for seed in args.seed:
        out = run_morl_eupg(args.env_id, json.loads(args.env_kwargs), mocdqn.utility(args.utility), args.steps, seed,
                            args.gamma, args.horizon, args.eval_episodes, objectives=objectives)
        print(json.dumps({"env_id": args.env_id, "utility": args.utility, "seed": seed, **out}), flush=True)


if __name__ == "__main__":
    main()
