"""The agent's maths: translated support (gamma^t), ESR scores, bootstrap action, masks, seeding."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.learn.agent import Agent, expected_utilities, softmax_policy, translated_atoms
from mocdqn.learn.config import default_config
from mocdqn.learn.targets import categorical_targets
from mocdqn.learn.trainer import Trainer, new_agent


def delta_agent(task, utility, atom_of_action: dict[int, tuple[float, ...]], config=None) -> Agent:
    """A real agent whose network outputs (almost) a delta at a chosen atom per action, everywhere."""
    config = config or default_config(task.name, hidden=(8,))
    agent = new_agent(task, [utility], config, seed=0)
    support = agent.support
    last = agent.network.layers[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.fill_(-50.0)
        for a, point in atom_of_action.items():
            k = int(np.argmin(((support.atoms - np.asarray(point)) ** 2).sum(1)))
            last.bias[0, 0, a * support.n_total + k] = 50.0
    return agent


def test_translated_atoms_use_gamma_to_the_t():
    atoms = torch.tensor([[0.0, 0.0], [3.0, 3.0]])
    acc = torch.tensor([[2.0, 0.0]])
    gamma = torch.tensor([0.9, 0.5])
    out = translated_atoms(atoms, acc, torch.tensor([2]), gamma)
    np.testing.assert_allclose(out[0, 1].numpy(), [2 + 0.81 * 3, 0.25 * 3], rtol=1e-6)


def test_action_scores_use_gamma_t_not_gamma_t_plus_1():
    """Toy with gamma 0.9: at s1 (t = 1, accrued (2, 0)), Z(s1, .) = delta(3, 3).

    E u = (2 + 0.9 * 3) * (0.9 * 3) = 12.69 with gamma^t; the paper's gamma^(t+1) would give
    (2 + 0.81 * 3) * (0.81 * 3) = 10.765.
    """
    task = mocdqn.make_task("toy", gamma=0.9)
    agent = delta_agent(task, mocdqn.utility("product"), {0: (3, 3), 1: (3, 3)})
    dist = agent.return_distribution(np.int64(1), [2.0, 0.0], 1)
    assert dist.expected_utility[0] == pytest.approx(12.69, rel=1e-4)
    assert abs(dist.expected_utility[0] - 10.765) > 1.0


def test_esr_choice_depends_on_the_accrued_return():
    """Threshold utility: the same distributions, different accrued returns, different best action."""
    task = mocdqn.make_task("toy")
    u = mocdqn.utility("expr:where(r0 >= 8, 10, 0) + r1")
    # a0 promises (5, 3); a1 promises (1, 5)
    agent = delta_agent(task, u, {0: (5, 3), 1: (1, 5)})
    obs = np.int64(0)
    assert agent.return_distribution(obs, [0.0, 0.0], 0).greedy_action == 1   # 3 vs 5
    assert agent.return_distribution(obs, [3.0, 0.0], 0).greedy_action == 0   # 10 + 3 vs 5


def test_bootstrap_action_uses_next_accrued_and_next_time():
    """READING-NOTES item 2: a* = argmax_a E u(G_acc + gamma^t r + gamma^(t+1) z)."""
    task = mocdqn.make_task("toy", gamma=0.5)
    u = mocdqn.utility("expr:where(r0 >= 4, 10, 0) + r1")
    agent = delta_agent(task, u, {0: (4, 0), 1: (0, 2)})
    support = agent.support
    with torch.no_grad():
        x = agent.features(np.array([0, 0]), np.zeros((2, 2)), np.array([1, 1]))
        p = agent.probs(x)                              # [1, 2, A, K]
    # accrued after the step: 3 (then 3 + 0.5 * 4 = 5 >= 4 -> a0 worth 10) vs 0 (0.5*4 = 2 < 4 -> a1 worth 1)
    next_acc = torch.tensor([[3.0, 0.0], [0.0, 0.0]])
    a_star, target = categorical_targets(agent, p, p, next_acc, torch.tensor([1, 1]), torch.zeros(2, 2), torch.zeros(2))
    assert a_star.tolist() == [[0, 1]]
    # the target is r + gamma * z of the chosen action: (0.5 * 4, 0) and (0, 0.5 * 2)
    grid = target[0].reshape(2, *support.n_atoms)
    assert grid[0, 2, 0].item() == pytest.approx(1.0, abs=1e-4)
    assert grid[1, 0, 1].item() == pytest.approx(1.0, abs=1e-4)
    assert torch.allclose(target.sum(-1), torch.ones(1, 2), atol=1e-6)


def test_terminal_transition_targets_the_reward_alone():
    task = mocdqn.make_task("toy")
    agent = delta_agent(task, mocdqn.utility("product"), {0: (5, 5), 1: (5, 5)})
    with torch.no_grad():
        p = agent.probs(agent.features(np.array([1]), np.zeros((1, 2)), np.array([1])))
    _, target = categorical_targets(agent, p, p, torch.tensor([[2.0, 0.0]]), torch.tensor([2]),
                                    torch.tensor([[3.0, 3.0]]), torch.ones(1))
    grid = target[0, 0].reshape(agent.support.n_atoms)
    assert grid[3, 3].item() == pytest.approx(1.0)


def test_softmax_policy_subtracts_max_and_mixes_uniform_over_legal_actions():
    q = torch.tensor([[1000.0, 999.0, float("-inf")]])
    p = softmax_policy(q, temperature=1.0, epsilon=0.2)
    assert torch.isfinite(p).all()
    e = np.exp(-1.0)
    np.testing.assert_allclose(p[0].numpy(), [0.8 / (1 + e) + 0.1, 0.8 * e / (1 + e) + 0.1, 0.0], rtol=1e-5)


def test_illegal_actions_are_never_greedy():
    task = mocdqn.make_task("toy")
    # in s1 only a0 is legal; make a1 look much better
    agent = delta_agent(task, mocdqn.utility("product"), {0: (0, 0), 1: (11, 11)})
    dist = agent.return_distribution(np.int64(1), [2.0, 0.0], 1)
    assert dist.legal.tolist() == [True, False]
    assert dist.expected_utility[1] > dist.expected_utility[0]
    assert dist.greedy_action == 0
    assert agent.return_distribution(np.int64(0), None, 0).greedy_action == 1


def test_expected_utilities_batched_per_learner():
    probs = torch.tensor([[[[0.5, 0.5]]], [[[1.0, 0.0]]]])      # [M=2, B=1, A=1, K=2]
    returns = torch.tensor([[[1.0, 2.0], [3.0, 4.0]]])          # [B=1, K=2, d=2]
    us = [mocdqn.utility("product"), mocdqn.utility("max")]
    q = expected_utilities(probs, returns, us)
    np.testing.assert_allclose(q.numpy().reshape(-1), [0.5 * 2 + 0.5 * 12, 2.0])


def test_return_distribution_contract_and_bad_input():
    task = mocdqn.make_task("deep-sea-treasure")
    agent = new_agent(task, [mocdqn.utility("dst-debt")], default_config(task.name, hidden=(8,)))
    dist = agent.return_distribution(np.array([0, 0]), [0.0, 0.0], 0)
    assert dist.probs.shape == (4, agent.support.n_total)
    assert dist.atoms.shape == (agent.support.n_total, 2)
    np.testing.assert_allclose(dist.probs.sum(1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(dist.expected_return, dist.probs @ dist.atoms)
    assert isinstance(agent.act(np.array([0, 0]), [0.0, 0.0], 0), int)
    with pytest.raises(ValueError, match="accrued"):
        agent.return_distribution(np.array([0, 0]), [0.0], 0)
    with pytest.raises(ValueError, match="accrued"):
        agent.return_distribution(np.array([0, 0]), [float("nan"), 0.0], 0)
    with pytest.raises(ValueError, match="t"):
        agent.return_distribution(np.array([0, 0]), [0.0, 0.0], -1)


def test_utility_argument_rescalarises_one_learner():
    task = mocdqn.make_task("toy")
    agent = delta_agent(task, mocdqn.utility("product"), {0: (5, 3), 1: (1, 11)})
    d1 = agent.return_distribution(np.int64(0), None, 0)
    d2 = agent.return_distribution(np.int64(0), None, 0, utility="max")
    assert d1.answered_by == "learner" and d2.answered_by == "rescalarised"
    assert d1.greedy_action == 0 and d2.greedy_action == 1
    np.testing.assert_allclose(d1.probs, d2.probs)


def _weights(agent):
    return torch.cat([p.detach().reshape(-1) for p in agent.network.parameters()])


def test_seeded_runs_are_reproducible():
    task = mocdqn.make_task("fruit-tree")
    cfg = default_config(task.name, hidden=(16,), learning_starts=50, eval_every=10**6)
    runs = []
    for seed in (3, 3, 4):
        agent = new_agent(task, [mocdqn.utility("product")], cfg, seed=seed)
        Trainer(agent, seed).run(300, evaluate_at_end=False)
        runs.append(_weights(agent))
    assert torch.equal(runs[0], runs[1])
    assert not torch.equal(runs[0], runs[2])


def test_replay_stores_accrued_return_and_time():
    task = mocdqn.make_task("deep-sea-treasure")
    cfg = default_config(task.name, hidden=(8,), learning_starts=10**6, eval_every=10**6)
    agent = new_agent(task, [mocdqn.utility("dst-debt")], cfg)
    tr = Trainer(agent, 0)
    tr.run(30, evaluate_at_end=False)
    rb = tr.replay
    # accrued time is -t along the episode (gamma = 1), and t counts from 0
    first_episode = np.arange(min(rb.size, 30))
    assert rb.t[0] == 0
    np.testing.assert_allclose(rb.accrued[first_episode, 1], -rb.t[first_episode])


@pytest.mark.parametrize("mode,width", [("linear", 1), ("onehot", 101), ("thermometer", 100)])
def test_time_features_encode_the_decision_time(mode, width, tmp_path):
    """Each time encoding has its documented width and values (one-hot and thermometer clip
    t past the horizon), and a checkpoint trained with it loads with the same encoding."""
    task = mocdqn.make_task("dst")
    agent = new_agent(task, ["dst-debt:debt=20,deadline=17"], default_config(task.name, time_features=mode))
    obs = np.zeros((4, 2))
    t = np.array([0, 1, 17, 250])
    tt = agent.features(obs, np.zeros((4, 2)), t)[:, -width:].numpy()
    assert agent.features(obs, np.zeros((4, 2)), t).shape[1] == task.n_features + 2 + width
    if mode == "linear":
        np.testing.assert_allclose(tt[:, 0], [0.0, 0.01, 0.17, 2.5], rtol=1e-6)
    elif mode == "onehot":
        assert tt.sum(1).tolist() == [1, 1, 1, 1]
        assert [int(np.argmax(r)) for r in tt] == [0, 1, 17, 100]
    else:
        assert tt.sum(1).tolist() == [0, 1, 17, 100]
        assert tt[2, :17].all() and not tt[2, 17:].any()       # [t >= 1, ..., t >= 17] are 1
    from mocdqn.io.checkpoint import save
    save(agent, tmp_path / "ck")
    loaded = mocdqn.load(tmp_path / "ck")
    assert loaded.config.time_features == mode
    np.testing.assert_array_equal(loaded.features(obs, np.zeros((4, 2)), t).numpy(),
                                  agent.features(obs, np.zeros((4, 2)), t).numpy())
