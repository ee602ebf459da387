"""Replay: rows kept once, uniform sampling, conditioning relabelling."""
from __future__ import annotations

import numpy as np
import pytest

from mocdqn.learn.replay import ReplayBuffer


def filled(n: int = 50, horizon: int = 10) -> ReplayBuffer:
    rb = ReplayBuffer(capacity=n, obs_shape=(2,), n_objectives=2, horizon=horizon)
    for i in range(n):
        t = i % horizon
        terminated = (i % 7) == 6
        rb.add(np.array([i, 0]), np.array([0.0, -t]), t, i % 4, np.array([1.0, -1.0]), np.array([i + 1, 0]),
               done=terminated or t + 1 >= horizon, terminated=terminated)
    return rb


def test_ring_buffer_overwrites_oldest():
    rb = filled(10)
    rb.add(np.array([99, 0]), np.zeros(2), 0, 1, np.zeros(2), np.zeros(2), False)
    assert len(rb) == 10 and rb.obs[0, 0] == 99 and rb.position == 1


def test_sampling_without_relabelling_returns_stored_rows():
    rb = filled()
    b = rb.sample(32, np.random.default_rng(0))
    np.testing.assert_array_equal(b.obs, rb.obs[b.indices])
    np.testing.assert_array_equal(b.t, rb.t[b.indices])
    np.testing.assert_array_equal(b.dones, rb.dones[b.indices])
    assert not b.relabelled.any()


def test_relabelling_swaps_only_the_conditioning_and_recomputes_episode_ends():
    rb = filled()
    b = rb.sample(256, np.random.default_rng(1), relabel_fraction=0.5)
    assert 0.3 < b.relabelled.mean() < 0.7
    # the transition itself is the stored one
    np.testing.assert_array_equal(b.obs, rb.obs[b.indices])
    np.testing.assert_array_equal(b.actions, rb.actions[b.indices])
    np.testing.assert_array_equal(b.next_obs, rb.next_obs[b.indices])
    # conditioning comes from some stored row, consistent with itself (accrued time = -t here)
    np.testing.assert_array_equal(b.accrued[:, 1], -b.t)
    # the episode ends where the env terminated or the relabelled time reaches the horizon
    ended = rb.terminated[b.indices] | (b.t + 1 >= rb.horizon)
    np.testing.assert_array_equal(b.dones.astype(bool)[b.relabelled], ended[b.relabelled])
    np.testing.assert_array_equal(b.dones[~b.relabelled], rb.dones[b.indices][~b.relabelled])
    assert (b.t[b.relabelled] != rb.t[b.indices][b.relabelled]).any()


def test_relabelling_needs_a_horizon():
    rb = ReplayBuffer(4, (1,), 1)
    rb.add(np.zeros(1), np.zeros(1), 0, 0, np.zeros(1), np.zeros(1), False)
    with pytest.raises(ValueError, match="relabel_fraction"):
        rb.sample(2, np.random.default_rng(0), relabel_fraction=0.5)


def test_prioritised_draws_follow_priorities_and_weights_correct_them():
    from mocdqn.learn.replay import PrioritizedReplayBuffer

    rb = PrioritizedReplayBuffer(capacity=100, obs_shape=(2,), n_objectives=2, horizon=10, alpha=1.0, epsilon=0.0)
    for i in range(6):
        rb.add(np.array([i, 0]), np.zeros(2), 0, 0, np.zeros(2), np.zeros(2), done=False)
    # every new row starts at the largest priority seen: all equal
    np.testing.assert_allclose(rb.tree[rb.leaves:rb.leaves + 6], 1.0)
    rb.update_priorities(np.arange(6), np.array([1.0, 1.0, 1.0, 1.0, 1.0, 5.0]))
    assert rb.tree[1] == pytest.approx(10.0)              # the root holds the total
    rng = np.random.default_rng(0)
    counts = np.zeros(6)
    for _ in range(400):
        idx, w = rb.draw(32, rng, beta=1.0)
        assert idx.max() < 6                              # never an empty row
        counts += np.bincount(idx, minlength=6)
        # (N P(i))^-1, normalised by the batch's largest: 1 for the p=1 rows, 1/5 for the p=5 row
        np.testing.assert_allclose(w[idx == 5], 0.2, rtol=1e-6)
        np.testing.assert_allclose(w[idx != 5], 1.0, rtol=1e-6)
    np.testing.assert_allclose(counts / counts.sum(), [0.1] * 5 + [0.5], atol=0.01)
    # a new row gets the largest priority seen so far
    rb.add(np.array([6, 0]), np.zeros(2), 0, 0, np.zeros(2), np.zeros(2), done=False)
    assert rb.tree[rb.leaves + 6] == pytest.approx(5.0)


def test_prioritised_training_sets_priorities_to_the_batch_losses():
    import mocdqn
    from mocdqn.learn.trainer import Trainer, new_agent

    task = mocdqn.make_task("toy")
    cfg = mocdqn.default_config(task.name, prioritized_replay=0.6, learning_starts=10)
    tr = Trainer(new_agent(task, ["product"], cfg, seed=0), seed=0)
    tr.run(40, evaluate_at_end=False)
    batch = tr.sample(41)
    assert batch.weights is not None and batch.weights.max() == pytest.approx(1.0)
    stats = tr.update(batch)
    leaves = tr.replay.tree[tr.replay.leaves + batch.indices]
    assert np.isfinite(stats.loss).all()
    # each drawn row's priority is now (its cross-entropy + epsilon)^alpha, not the initial maximum
    assert (leaves < tr.replay.max_priority ** 0.6).any()
    with pytest.raises(mocdqn.ConfigError, match="prioritized_replay"):
        mocdqn.default_config(task.name, prioritized_replay=1.5)
