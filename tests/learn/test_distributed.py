"""Distributed MO-CDQN: M learners as one batched network sharing one stream of experience."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.io.checkpoint import load, save
from mocdqn.learn.agent import Agent
from mocdqn.learn.config import default_config
from mocdqn.learn.targets import categorical_targets
from mocdqn.learn.trainer import Trainer, new_agent
from mocdqn.training import train_run
from mocdqn.utilities import expand_family


def _weights(agent):
    return torch.cat([p.detach().reshape(-1) for p in agent.network.parameters()])


def test_one_learner_distributed_is_single_policy_mo_cdqn():
    task = mocdqn.make_task("fruit-tree", objectives=[0, 1])
    cfg = default_config(task.name, hidden=(16,), learning_starts=50, eval_every=10**6)
    a = train_run(task, ["product"], steps=300, seed=5, config=cfg, algorithm="mo-cdqn").agent
    b = train_run(task, ["product"], steps=300, seed=5, config=cfg, algorithm="distributed-mo-cdqn").agent
    assert a.algorithm == "mo-cdqn" and b.algorithm == "distributed"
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
    def k(p):
        return int(np.argmin(((agent.support.atoms - np.asarray(p)) ** 2).sum(1)))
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
    assert loaded.algorithm == "distributed"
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


# ------------------------------------------------------------------ bootstrap across learners (GPI)
def _two_learner_case():
    """Toy task, learners u0 = objective 0 and u1 = objective 1; at s' learner 1's action 1 puts
    all mass on (9, 0), learner 0's own actions only reach (3, 0) and (0, 5)."""
    from mocdqn.learn.targets import categorical_targets
    from mocdqn.learn.trainer import new_agent

    task = mocdqn.make_task("toy")
    agent = new_agent(task, ["weighted:w=1,0", "weighted:w=0,1"], mocdqn.default_config("toy"), seed=0)
    s = agent.support
    K = s.n_total

    def delta(x, y):
        p = torch.zeros(K)
        p[int(np.argmin(((np.asarray(s.atoms) - np.array([x, y])) ** 2).sum(1)))] = 1.0
        return p

    p = torch.stack([torch.stack([delta(3, 0), delta(0, 5)]), torch.stack([delta(0, 4), delta(9, 0)])])[:, None]  # [M, 1, A, K]
    acc, t = torch.zeros(1, 2), torch.ones(1, dtype=torch.long)
    r, done = torch.zeros(1, 2), torch.zeros(1)
    own = categorical_targets(agent, p, p, acc, t, r, done)
    gpi = categorical_targets(agent, p, p, acc, t, r, done, across_learners=True)
    return p, own, gpi


def test_across_learners_a_learner_bootstraps_from_the_continuation_best_under_its_own_utility():
    p, (a_own, t_own), (a_gpi, t_gpi) = _two_learner_case()
    # own: learner 0 takes its action 0 (3 on objective 0), learner 1 its action 0 (4 on objective 1)
    torch.testing.assert_close(t_own[0, 0], p[0, 0, 0])
    # across: learner 0 takes learner 1's action 1, worth 9 on objective 0
    torch.testing.assert_close(t_gpi[0, 0], p[1, 0, 1])
    assert int(a_gpi[0, 0]) == 1
    # learner 1 scores (0, 5) from learner 0 above its own best (0, 4)
    torch.testing.assert_close(t_gpi[1, 0], p[0, 0, 1])
    torch.testing.assert_close(t_own[1, 0], p[1, 0, 0])


def test_across_learners_keeps_the_own_continuation_on_ties_and_equals_own_with_one_learner():
    from mocdqn.learn.targets import bootstrap_choice
    from mocdqn.learn.trainer import new_agent

    task = mocdqn.make_task("toy")
    agent = new_agent(task, ["weighted:w=1,0", "weighted:w=1,0.0000001"], mocdqn.default_config("toy"), seed=0)
    K = agent.support.n_total
    p = torch.softmax(torch.randn(1, 3, 2, K, generator=torch.Generator().manual_seed(0)), -1).expand(2, 3, 2, K)
    source, a = bootstrap_choice(agent, p.contiguous(), torch.zeros(3, 2), torch.ones(3, dtype=torch.long), None, True)
    assert source.tolist() == [[0, 0, 0], [1, 1, 1]]  # identical distributions: nobody switches
    one = new_agent(task, ["product"], mocdqn.default_config("toy"), seed=0)
    q = torch.softmax(torch.randn(1, 4, 2, K, generator=torch.Generator().manual_seed(1)), -1)
    own = bootstrap_choice(one, q, torch.zeros(4, 2), torch.ones(4, dtype=torch.long), None, False)
    gpi = bootstrap_choice(one, q, torch.zeros(4, 2), torch.ones(4, dtype=torch.long), None, True)
    assert torch.equal(own[0], gpi[0]) and torch.equal(own[1], gpi[1])


def test_nstep_one_step_across_learners_is_the_one_step_target():
    from mocdqn.learn.targets import categorical_targets, nstep_targets
    from mocdqn.learn.trainer import Trainer, new_agent

    task = mocdqn.make_task("dst")
    cfg = mocdqn.default_config(task.name, relabel_fraction=0.0, learning_starts=10)
    tr = Trainer(new_agent(task, ["dst-debt:debt=20,deadline=17", "dst-debt:debt=20,deadline=19"], cfg, seed=0), seed=0)
    tr.total_steps = 100
    for step in range(1, 80):
        tr.env_step(step)
        if step > 10:
            tr.update(tr.sample(step))  # learners that differ, so that switching can happen
    b = tr.sample(80)
    agent = tr.agent
    with torch.no_grad():
        multi = nstep_targets(agent, tr.target, None, tr.replay, b, 1, across_learners=True)
        t = torch.as_tensor(b.t)
        acc = torch.as_tensor(b.accrued) + torch.as_tensor(b.rewards)
        p = torch.softmax(tr.target(agent.features(b.next_obs, acc.numpy(), b.t + 1)), -1)
        _, one = categorical_targets(agent, p, p, acc, t + 1, torch.as_tensor(b.rewards), torch.as_tensor(b.dones),
                                     across_learners=True)
    torch.testing.assert_close(multi, one)


def test_bootstrap_from_is_validated_and_trains():
    with pytest.raises(mocdqn.ConfigError, match="bootstrap_from"):
        mocdqn.default_config("toy", bootstrap_from="others")
    from mocdqn.learn.trainer import Trainer, new_agent

    task = mocdqn.make_task("dst")
    for n in (1, 3):
        cfg = mocdqn.default_config(task.name, bootstrap_from="all", n_step=n, learning_starts=50)
        tr = Trainer(new_agent(task, ["dst-debt:debt=20,deadline=17", "dst-debt:debt=20,deadline=19"], cfg, seed=0), seed=0)
        tr.run(120, evaluate_at_end=False)
        assert tr.gradient_steps > 0 and np.isfinite(tr.last_stats.loss).all()
