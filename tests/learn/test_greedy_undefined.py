"""The greedy choice when expected utilities are undefined (NaN or +-inf): never an arbitrary action."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.evaluation import decider
from mocdqn.learn.agent import UNDEFINED_ACTION, UndefinedGreedyAction, greedy_actions
from tests.learn.test_agent import delta_agent

NAN, INF = float("nan"), float("inf")


def test_greedy_actions_skip_undefined_scores_and_say_when_none_is_left():
    q = torch.tensor([
        [NAN, 1.0, 2.0],        # argmax alone picks the NaN (index 0)
        [2.0, INF, 1.0],        # +inf: the expectation does not exist, not "the best"
        [-INF, 3.0, 3.0],       # an illegal action (-inf); ties: the first best
        [NAN, -INF, INF],       # nothing defined
    ])
    assert torch.argmax(q[0]).item() == 0, "the silent choice this rule replaces"
    assert greedy_actions(q).tolist() == [2, 0, 1, UNDEFINED_ACTION]
    assert greedy_actions(q[0]).item() == 2          # one decision point: [A] -> []


def test_an_undefined_utility_has_no_greedy_action_and_walks_refuse_it():
    """r0/r1 is infinite where r1 = 0: the network puts (tiny) mass on every atom, so every action's E[u]
    is undefined there; the greedy action is None, act() and the exact walks say so and name the state."""
    task = mocdqn.make_task("toy")
    agent = delta_agent(task, mocdqn.utility("product"), {0: (5, 3), 1: (1, 5)})
    obs = np.int64(0)
    dist = agent.return_distribution(obs, [0.0, 0.0], 0, utility="expr:r0/r1")
    assert not np.isfinite(dist.expected_utility).any()
    assert dist.greedy_action is None
    with pytest.raises(UndefinedGreedyAction, match="undefined"):
        agent.act(obs, [0.0, 0.0], 0, utility="expr:r0/r1")
    decide = decider(agent, mocdqn.utility("expr:r0/r1", n_objectives=2), 0)
    with pytest.raises(UndefinedGreedyAction, match=r"at state .*\(t = 0\)"):
        decide([task.initial_state()], np.zeros((1, 2)), np.array([0]))
    # defined utilities choose as before
    assert agent.return_distribution(obs, [0.0, 0.0], 0, utility="expr:r0 + 2 * r1").greedy_action == 0
    assert decider(agent, None, 0)([task.initial_state()], np.zeros((1, 2)), np.array([0])) == [0]
