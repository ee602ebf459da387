"""The exact oracle against worked examples and brute force."""

from __future__ import annotations

import json
import math
from collections import deque

import numpy as np
import pytest
import torch

from mocdqn.envs import make_task
from mocdqn.envs.deep_sea_treasure import MAPS, ROCK
from mocdqn.envs.deep_sea_treasure_mocac import MOCAC_TREASURES
from mocdqn.exact.oracle import (
    Oracle,
    action_values,
    exact_optimum,
    fraction_of_optimum,
    normalised_score,
    optimal_action,
    return_distribution,
)

DST_MAP_ARRAYS = {name: m.array for name, m in MAPS.items()}

pytestmark = pytest.mark.filterwarnings("ignore:.*precision lowered.*")


def product(R):
    return R.prod(-1)


def debt_utility(debt=20.0, deadline=19.0, fee=1.0, penalty=-100.0):
    """The paper's DST utility with time read as -r1 (READING-NOTES item 10)."""

    def u(R):
        r0, time_ = R[..., 0], -R[..., 1]
        on_time = r0 - debt
        late = r0 - debt - ((time_ - deadline) ** 2 + fee)
        return torch.where(r0 >= debt, torch.where(time_ <= deadline, on_time, late), torch.full_like(r0, penalty))

    return u


def as_dict(distribution):
    return {tuple(round(x, 9) for x in ret): p for p, ret in distribution}


# ---- toy ---------------------------------------------------------------------------------------------


def test_toy_product_optimum():
    task = make_task("toy")
    opt = exact_optimum(task, product)
    assert opt.value == pytest.approx(15.0)
    assert opt.first_action == 0
    assert opt.worst == pytest.approx(11.0)
    assert opt.final_return == pytest.approx((5.0, 3.0))
    assert [(s.state, s.action, s.accrued, s.t) for s in opt.trajectory] == [((0,), 0, (0.0, 0.0), 0), ((1,), 0, (2.0, 0.0), 1)]
    np.testing.assert_allclose(action_values(task, product, (0,), None, 0), [15.0, 11.0])
    assert optimal_action(task, product, 0, (0.0, 0.0), 0) == 0
    json.dumps(opt.to_json())


def test_toy_return_distributions():
    task = make_task("toy")
    assert as_dict(return_distribution(task, (0,), 0, utility=product)) == {(5.0, 3.0): 1.0}
    assert as_dict(return_distribution(task, (0,), 1, utility=product)) == {(11.0, 1.0): 0.5, (1.0, 11.0): 0.5}


def test_toy_ser_prefers_the_gamble():
    """u(E[G]) ranks a1 first (36 > 15): the failure mode of NSW-Q-learning (READING-NOTES item 7)."""
    task = make_task("toy")
    ser = []
    for a in (0, 1):
        dist = return_distribution(task, (0,), a, utility=product)
        mean = sum(p * np.array(ret) for p, ret in dist)
        ser.append(float(product(torch.tensor(mean))))
    assert ser == pytest.approx([15.0, 36.0])
    assert int(np.argmax(ser)) == 1 != exact_optimum(task, product).first_action


def test_toy_discounted_uses_gamma_to_the_t():
    """With gamma = 0.9 the return of a0 is (2 + 0.9 * 3, 0.9 * 3); gamma^(t+1) would give 4.23 * 2.43, not 4.7 * 2.7."""
    task = make_task("toy", gamma=0.9)
    assert as_dict(return_distribution(task, (0,), 0, utility=product)) == {(4.7, 2.7): 1.0}
    assert as_dict(return_distribution(task, (0,), 1, utility=product)) == {(10.0, 1.0): 0.5, (1.0, 10.0): 0.5}
    opt = exact_optimum(task, product)
    assert opt.value == pytest.approx(4.7 * 2.7)
    np.testing.assert_allclose(action_values(task, product, (0,), None, 0), [4.7 * 2.7, 10.0])
    # From s2 the future return is discounted from t = 1: the critic sees (10, 0) or (0, 10).
    dist = return_distribution(task, (2,), 0, utility=product, accrued=(1.0, 1.0), t=1)
    assert as_dict(dist) == {(10.0, 0.0): 0.5, (0.0, 10.0): 0.5}
    np.testing.assert_allclose(action_values(task, product, (2,), (1.0, 1.0), 1), [10.0, 10.0])


def test_toy_accrued_changes_the_value():
    task = make_task("toy")
    np.testing.assert_allclose(action_values(task, product, (1,), (2.0, 0.0), 1), [15.0, 15.0])
    assert exact_optimum(task, product, state=(2,), accrued=(1.0, 1.0), t=1).value == pytest.approx(11.0)


def test_memo_does_not_leak_between_utilities():
    task = make_task("toy")
    assert exact_optimum(task, product).first_action == 0
    assert exact_optimum(task, lambda R: R.sum(-1)).first_action == 1  # 12 > 8
    oracle = Oracle(task, product)
    assert oracle.value() == pytest.approx(15.0) and oracle.value() == pytest.approx(15.0)


def test_horizon_truncates():
    task = make_task("toy", horizon=1)
    opt = exact_optimum(task, lambda R: R.sum(-1))
    assert opt.value == pytest.approx(2.0) and opt.first_action == 0 and opt.final_return == (2.0, 0.0)


def test_bad_queries_name_the_parameter():
    task = make_task("toy")
    with pytest.raises(ValueError, match="^accrued:"):
        action_values(task, product, (0,), (0.0,), 0)
    with pytest.raises(ValueError, match="^t:"):
        action_values(task, product, (0,), None, 2)
    with pytest.raises(ValueError, match="^utility:"):
        exact_optimum(task, lambda R: R)


# ---- fruit-tree: brute force over the 128 leaves -----------------------------------------------------


def _leaves(task):
    tree = task.make_env().unwrapped.tree
    return np.asarray(tree[2**7 - 1 :], dtype=np.float32).astype(np.float64)  # the env emits float32


@pytest.mark.parametrize(
    ("objectives", "gamma", "utility"),
    [
        ((0, 1, 2), 0.99, product),
        ((0, 1), 0.99, lambda R: R.max(-1).values),
        ((0, 1), 0.99, lambda R: R.min(-1).values),
        ((3, 5), 0.9, product),
        ((0, 1, 2, 3, 4, 5), 1.0, lambda R: torch.sqrt(R).sum(-1)),
    ],
)
def test_fruit_tree_matches_brute_force(objectives, gamma, utility):
    task = make_task("fruit-tree", objectives=objectives, gamma=gamma)
    returns = _leaves(task)[:, list(objectives)] * gamma**6  # the leaf's reward arrives at t = 6
    scores = utility(torch.tensor(returns)).numpy()
    opt = exact_optimum(task, utility)
    assert opt.value == pytest.approx(scores.max(), rel=1e-12)
    assert opt.worst == pytest.approx(scores.min(), rel=1e-12)
    last = opt.trajectory[-1]
    leaf = 2 * last.state[1] + last.action
    assert len(opt.trajectory) == 7 and last.state[0] == 6
    assert scores[leaf] == pytest.approx(scores.max(), rel=1e-12)
    np.testing.assert_allclose(opt.final_return, returns[leaf], rtol=1e-12)


# ---- deep-sea-treasure -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("deadline", "value", "treasure", "steps"),
    [(19.0, 3.7, 23.7, 19), (17.0, 2.4, 22.4, 17), (14.0, 0.3, 20.3, 14)],
)
def test_dst_debt_utility(deadline, value, treasure, steps):
    task = make_task("dst")
    opt = exact_optimum(task, debt_utility(deadline=deadline))
    assert opt.value == pytest.approx(value, abs=1e-5)  # the env's rewards are float32
    assert opt.final_return == pytest.approx((treasure, -steps), abs=1e-5)
    assert len(opt.trajectory) == steps
    assert opt.trajectory[0].state == (0, 0) and [s.t for s in opt.trajectory] == list(range(steps))


def _shortest_paths(sea: np.ndarray, start=(0, 0)) -> dict[tuple[int, int], int]:
    """BFS distance to every treasure, never passing through one (reaching it ends the episode)."""
    n_rows, n_cols = sea.shape
    dist, queue, found = {start: 0}, deque([start]), {}
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            nr, nc = r + dr, c + dc
            if 0 <= nr < n_rows and 0 <= nc < n_cols and sea[nr, nc] != ROCK and (nr, nc) not in dist:
                dist[(nr, nc)] = dist[(r, c)] + 1
                if sea[nr, nc] > 0:
                    found[(nr, nc)] = dist[(nr, nc)]
                else:
                    queue.append((nr, nc))
    return found


def test_mocac_bfs_finds_every_treasure_at_manhattan_distance():
    assert _shortest_paths(DST_MAP_ARRAYS["mocac"]) == {rc: rc[0] + rc[1] for rc in MOCAC_TREASURES}


@pytest.mark.parametrize(
    "utility",
    [
        debt_utility(debt=50.0, deadline=10.0),
        lambda R: R[..., 0] - 3.0 * (-R[..., 1] - 30.0).abs(),  # rewards arriving at t = 30: waiting pays
    ],
)
def test_mocac_matches_brute_force(utility):
    """Brute force: each treasure reached after any n >= its BFS distance steps (idling costs a step
    at a wall), or no treasure within the horizon."""
    task = make_task("dst", map="mocac")
    sea = DST_MAP_ARRAYS["mocac"]
    outcomes = [(float(np.float32(sea[rc])), -n) for rc, d in _shortest_paths(sea).items() for n in range(d, 101)]
    outcomes.append((0.0, -100.0))
    best = float(utility(torch.tensor(outcomes, dtype=torch.float64)).max())
    opt = exact_optimum(task, utility)
    assert opt.value == pytest.approx(best, abs=1e-9)
    assert float(utility(torch.tensor([opt.final_return], dtype=torch.float64))[0]) == pytest.approx(best, abs=1e-9)


@pytest.mark.parametrize("gamma", [0.95, (0.9, 0.97)])
def test_dst_discounted_matches_brute_force(gamma):
    """A treasure v reached in n steps returns (gamma0^(n-1) v, -sum_{k<n} gamma1^k); for a utility
    increasing in both, the shortest path to each treasure dominates."""
    task = make_task("dst", gamma=gamma)
    g0, g1 = task.gamma
    sea = DST_MAP_ARRAYS["default"]
    outcomes = [(float(np.float32(sea[rc])) * g0 ** (n - 1), -sum(g1**k for k in range(n))) for rc, n in _shortest_paths(sea).items()]
    outcomes.append((0.0, -sum(g1**k for k in range(100))))
    for utility in (debt_utility(debt=15.0, deadline=9.0), lambda R: torch.sqrt(R[..., 0]) + 0.3 * R[..., 1]):
        best = float(utility(torch.tensor(outcomes, dtype=torch.float64)).max())
        assert exact_optimum(task, utility).value == pytest.approx(best, abs=1e-9)


@pytest.mark.parametrize("m", ["default", "concave", "mirrored", "mocac"])
def test_dst_solves_every_map(m):
    # the time each takes is measured in benchmarks/oracle.py
    task = make_task("dst", map=m)  # fresh: includes stepping the real env to build the model
    opt = exact_optimum(task, debt_utility())
    assert opt.worst <= opt.value and opt.trajectory[0].state == task.initial_state()


def test_dst_return_distribution_is_the_optimal_path():
    task = make_task("dst")
    dist = return_distribution(task, (0, 0), 3, utility=debt_utility())
    assert len(dist) == 1 and dist[0][0] == pytest.approx(1.0)
    assert dist[0][1] == pytest.approx((23.7, -19.0), abs=1e-5)


# ---- scores ------------------------------------------------------------------------------------------


def test_fraction_of_optimum():
    assert fraction_of_optimum(15.0, 15.0) == 1.0
    assert fraction_of_optimum(11.0, 15.0) == pytest.approx(11 / 15)
    assert fraction_of_optimum(-200.0, -100.0) == pytest.approx(0.5)
    assert fraction_of_optimum(-100.0, -100.0) == 1.0
    # below zero against a positive optimum: still ordered (the DST penalty scores -100/3.7)
    assert fraction_of_optimum(-100.0, 3.7) == pytest.approx(-100 / 3.7)
    assert fraction_of_optimum(1.0, -3.0) == 1.0
    assert math.isnan(fraction_of_optimum(1.0, 0.0))


def test_normalised_score():
    assert normalised_score(15.0, 15.0, 11.0) == 1.0
    assert normalised_score(11.0, 15.0, 11.0) == 0.0
    assert normalised_score(-100.0, 3.7, -6561.7) == pytest.approx((6461.7) / (6565.4))
    assert math.isnan(normalised_score(1.0, 1.0, 1.0))


def test_shared_expansion_gives_the_same_answers_as_a_fresh_one():
    """The utility-independent expansion is cached per task and root; re-solving it for another
    utility must equal solving from scratch (caches cleared)."""
    import mocdqn
    from mocdqn.exact import oracle as oracle_mod

    task = mocdqn.make_task("deep-sea-treasure")
    specs = [f"dst-debt:debt=20,deadline={d}" for d in (15, 16, 17.5, 19)]
    warm = [oracle_mod.exact_optimum(task, mocdqn.utility(s)) for s in specs]
    warm_q = [oracle_mod.action_values(task, mocdqn.utility(s), (2, 3), (0.0, -7.0), 7) for s in specs]
    cold, cold_q = [], []
    for s in specs:
        oracle_mod._GRAPHS.clear()
        oracle_mod._MODELS.clear()
        cold.append(oracle_mod.exact_optimum(task, mocdqn.utility(s)))
        cold_q.append(oracle_mod.action_values(task, mocdqn.utility(s), (2, 3), (0.0, -7.0), 7))
    for w, c in zip(warm, cold):
        assert (w.value, w.first_action, w.final_return, w.worst) == (c.value, c.first_action, c.final_return, c.worst)
        assert w.trajectory == c.trajectory
    for w, c in zip(warm_q, cold_q):
        np.testing.assert_array_equal(w, c)
    assert [round(w.final_return[0], 4) for w in warm] == [20.3, 22.4, 22.4, 23.7]


def test_a_utility_that_is_nan_somewhere_is_a_clear_error():
    import mocdqn

    task = mocdqn.make_task("toy")
    with pytest.raises(ValueError, match=r"utility: is not a number \(NaN\) at the reachable return"):
        mocdqn.exact_optimum(task, mocdqn.utility("expr:(r0 - 5) / (r0 - 5)", n_objectives=2))
