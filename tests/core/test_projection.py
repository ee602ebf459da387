"""The projection against worked C51 examples and a brute-force multilinear split."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch

from mocdqn.core.projection import project, project_points, project_scatter
from mocdqn.core.support import Support


def brute_force(probs: np.ndarray, rewards: np.ndarray, discounts: np.ndarray, support: Support) -> np.ndarray:
    """Atom by atom, corner by corner, in float64 Python: the definition of the split."""
    B, K = probs.shape
    d = support.n_objectives
    out = np.zeros((B, K))
    atoms = support.atoms
    for b in range(B):
        for k in range(K):
            per_axis = []  # [(index, weight), ...] for each objective
            for j in range(d):
                lo, hi, dz, n = support.v_min[j], support.v_max[j], support.delta[j], support.n_atoms[j]
                x = min(max(rewards[b, j] + discounts[b, j] * atoms[k, j], lo), hi)
                pos = (x - lo) / dz
                i0 = min(int(math.floor(pos)), n - 1)
                frac = pos - i0
                pairs = [(i0, 1.0 - frac)]
                if frac > 0:
                    pairs.append((i0 + 1, frac))
                per_axis.append(pairs)
            for corner in itertools.product(*per_axis):
                flat = int(np.ravel_multi_index([c[0] for c in corner], support.n_atoms))
                out[b, flat] += probs[b, k] * np.prod([c[1] for c in corner])
    return out


def test_dopamine_example_1_through_rewards_and_discounts():
    # grid [3,4,5,6,7]; reward -6 and discount 2 shift the atoms to [0,2,4,6,8]
    s = Support(v_min=[3], v_max=[7], n_atoms=[5])
    p = torch.tensor([[0.1, 0.2, 0.3, 0.2, 0.2]])
    out = project(p, torch.tensor([[-6.0]]), torch.tensor([[2.0]]), s)
    np.testing.assert_allclose(out.numpy(), [[0.3, 0.3, 0.0, 0.2, 0.2]], atol=1e-6)


def test_dopamine_example_2_through_rewards_and_discounts():
    # reward -3 and discount 1 shift the atoms to [0,1,2,3,4]
    s = Support(v_min=[3], v_max=[7], n_atoms=[5])
    p = torch.tensor([[0.1, 0.2, 0.1, 0.3, 0.3]])
    out = project(p, torch.tensor([[-3.0]]), torch.tensor([[1.0]]), s)
    np.testing.assert_allclose(out.numpy(), [[0.7, 0.3, 0.0, 0.0, 0.0]], atol=1e-6)


def test_d1_is_plain_c51():
    """For d = 1 the projection equals Bellemare et al.'s Algorithm 1, written out."""
    rng = np.random.default_rng(0)
    s = Support(v_min=[-10], v_max=[10], n_atoms=[51])
    B = 32
    p = rng.dirichlet(np.ones(51), size=B)
    r = rng.uniform(-3, 3, size=(B, 1))
    g = np.where(rng.random((B, 1)) < 0.2, 0.0, 0.99)
    z = s.axis(0)
    expected = np.zeros((B, 51))
    for b in range(B):
        for i in range(51):
            tz = np.clip(r[b, 0] + g[b, 0] * z[i], -10, 10)
            bj = (tz + 10) / s.delta[0]
            lo, up = int(np.floor(bj)), int(np.ceil(bj))
            if lo == up:
                expected[b, lo] += p[b, i]
            else:
                expected[b, lo] += p[b, i] * (up - bj)
                expected[b, up] += p[b, i] * (bj - lo)
    out = project(torch.tensor(p), torch.tensor(r), torch.tensor(g), s)
    np.testing.assert_allclose(out.numpy(), expected, atol=1e-10)


def _random_case(d: int, n: int, B: int, seed: int):
    rng = np.random.default_rng(seed)
    support = Support(v_min=rng.uniform(-5, 0, d).round(1), v_max=rng.uniform(1, 6, d).round(1), n_atoms=[n] * d)
    probs = rng.dirichlet(np.ones(support.n_total) * 0.3, size=B)
    rewards = rng.uniform(-2, 2, size=(B, d))
    discounts = np.full((B, d), 0.95)
    # exact-atom targets: reward a whole number of atom spacings, discount 1
    rewards[0] = np.array(support.delta) * 2
    discounts[0] = 1.0
    # clipped at both edges
    rewards[1] = np.array(support.v_max) + 3
    rewards[2] = np.array(support.v_min) - 3
    # terminal transitions: all mass on the (split) reward
    discounts[3] = 0.0
    discounts[4] = 0.0
    rewards[4] = np.array(support.v_min)  # exactly on the lower edge atom
    # per-objective mix: one objective terminal-like, one not
    discounts[5, 0] = 0.0
    return support, probs, rewards, discounts


@pytest.mark.parametrize("d, n", [(2, 7), (3, 5), (4, 4)])
@pytest.mark.parametrize("seed", [0, 1])
def test_matches_brute_force_multilinear_split(d, n, seed):
    support, probs, rewards, discounts = _random_case(d, n, B=8, seed=seed)
    expected = brute_force(probs, rewards, discounts, support)
    out = project(torch.tensor(probs), torch.tensor(rewards), torch.tensor(discounts), support).numpy()
    np.testing.assert_allclose(out, expected, atol=1e-9)
    np.testing.assert_allclose(out.sum(1), 1.0, atol=1e-6)
    # float32, as used in training, conserves mass to 1e-6 as well
    out32 = project(torch.tensor(probs, dtype=torch.float32), torch.tensor(rewards, dtype=torch.float32),
                    torch.tensor(discounts, dtype=torch.float32), support)
    assert (out32.sum(1) - 1).abs().max().item() < 1e-6
    np.testing.assert_allclose(out32.numpy(), expected, atol=1e-5)


@pytest.mark.parametrize("d, n", [(2, 9), (3, 6), (4, 4)])
def test_scatter_baseline_agrees(d, n):
    support, probs, rewards, discounts = _random_case(d, n, B=16, seed=3)
    a = project(torch.tensor(probs), torch.tensor(rewards), torch.tensor(discounts), support)
    b = project_scatter(torch.tensor(probs), torch.tensor(rewards), torch.tensor(discounts), support)
    np.testing.assert_allclose(a.numpy(), b.numpy(), atol=1e-9)


@pytest.mark.parametrize("d, n", [(1, 11), (2, 7), (3, 5)])
def test_groups_sharing_the_rows_match_the_brute_force_split_of_each_group(d, n):
    # [G, B, K]: G learners' distributions for the same B transitions share each row's kernels
    G = 3
    cases = [_random_case(d, n, B=8, seed=10 + g) for g in range(G)]
    support, _, rewards, discounts = cases[0]
    probs = np.stack([c[1] for c in cases])
    out = project(torch.tensor(probs), torch.tensor(rewards), torch.tensor(discounts), support)
    assert out.shape == probs.shape
    for g in range(G):
        np.testing.assert_allclose(out[g].numpy(), brute_force(probs[g], rewards, discounts, support), atol=1e-9)
    one = project(torch.tensor(probs[:1]), torch.tensor(rewards), torch.tensor(discounts), support)
    np.testing.assert_allclose(one[0].numpy(), out[0].numpy(), atol=1e-12)


def test_exact_atom_target_keeps_all_mass_on_that_atom():
    s = Support(v_min=[0, 0], v_max=[4, 4], n_atoms=[5, 5])
    p = torch.zeros(1, 25, dtype=torch.float64)
    p[0, 0] = 1.0  # delta at (0, 0)
    out = project(p, torch.tensor([[2.0, 3.0]], dtype=torch.float64), torch.ones(1, 2, dtype=torch.float64), s)
    assert out[0, 2 * 5 + 3].item() == 1.0
    assert out.sum().item() == 1.0


def test_upper_edge_keeps_mass():
    s = Support(v_min=[0], v_max=[1], n_atoms=[3])
    p = torch.tensor([[0.25, 0.25, 0.5]], dtype=torch.float64)
    out = project(p, torch.tensor([[0.5]], dtype=torch.float64), torch.ones(1, 1, dtype=torch.float64), s)
    # atoms 0, .5, 1 shift to .5, 1, 1.5 -> clipped to .5, 1, 1
    np.testing.assert_allclose(out.numpy(), [[0.0, 0.25, 0.75]])


def test_project_points_matches_project_of_a_delta():
    s = Support(v_min=[0, -2], v_max=[10, 2], n_atoms=[11, 9])
    pts = torch.tensor([[3.3, 0.25], [11.0, -1.0]], dtype=torch.float64)
    w = torch.tensor([0.4, 0.6], dtype=torch.float64)
    out = project_points(pts, w, s)
    assert abs(out.sum().item() - 1.0) < 1e-12
    # (3.3, .25): 0.7/0.3 between 3 and 4, 0.5/0.5 between 0 and 0.5
    grid = out.reshape(11, 9).numpy()
    assert grid[3, 4] == pytest.approx(0.4 * 0.7 * 0.5)
    assert grid[4, 5] == pytest.approx(0.4 * 0.3 * 0.5)
    assert grid[10, 2] == pytest.approx(0.6)  # clipped to the edge, on an atom


def test_bad_shapes_are_named():
    s = Support(v_min=[0, 0], v_max=[1, 1], n_atoms=[3, 3])
    with pytest.raises(ValueError, match="probs"):
        project(torch.ones(2, 8) / 8, torch.zeros(2, 2), torch.ones(2, 2), s)
    with pytest.raises(ValueError, match="rewards"):
        project(torch.ones(2, 9) / 9, torch.zeros(2, 3), torch.ones(2, 2), s)
    with pytest.raises(ValueError, match="probs"):
        project(torch.ones(1, 2, 2, 9) / 9, torch.zeros(2, 2), torch.ones(2, 2), s)
    with pytest.raises(ValueError, match="rewards"):  # groups share the rows: [G, B, K] with [B, d]
        project(torch.ones(3, 2, 9) / 9, torch.zeros(6, 2), torch.ones(6, 2), s)
