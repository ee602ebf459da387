"""Distributed MO-CDQN: M learners as one batched network sharing one stream of experience."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.agent import Agent
from mocdqn.checkpoint import load, save
from mocdqn.config import default_config
from mocdqn.training import Trainer, categorical_targets, new_agent, train_run
from mocdqn.utilities import expand_family


def _weights(agent):
    return torch.cat([p.detach().reshape(-1) for p in agent.network.parameters()])


def test_one_learner_distributed_is_single_policy_mo_cdqn():
    task = mocdqn.make_task("fruit-tree", objectives=[0, 1])
    cfg = default_config(task.name, hidden=(16,), learning_starts=50, eval_every=10**6)
    a = train_run(task, ["product"], steps=300, seed=5, config=cfg, algorithm="mo-cdqn").agent
    b = train_run(task, ["product"], steps=300, seed=5, config=cfg, algorithm="distributed-mo-cdqn").agent
    assert a.algorithm == "mo-cdqn" and b.algorithm == "distributed-mo-cdqn"
    assert torch.equal(_weights(a), _weights(b))


def test_learners_share_one_batch_and_learn_independently():
    """One update of M = 3 learners equals three single-learner updates on the same batch indices."""
    task = mocdqn.make_task("deep-sea-treasure")
    cfg = default_config(task.name, hidden=(16,), learning_starts=10**6, eval_every=10**6)
    us = expand_family("dst-debt:debt=20,deadline=15|17|19")
    agent = new_agent(task, us, cfg, seed=0)
    tr = Trainer(agent, 0)
    tr.run(200, evaluate_at_end=False)                      # fill the shared replay, no updates yet
    assert tr.replay.size == 200                            # each transition stored once, for all learners
    batch = tr.replay.sample(32, tr.rng)
    online_before = agent.network.select([0, 1, 2])
    target = tr.target.select([0, 1, 2])
    stats = tr.update(batch)                                # the batched update of all three
    for m in range(3):
        single = Agent(task, agent.support, [us[m]], cfg, network=online_before.select([m]))
        t_net = target.select([m])
        x = single.features(batch.obs, batch.accrued, batch.t)
        acc = torch.as_tensor(batch.accrued)
        nxt = acc + single.gamma ** torch.as_tensor(batch.t).float()[:, None] * torch.as_tensor(batch.rewards)
        with torch.no_grad():
            p_next = torch.softmax(t_net(single.features(batch.next_obs, nxt.numpy(), batch.t + 1)), -1)
            _, tgt = categorical_targets(single, p_next, p_next, nxt, torch.as_tensor(batch.t) + 1,
                                         torch.as_tensor(batch.rewards), torch.as_tensor(batch.dones))
            logits = single.network(x)
            a = torch.as_tensor(batch.actions)
            la = logits[0, torch.arange(32), a]
            loss = -(tgt[0] * torch.log_softmax(la, -1)).sum(-1).mean()
        assert loss.item() == pytest.approx(float(stats.loss[m]), rel=1e-5)


def test_each_learner_bootstraps_with_its_own_utility():
    task = mocdqn.make_task("toy")
    cfg = default_config(task.name, hidden=(8,))
    agent = new_agent(task, ["product", "max"], cfg)
    last = agent.network.layers[-1]
    k = lambda p: int(np.argmin(((agent.support.atoms - np.asarray(p)) ** 2).sum(1)))
    with torch.no_grad():
        last.weight.zero_()
        last.bias.fill_(-50.0)
        for m in range(2):  # both learners predict a0 -> (5, 3), a1 -> (1, 11)
            last.bias[m, 0, k((5, 3))] = 50.0
            last.bias[m, 0, agent.support.n_total + k((1, 11))] = 50.0
        p = agent.probs(agent.features(np.array([0]), np.zeros((1, 2)), np.array([0])))
    a_star, _ = categorical_targets(agent, p, p, torch.zeros(1, 2), torch.tensor([0]), torch.zeros(1, 2), torch.zeros(1))
    assert a_star[:, 0].tolist() == [0, 1]     # product prefers (5, 3) = 15; max prefers (1, 11) = 11


def test_distributed_checkpoint_round_trip_and_nearest_learner(tmp_path):
    task = mocdqn.make_task("deep-sea-treasure")
    cfg = default_config(task.name, hidden=(16,), learning_starts=20, eval_every=10**6)
    us = expand_family("dst-debt:debt=20,deadline=15..19")
    agent = new_agent(task, us, cfg, seed=2, algorithm="distributed-mo-cdqn")
    Trainer(agent, 2).run(60, evaluate_at_end=False)
    save(agent, tmp_path / "d")
    loaded = load(tmp_path / "d")
    assert loaded.algorithm == "distributed-mo-cdqn"
    assert [lr.utility for lr in loaded.learners] == us
    obs = np.array([0, 0])
    # a trained-for utility picks its own learner
    d = loaded.return_distribution(obs, None, 0, utility="dst-debt:debt=20,deadline=17")
    assert (d.learner, d.answered_by) == (2, "learner")
    # an unseen deadline is answered by the nearest learner, re-scored by the asked utility
    d = loaded.return_distribution(obs, None, 0, utility={"name": "dst-debt", "params": {"debt": 20, "deadline": 18.4}})
    assert (d.learner, d.answered_by) == (3, "nearest-learner") and d.utility.params["deadline"] == 18.4
    # another family: learner 0's distributions, re-scalarised
    d = loaded.return_distribution(obs, None, 0, utility="expr:r0 + r1")
    assert d.answered_by == "rescalarised"
    np.testing.assert_array_equal(loaded.return_distribution(obs, None, 0, learner=4).probs,
                                  agent.return_distribution(obs, None, 0, learner=4).probs)


@pytest.mark.parametrize("n_learners,n_actions,n_atoms", [(1, 2, 7), (3, 4, 50), (5, 4, 650)])
def test_taken_action_logits_and_gradients_equal_the_full_output_layer(n_learners, n_actions, n_atoms):
    """The training step computes the output layer for the taken actions only; its logits
    and every parameter's gradient must equal the full forward pass gathered at them."""
    from mocdqn.network import DistributionNetwork

    gen = torch.Generator().manual_seed(0)
    net = DistributionNetwork(n_learners, 12, n_actions, n_atoms, (32, 16), generator=gen)
    x = torch.randn(64, 12, generator=gen)
    actions = torch.randint(0, n_actions, (64,), generator=gen)
    actions[actions == n_actions - 1] = 0        # one action absent from the batch
    target = torch.softmax(torch.randn(n_learners, 64, n_atoms, generator=gen), -1)
    full = net(x).gather(2, actions[None, :, None, None].expand(n_learners, 64, 1, n_atoms))[:, :, 0]
    taken = net.forward_actions(x, actions)
    assert torch.equal(taken, full)
    grads = []
    for logits in (full, taken):
        loss = -(target * torch.log_softmax(logits, -1)).sum(-1).mean(-1).sum()
        grads.append(torch.autograd.grad(loss, list(net.parameters())))
    for g_full, g_taken in zip(*grads):
        torch.testing.assert_close(g_taken, g_full, rtol=1e-5, atol=1e-7)
    # the absent action's output columns get exactly zero gradient
    w_grad = grads[1][-2].view(n_learners, -1, n_actions, n_atoms)
    assert torch.count_nonzero(w_grad[:, :, n_actions - 1]) == 0
