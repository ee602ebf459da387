"""mocdqn's environments and wrappers under morl-baselines: its EUPG trains on each for a few hundred steps
and its policy's evaluation returns one value per kept objective. morl-baselines is optional (not a
dependency of mocdqn): without it the EUPG tests are skipped, the wrapper's own tests still run."""
from __future__ import annotations

import warnings

import mo_gymnasium
import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.envs import KeepObjectives

STEPS = 300


def made(env_id: str, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return mo_gymnasium.make(env_id, **kwargs)


#: name -> (a fresh env, its number of objectives as morl-baselines must see it)
ENVS = {
    "toy": (lambda: made("mocdqn/toy-momdp-v0"), 2),
    "fruit-tree-k3": (lambda: KeepObjectives(made("fruit-tree-v0", depth=7), k=3), 3),
    "fruit-tree-task-0,1,2": (lambda: mocdqn.make_task("fruit-tree", objectives=[0, 1, 2]).make_env(), 3),
    "deep-sea-treasure": (lambda: made("deep-sea-treasure-v0", max_episode_steps=50), 2),
    "deep-sea-treasure-mocac": (lambda: made("mocdqn/deep-sea-treasure-mocac-v0", max_episode_steps=50), 2),
    "deep-sea-treasure-objectives-1,0": (lambda: KeepObjectives(made("deep-sea-treasure-v0", max_episode_steps=50), objectives=[1, 0]), 2),
    "deep-sea-treasure-objectives-1": (lambda: KeepObjectives(made("deep-sea-treasure-v0", max_episode_steps=50), objectives=[1]), 1),
}


def linear(returns, weights=None):
    """EUPG calls its scalarisation as u(numpy [d], weights) and as u(torch [T, d]): a sum serves both."""
    return returns.sum(-1)


@pytest.fixture
def EUPG(monkeypatch):
    pytest.importorskip("morl_baselines")
    monkeypatch.setenv("WANDB_MODE", "disabled")   # log=False never starts wandb; this makes sure it stays offline
    monkeypatch.setenv("WANDB_SILENT", "true")
    from morl_baselines.single_policy.esr.eupg import EUPG

    torch.manual_seed(0)
    return EUPG


@pytest.mark.parametrize("name", sorted(ENVS))
def test_morl_baselines_eupg_trains_and_evaluates_on_the_env(EUPG, name):
    make, d = ENVS[name]
    env, eval_env = make(), make()
    eval_env.reset(seed=1)
    agent = EUPG(env, scalarization=linear, weights=np.ones(d), log=False, seed=0, device="cpu", net_arch=[16])
    assert agent.reward_dim == d
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        agent.train(total_timesteps=STEPS)
        scalarised, _, vec_return, disc_vec_return = agent.policy_eval_esr(eval_env, scalarization=linear, weights=np.ones(d))
    assert agent.global_step == STEPS and agent.num_episodes >= 1
    assert vec_return.shape == (d,) and disc_vec_return.shape == (d,)
    assert np.all(np.isfinite(vec_return)) and np.isclose(scalarised, vec_return.sum())
    obs, _ = eval_env.reset(seed=2)
    assert 0 <= agent.eval(obs, np.zeros(d)) < eval_env.action_space.n


def test_the_toy_observes_a_python_int_as_morl_baselines_expects_of_a_discrete_space():
    env = made("mocdqn/toy-momdp-v0")
    obs, _ = env.reset(seed=0)
    assert type(obs) is int and env.observation_space.contains(obs)
    obs, *_ = env.step(1)
    assert type(obs) is int and obs == 2


@pytest.mark.parametrize("k", [1, 3, 6])
def test_keep_objectives_shrinks_the_unwrapped_reward_space_and_keeps_the_full_one(k):
    env = KeepObjectives(made("fruit-tree-v0", depth=7), k=k)
    assert env.unwrapped.reward_space.shape == (k,) and env.unwrapped.reward_dim == k
    assert env.get_wrapper_attr("reward_space") == env.unwrapped.reward_space
    assert env.full_reward_space.shape == (6,) and env.full_reward_dim == 6
    full = made("fruit-tree-v0", depth=7)
    env.reset(seed=0), full.reset(seed=0)
    for a in [0, 1, 1, 0, 1, 0, 1]:
        _, r, *_ = env.step(a)
        _, r_full, *_ = full.step(a)
        np.testing.assert_array_equal(r, r_full[:k])
        assert env.unwrapped.reward_space.shape == (k,)      # still the kept one between steps


def test_keep_objectives_lets_an_env_that_reads_its_own_reward_dim_step():
    # mo-mountaincar builds its reward vector from self.reward_dim: it must see its own 3 while it steps
    env = KeepObjectives(made("mo-mountaincar-v0"), objectives=[0, 2])
    env.reset(seed=0)
    _, r, *_ = env.step(0)
    np.testing.assert_array_equal(r, [-1.0, 0.0])
    assert env.unwrapped.reward_dim == 2 and env.unwrapped.reward_space.shape == (2,)


def test_keep_objectives_nested_selects_from_the_inner_selection():
    env = KeepObjectives(KeepObjectives(made("fruit-tree-v0", depth=7), objectives=[5, 0, 2]), objectives=[2, 0])
    full = made("fruit-tree-v0", depth=7)
    env.reset(seed=0), full.reset(seed=0)
    for a in [0, 1, 0, 1, 1, 0, 1]:
        _, r, *_ = env.step(a)
        _, r_full, *_ = full.step(a)
    np.testing.assert_array_equal(r, r_full[[2, 5]])
    assert env.unwrapped.reward_space.shape == (2,) and env.full_reward_space.shape == (3,)
