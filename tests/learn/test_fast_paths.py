"""The training speed work keeps the maths: lockstep environments, overlapped targets, batched kernels."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.core import Support
from mocdqn.core.projection import axis_kernel, axis_kernels, project
from mocdqn.learn.trainer import Trainer, new_agent
from mocdqn.utilities import UtilityStack, utility
from mocdqn.utilities.kernels import sorted_objectives


def _weights(net):
    return torch.cat([p.detach().reshape(-1) for p in net.parameters()])


def test_overlapped_steps_equal_the_same_schedule_done_one_after_the_other():
    """update_overlapped draws the next batch and computes its targets (second thread) before this
    step's gradient; done by hand in one thread, the same schedule gives bit-identical parameters."""
    task = mocdqn.make_task("deep-sea-treasure")
    cfg = mocdqn.default_config(task.name, hidden=(32,), learning_starts=10**6, eval_every=10**6)
    a = Trainer(new_agent(task, ["dst-debt:debt=20,deadline=19"], cfg, seed=1), seed=1)
    a.run(400, evaluate_at_end=False)                  # fills the replay; no gradient step yet
    b = copy.deepcopy(a)
    assert a.overlapping
    for _ in range(5):
        a.update_overlapped(400)
    # by hand: batch k+1 drawn and its targets computed before step k's gradient and soft update
    batch = b.sample(400)
    ahead = (batch, b.targets(batch))
    for _ in range(5):
        following = b.sample(400)
        nxt = (following, b.targets(following))
        b._learn(*ahead, soft_update=False)
        b._soft_update(cfg.tau)
        ahead = nxt
    assert torch.equal(_weights(a.agent.network), _weights(b.agent.network))
    assert torch.equal(_weights(a.target), _weights(b.target))
    # and the next batch a has drawn is the one b would use
    np.testing.assert_array_equal(a._ahead[0].indices, ahead[0].indices)


def test_overlap_is_off_where_targets_read_what_the_step_changes():
    task = mocdqn.make_task("deep-sea-treasure")
    for change in ({"n_step": 3}, {"double_dqn": True}, {"overlap_targets": False}):
        cfg = mocdqn.default_config(task.name, hidden=(8,), **change)
        assert not Trainer(new_agent(task, ["dst-debt"], cfg), 0).overlapping, change


def test_lockstep_environments_keep_each_episode_as_a_chain_of_rows():
    """Eight environments interleave their rows; next_offset leads from each row to the same
    environment's next step: time goes up by one and the accrued return by gamma^t r."""
    task = mocdqn.make_task("deep-sea-treasure")
    cfg = mocdqn.default_config(task.name, hidden=(8,), learning_starts=10**6, eval_every=10**6)
    tr = Trainer(new_agent(task, ["dst-debt"], cfg, seed=0), seed=0)
    assert tr.n_envs == 8
    tr.run(600, evaluate_at_end=False)
    rb = tr.replay
    linked = np.flatnonzero(rb.next_offset[:rb.size] > 0)
    assert len(linked) > 300
    nxt = (linked + rb.next_offset[linked]) % rb.capacity
    np.testing.assert_array_equal(rb.t[nxt], rb.t[linked] + 1)
    np.testing.assert_allclose(rb.accrued[nxt], rb.accrued[linked] + rb.rewards[linked], atol=1e-5)  # gamma = 1
    np.testing.assert_array_equal(rb.obs[nxt], rb.next_obs[linked])
    assert not rb.dones[linked].any()                   # an ended episode links to nothing
    assert (rb.next_offset[linked] == 8).mean() > 0.9   # mostly the next pass of the same environment


def test_the_loop_lands_on_every_evaluation_and_keeps_the_update_to_data_ratio():
    task = mocdqn.make_task("fruit-tree")
    cfg = mocdqn.default_config(task.name, hidden=(8,), learning_starts=100, train_frequency=3, eval_every=250,
                                eval_episodes=1)
    seen = []
    tr = Trainer(new_agent(task, ["product"], cfg), 0, evaluate=lambda agent: [agent.steps])
    tr.run(1_000, on_eval=lambda step, got, _: seen.append((step, got[0])))
    assert seen == [(250, 250), (500, 500), (750, 750), (1000, 1000)]   # 250 is no multiple of 8
    assert tr.gradient_steps == (1_000 - 100) // 3                         # as with one environment


@pytest.mark.parametrize("d", [2, 3, 5, 8, 9])
def test_the_sorting_network_sorts(d):
    x = torch.randn(40, 7, d, dtype=torch.float64)
    x[0, 0] = 1.0                                       # ties
    got = torch.stack(sorted_objectives(x), -1)
    torch.testing.assert_close(got, x.sort(-1).values, rtol=0, atol=0)
    # objective-major views (how the agent's translated atoms are laid out) sort the same
    view = x.transpose(-1, -2).contiguous().transpose(-1, -2)
    torch.testing.assert_close(torch.stack(sorted_objectives(view), -1), got, rtol=0, atol=0)


def test_a_utility_stack_keeps_its_parameters_and_equals_each_utility():
    us = [utility("ggi:w=0.7,0.3"), utility("weighted:w=0.2,0.8"), utility("ggi:w=0.5,0.5"),
          utility("expr:r0*r1")]
    stack = UtilityStack(us)
    r = torch.randn(6, 11, 2)
    for _ in range(2):                                  # the second call reuses the stacked parameters
        out = stack(r)
        for m, u in enumerate(us):
            torch.testing.assert_close(out[m], u(r))
    assert len(stack._params) == 2                      # ggi and weighted: one entry each


def test_all_axis_kernels_at_once_equal_each_axis_kernel():
    s = Support(v_min=[-3.0, 0.0, 19.9], v_max=[4.0, 10.0, 23.7], n_atoms=[8, 21, 39])
    gen = torch.Generator().manual_seed(0)
    rewards = torch.rand(17, 3, generator=gen, dtype=torch.float64) * 6 - 3
    rewards[0] = torch.tensor([1.0, 0.5, 0.1], dtype=torch.float64)       # on atoms: (1, 0) splits
    discounts = torch.full((17, 3), 0.9, dtype=torch.float64)
    discounts[:3] = 0.0
    discounts[3:5] = 1.0
    w = axis_kernels(rewards, discounts, s)
    for j, n in enumerate(s.n_atoms):
        torch.testing.assert_close(w[:, j, :n, :n], axis_kernel(rewards[:, j], discounts[:, j], s, j),
                                   rtol=0, atol=1e-12)
    # and the projection keeps each row's mass
    p = torch.rand(2, 17, s.n_total, generator=gen, dtype=torch.float64).softmax(-1)
    torch.testing.assert_close(project(p, rewards, discounts, s).sum(-1), torch.ones(2, 17, dtype=torch.float64))


def test_multi_step_targets_follow_each_environment_through_interleaved_rows():
    """Four environments interleave their rows; the n-step targets equal those of the same transitions
    stored one environment after the other (one stream each, cut between them)."""
    from mocdqn.learn.replay import Batch, ReplayBuffer
    from mocdqn.learn.targets import nstep_targets

    task = mocdqn.make_task("deep-sea-treasure")
    cfg = mocdqn.default_config(task.name, hidden=(16,), n_envs=4, n_step=3, relabel_fraction=0.0,
                                learning_starts=10**6, eval_every=10**6)
    tr = Trainer(new_agent(task, ["dst-debt:debt=20,deadline=19", "dst-debt:debt=20,deadline=17"], cfg, seed=2),
                 seed=2)
    tr.run(400, evaluate_at_end=False)              # 100 passes of 4: row r is environment r % 4's
    rb = tr.replay
    by_env = ReplayBuffer(rb.capacity, rb.obs.shape[1:], 2, rb.horizon)
    where = {}
    for e in range(4):
        for r in range(e, rb.size, 4):
            where[r] = by_env.position
            by_env.add(rb.obs[r], rb.accrued[r], int(rb.t[r]), int(rb.actions[r]), rb.rewards[r], rb.next_obs[r],
                       bool(rb.dones[r]), terminated=bool(rb.terminated[r]))
        by_env.mark_cut()                           # the next environment's rows are not this episode

    def batch(buffer, rows):
        idx = np.asarray(rows)
        return Batch(idx, buffer.obs[idx], buffer.accrued[idx], buffer.t[idx], buffer.actions[idx],
                     buffer.rewards[idx], buffer.next_obs[idx], buffer.dones[idx], np.zeros(len(idx), dtype=bool))

    rows = list(range(0, 360))                      # rows whose environments go on for a while after them
    with torch.no_grad():
        interleaved = nstep_targets(tr.agent, tr.target, None, rb, batch(rb, rows), 3)
        one_by_one = nstep_targets(tr.agent, tr.target, None, by_env, batch(by_env, [where[r] for r in rows]), 3)
    torch.testing.assert_close(interleaved, one_by_one, rtol=0, atol=0)
    assert (rb.next_offset[rows] == 4).sum() > 250  # the chains really run across interleaved rows
