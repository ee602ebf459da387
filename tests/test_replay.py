"""Replay: rows kept once, uniform sampling, conditioning relabelling."""
from __future__ import annotations

import numpy as np
import pytest

from mocdqn.replay import ReplayBuffer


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
