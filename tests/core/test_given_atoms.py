"""Axes whose atoms are given (``Support(values=...)``, not evenly spaced): the grid, its JSON, its refusals,
and the projection against a brute-force split that searches the atoms one by one."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from mocdqn.core.projection import axis_kernel, project, project_points, project_scatter
from mocdqn.core.support import Support, SupportError

#: Deep-Sea-Treasure's treasures (default map) and no treasure: every return the treasure axis can take
DST_TREASURES = [0.0, 0.7, 8.2, 11.5, 14.0, 15.1, 16.1, 19.6, 20.3, 22.4, 23.7]


def brute_force(probs, rewards, discounts, support):
    """Atom by atom, corner by corner, in float64 Python, each axis's bracket found by walking its atoms."""
    B, K = probs.shape
    out = np.zeros((B, K))
    atoms = support.atoms
    for b in range(B):
        for k in range(K):
            per_axis = []
            for j in range(support.n_objectives):
                axis = list(support.axis(j))
                x = min(max(rewards[b, j] + discounts[b, j] * atoms[k, j], axis[0]), axis[-1])
                i0 = max(i for i in range(len(axis) - 1) if axis[i] <= x)
                frac = (x - axis[i0]) / (axis[i0 + 1] - axis[i0])
                pairs = [(i0, 1.0 - frac)] + ([(i0 + 1, frac)] if frac > 0 else [])
                per_axis.append(pairs)
            for corner in itertools.product(*per_axis):
                flat = int(np.ravel_multi_index([c[0] for c in corner], support.n_atoms))
                out[b, flat] += probs[b, k] * np.prod([c[1] for c in corner])
    return out


def _case(support, B, seed):
    rng = np.random.default_rng(seed)
    d, K = support.n_objectives, support.n_total
    probs = rng.dirichlet(np.ones(K), size=B)
    lo, hi = np.array(support.v_min), np.array(support.v_max)
    rewards = rng.uniform(lo - 0.3 * (hi - lo), 0.3 * (hi - lo), size=(B, d))
    discounts = rng.choice([0.0, 0.9, 1.0], size=(B, d))
    rewards[0] = support.atoms[3]
    discounts[0] = 0.0           # a terminal transition onto an atom
    return probs, rewards, discounts


def test_given_atoms_set_bounds_and_count_and_round_trip_through_json():
    s = Support(v_min=[None, -50], v_max=[None, 0], n_atoms=[None, 51], values=[DST_TREASURES, None])
    assert s.n_atoms == (11, 51) and s.v_min == (0.0, -50.0) and s.v_max == (23.7, 0.0)
    assert s.axis(0).tolist() == DST_TREASURES and s.axis(1)[:2].tolist() == [-50.0, -49.0]
    assert not s.uniform and Support(v_min=0, v_max=1, n_atoms=3).uniform
    data = s.to_json()
    assert data["values"] == [DST_TREASURES, None]
    assert Support.from_json(data) == s
    assert "values" not in Support(v_min=0, v_max=1, n_atoms=3).to_json()   # old checkpoints read alike


@pytest.mark.parametrize("kwargs, message", [
    (dict(values=[[0, 0.5, 0.5]]), "strictly increasing"),
    (dict(values=[[1.0]]), "at least 2"),
    (dict(values=[[0, float("inf")]]), "finite"),
    (dict(values=[[0, "x"]]), "list of numbers"),
    (dict(values=[[0, 1], None]), "v_min, v_max, n_atoms: needed"),
    (dict(v_min=[0, 0], v_max=[5, 1], n_atoms=[3, 2], values=[[0, 1, 3], None]), "v_max: objective 0 is 5.0"),
    (dict(v_min=[0, 0], v_max=[3, 1], n_atoms=[4, 2], values=[[0, 1, 3], None]), "n_atoms: objective 0 is 4"),
    (dict(v_min=0, v_max=1, n_atoms=3, n_objectives=2, values=[[0, 1]]), "one entry per objective"),
    (dict(v_min=0, v_max=1, n_atoms=3, values="0,1"), "one entry per objective"),
])
def test_bad_given_atoms_are_refused_naming_the_parameter(kwargs, message):
    with pytest.raises(SupportError, match=message):
        Support(**kwargs)


@pytest.mark.parametrize("seed", [0, 1])
def test_projection_onto_given_atoms_matches_the_brute_force_split(seed):
    s = Support(v_min=[None, -3], v_max=[None, 0], n_atoms=[None, 4], values=[[0, 0.7, 8.2, 11.5, 19.6], None])
    probs, rewards, discounts = _case(s, B=8, seed=seed)
    expected = brute_force(probs, rewards, discounts, s)
    args = torch.tensor(probs), torch.tensor(rewards), torch.tensor(discounts)
    out = project(*args, s).numpy()
    np.testing.assert_allclose(out, expected, atol=1e-9)
    np.testing.assert_allclose(project_scatter(*args, s).numpy(), expected, atol=1e-9)
    # groups [G, B, K] share the rows' kernels here too
    grouped = project(torch.tensor(np.stack([probs, probs[::-1]])), *args[1:], s).numpy()
    np.testing.assert_allclose(grouped[0], expected, atol=1e-9)
    np.testing.assert_allclose(grouped[1], brute_force(probs[::-1], rewards, discounts, s), atol=1e-9)


def test_given_atoms_at_even_spacing_project_as_the_even_grid():
    even = Support(v_min=[0, 0], v_max=[4, 2], n_atoms=[5, 3])
    given = Support(values=[[0, 1, 2, 3, 4], [0, 1, 2]])
    probs, rewards, discounts = _case(even, B=16, seed=5)
    args = torch.tensor(probs), torch.tensor(rewards), torch.tensor(discounts)
    np.testing.assert_allclose(project(*args, given).numpy(), project(*args, even).numpy(), atol=1e-12)
    np.testing.assert_allclose(axis_kernel(args[1][:, 0], args[2][:, 0], given, 0).numpy(),
                               axis_kernel(args[1][:, 0], args[2][:, 0], even, 0).numpy(), atol=1e-12)


def test_every_treasure_is_an_atom_so_its_mass_stays_whole():
    # a treasure of 19.6 on unit atoms is split 0.4 / 0.6 between 19 and 20 (and a debt of 19.3 then sees the
    # penalty on part of it); on the treasures' own atoms it is one atom
    s = Support(v_min=[None, -50], v_max=[None, 0], n_atoms=[None, 51], values=[DST_TREASURES, None])
    points = torch.tensor([[t, -19.0] for t in DST_TREASURES[1:]], dtype=torch.float64)
    for point in points:
        out = project_points(point[None], torch.ones(1, dtype=torch.float64), s)
        assert out.max().item() == 1.0
        assert tuple(s.atoms[int(out.argmax())]) == tuple(point.tolist())
    # a terminal step onto treasure 19.6 from any source distribution: all mass on (19.6, -1 + ...) atoms
    p = torch.full((1, s.n_total), 1.0 / s.n_total, dtype=torch.float64)
    out = project(p, torch.tensor([[19.6, -1.0]], dtype=torch.float64), torch.zeros(1, 2, dtype=torch.float64), s)
    assert out.reshape(s.n_atoms)[7, 49].item() == pytest.approx(1.0, abs=1e-12)
    # the split between two given atoms preserves the mean (linear interpolation)
    mid = project_points(torch.tensor([[17.0, -2.5]], dtype=torch.float64), torch.ones(1, dtype=torch.float64), s)
    assert (mid[:, None] * torch.as_tensor(s.atoms)).sum(0).tolist() == pytest.approx([17.0, -2.5])
