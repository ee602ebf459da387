"""mocdqn.evaluation's exact walks: every outcome of the greedy policy, the true distribution a critic
estimates, and the total variation between the two, against hand values on the toy MO-MDP."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.evaluation import decider, exact_greedy_esr, one_by_one, total_variation, true_return_distribution
from mocdqn.exact.walks import outcomes
from mocdqn.learn.trainer import new_agent


@pytest.fixture(scope="module")
def toy_agent():
    torch.manual_seed(0)
    task = mocdqn.make_task("toy")
    return new_agent(task, [mocdqn.utility("product", n_objectives=2)], mocdqn.default_config("toy"), seed=0)


def test_true_distribution_at_s0_is_the_hand_one(toy_agent):
    """After the first action everything is forced (s1, s2 have one action): a0 -> (5, 3); a1 ->
    (11, 1) or (1, 11), 0.5 each, whatever the (untrained) network says."""
    points, probs = true_return_distribution(toy_agent, (0,), 0)
    assert points.tolist() == [[5.0, 3.0]] and probs.tolist() == [1.0]
    points, probs = true_return_distribution(toy_agent, (0,), 1)
    assert sorted(zip(map(tuple, points.tolist()), probs.tolist())) == [((1.0, 11.0), 0.5), ((11.0, 1.0), 0.5)]
    # discounted from t: with accrued (1, 1) at s2, t = 1 (gamma = 1), z is the step's reward
    points, probs = true_return_distribution(toy_agent, (2,), 0, [1.0, 1.0], 1)
    assert sorted(map(tuple, points.tolist())) == [(0.0, 10.0), (10.0, 0.0)]


def test_exact_greedy_esr_is_the_greedy_first_actions_hand_value(toy_agent):
    hand = {"product": (15.0, 11.0), "expr:r0": (5.0, 6.0), "expr:r0 * r0": (25.0, 61.0)}
    for spec, values in hand.items():
        u = mocdqn.utility(spec, n_objectives=2)
        greedy = toy_agent.return_distribution(np.int64(0), None, 0, utility=u).greedy_action
        assert exact_greedy_esr(toy_agent, (0,), utility=u) == pytest.approx(values[greedy])
    # a decide hook replaces the greedy choice: always the gamble
    assert exact_greedy_esr(toy_agent, (0,), decide=lambda s, acc, k: 1) == pytest.approx(11.0)


def test_outcome_walk_gives_up_past_its_budget(toy_agent):
    decide = one_by_one(decider(toy_agent))
    assert outcomes(toy_agent.task, decide, (0,), max_nodes=1) is None
    probs, returns = outcomes(toy_agent.task, decide, (0,), first_action=1)
    assert probs.sum() == pytest.approx(1.0) and returns.shape == (2, 2)


def test_total_variation_is_zero_on_the_truth_and_one_off_it(toy_agent):
    support = toy_agent.support
    points, probs = np.array([[5.0, 3.0], [1.0, 11.0]]), np.array([0.25, 0.75])
    exact = np.zeros(support.n_total)
    exact[5 * 12 + 3], exact[1 * 12 + 11] = 0.25, 0.75            # the toy's integer grid, objective 0 slowest
    assert total_variation(support, exact, points, probs) == pytest.approx(0.0)
    elsewhere = np.zeros(support.n_total)
    elsewhere[0] = 1.0
    assert total_variation(support, elsewhere, points, probs) == pytest.approx(1.0)
    half = 0.5 * exact + 0.5 * elsewhere
    assert total_variation(support, half, points, probs) == pytest.approx(0.5)
