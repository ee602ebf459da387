"""The ESR baselines: hand-computed updates, the toy MO-MDP learned in seconds, config validation."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.baselines import (
    EUPG,
    MOCAC,
    NSWQ,
    EUPGConfig,
    MOCACConfig,
    NSWQConfig,
    evaluate_policy,
    train_baseline,
)
from mocdqn.baselines.eupg import (
    Episode,
    accrued_and_future,
    learning_signal,
    reinforce_loss,
)
from mocdqn.baselines.mocac import advantage, critic_target, expected_utility
from mocdqn.baselines.nsw_q import nash_welfare, nsw_greedy, td_update

torch.set_num_threads(1)

PRODUCT = mocdqn.utility("product", n_objectives=2)


@pytest.fixture(scope="module")
def toy():
    return mocdqn.make_task("toy")


@pytest.fixture(scope="module")
def toy_discounted():
    return mocdqn.make_task("toy", gamma=0.9)


def _onehot(i: int, n: int = 6) -> list[float]:
    return [1.0 if j == i else 0.0 for j in range(n)]


# ------------------------------------------------------------------------------------------- EUPG
def test_accrued_and_future_by_hand():
    rewards = torch.tensor([[1.0, 0.0], [2.0, 1.0], [0.0, 4.0]], dtype=torch.float64)
    gamma = torch.tensor([0.5, 1.0], dtype=torch.float64)
    acc, fut = accrued_and_future(rewards, gamma)
    # discounted rewards: (1, 0), (1, 1), (0, 4)
    assert acc.tolist() == [[0.0, 0.0], [1.0, 0.0], [2.0, 1.0]]
    assert fut.tolist() == [[2.0, 5.0], [1.0, 5.0], [0.0, 4.0]]
    # every step's signal is the utility of the episode's return (2, 5): 10
    assert learning_signal(rewards, gamma, PRODUCT).tolist() == [10.0, 10.0, 10.0]


def test_eupg_update_matches_hand_reinforce_gradient(toy_discounted):
    """One plain-SGD step of EUPG on the 2-step episode s0 -a0-> s1 -a0-> s3 with gamma 0.9 equals
    minus the gradient of  -(log pi(a0|x0) + log pi(a0|x1)) * (u(G) - b)  written out by hand."""
    task = toy_discounted
    learner = EUPG(task, PRODUCT, EUPGConfig(hidden=(5,), baseline_decay=0.5, max_grad_norm=1e9), seed=3)
    learner.baseline = 2.0
    net = learner.policy.network
    before = [p.detach().clone() for p in net.parameters()]
    learner.optimizer = torch.optim.SGD(net.parameters(), lr=1.0)

    # hand-written features: one-hot state, accrued / 11 (the toy grid's scale), t / horizon (2)
    x0 = torch.tensor([_onehot(0) + [0.0, 0.0, 0.0]])
    x1 = torch.tensor([_onehot(1) + [2.0 / 11, 0.0, 0.5]])
    g_return = (2.0 + 0.9 * 3.0) * (0.0 + 0.9 * 3.0)            # u((4.7, 2.7)) = 12.69
    hand = [p.detach().clone().requires_grad_(True) for p in net.parameters()]

    def logits(x):
        w1, b1, w2, b2 = hand
        return torch.relu(x @ w1.T + b1) @ w2.T + b2

    log_pi0 = torch.log_softmax(logits(x0), -1)[0, 0]
    log_pi1 = torch.log_softmax(logits(x1).masked_fill(torch.tensor([[False, True]]), -math.inf), -1)[0, 0]
    hand_loss = -(log_pi0 + log_pi1) * (g_return - 2.0)
    hand_loss.backward()

    episode = Episode(obs=np.array([0, 1]), accrued=np.array([[0.0, 0.0], [2.0, 0.0]]), t=np.array([0, 1]),
                      actions=np.array([0, 0]), rewards=np.array([[2.0, 0.0], [3.0, 3.0]]))
    loss = learner.update([episode])
    assert loss == pytest.approx(float(hand_loss.detach()), rel=1e-5)
    for p0, p1, h in zip(before, net.parameters(), hand):
        torch.testing.assert_close(p1.detach() - p0, -h.grad, rtol=1e-5, atol=1e-6)
    # at s1 only a0 is legal: log pi = 0 there, so the second step carries no gradient
    assert float(log_pi1.detach()) == pytest.approx(0.0, abs=1e-7)
    # running-mean baseline: 0.5 * 2 + 0.5 * 12.69
    assert learner.baseline == pytest.approx(0.5 * 2.0 + 0.5 * g_return)


def test_reinforce_loss_averages_over_episodes():
    logp = torch.tensor([-1.0, -2.0, -0.5])
    signal = torch.tensor([3.0, 3.0, 1.0])
    # -(1/2) * (-1*(3-1) + -2*(3-1) + -0.5*(1-1)) = 3
    assert float(reinforce_loss(logp, signal, baseline=1.0, n_episodes=2)) == pytest.approx(3.0)


# ------------------------------------------------------------------------------------------ MOCAC
def _delta(support: mocdqn.Support, point) -> torch.Tensor:
    atoms = torch.as_tensor(support.atoms)
    p = torch.zeros(support.n_total, dtype=torch.float64)
    p[int(torch.nonzero((atoms == torch.tensor(point, dtype=atoms.dtype)).all(-1))[0, 0])] = 1.0
    return p


def test_critic_target_is_projection_of_the_actor_mixture(toy):
    support = mocdqn.Support(**toy.default_support())
    z_a0, z_a1 = _delta(support, (3, 3)), _delta(support, (0, 0))
    p_next = torch.stack([z_a0, z_a1])[None]                                     # [1, 2, K]
    pi_next = torch.tensor([[0.25, 0.75]], dtype=torch.float64)
    rewards = torch.tensor([[2.0, 0.0]], dtype=torch.float64)
    gamma = torch.tensor([1.0, 1.0], dtype=torch.float64)
    target = critic_target(p_next, pi_next, rewards, torch.tensor([0.0]), gamma, support)
    hand = 0.25 * _delta(support, (5, 3)) + 0.75 * _delta(support, (2, 0))
    torch.testing.assert_close(target[0], hand)
    mixture = (0.25 * z_a0 + 0.75 * z_a1)[None]
    torch.testing.assert_close(target, mocdqn.project(mixture, rewards, gamma[None], support))
    # terminal: everything on the reward
    terminal = critic_target(p_next, pi_next, rewards, torch.tensor([1.0]), gamma, support)
    torch.testing.assert_close(terminal[0], _delta(support, (2, 0)))


def test_actor_advantage_by_hand(toy):
    support = mocdqn.Support(**toy.default_support())
    atoms = support.atoms_tensor(torch.float64)
    z = torch.stack([_delta(support, (5, 3)), 0.5 * _delta(support, (11, 1)) + 0.5 * _delta(support, (1, 11))])[None]
    gamma = torch.tensor([1.0, 1.0], dtype=torch.float64)
    q = expected_utility(z, atoms, torch.zeros(1, 2, dtype=torch.float64), torch.tensor([0]), gamma, PRODUCT)
    assert q[0].tolist() == pytest.approx([15.0, 11.0])
    pi = torch.tensor([[0.5, 0.5]], dtype=torch.float64)
    assert advantage(q, pi, torch.tensor([0])).item() == pytest.approx(2.0)   # 15 - 13
    assert advantage(q, pi, torch.tensor([1])).item() == pytest.approx(-2.0)
    # accrued (1, 1) at t = 1 with gamma 0.5: (3.5, 2.5) -> 8.75; (6.5, 1.5), (1.5, 6.5) -> 9.75
    q2 = expected_utility(z, atoms, torch.ones(1, 2, dtype=torch.float64), torch.tensor([1]), gamma * 0.5, PRODUCT)
    assert q2[0].tolist() == pytest.approx([8.75, 9.75])
    assert advantage(q2, torch.tensor([[0.2, 0.8]], dtype=torch.float64), torch.tensor([0])).item() == \
        pytest.approx(8.75 - (0.2 * 8.75 + 0.8 * 9.75))
    # an illegal action (pi = 0) with q = -inf does not poison the value
    q3 = torch.tensor([[3.0, -math.inf]])
    assert advantage(q3, torch.tensor([[1.0, 0.0]]), torch.tensor([0])).item() == 0.0


def test_mocac_update_critic_loss_is_cross_entropy_to_projected_target(toy):
    learner = MOCAC(toy, PRODUCT, MOCACConfig(actor_hidden=(4,), critic_hidden=(4,)), seed=1)
    support = learner.support
    # s1 at t = 1 with accrued (2, 0), a0, reward (3, 3), terminal; s0 at t = 0, a1, reward (1, 1) -> s2
    rollout = [(np.int64(1), np.array([2.0, 0.0]), 1, 0, np.array([3.0, 3.0]), np.int64(3), np.array([5.0, 3.0]), True),
               (np.int64(0), np.array([0.0, 0.0]), 0, 1, np.array([1.0, 1.0]), np.int64(2), np.array([1.0, 1.0]), False)]
    with torch.no_grad():
        p_s2 = learner.critic_probs(learner.critic, np.array([2]), np.array([[1.0, 1.0]]), np.array([1]))[0]
        pi_s2 = learner.policy.probs(np.int64(2), np.array([1.0, 1.0]), 1)
        assert pi_s2.tolist() == [1.0, 0.0]                                  # only a0 is legal at s2
        target_s2 = mocdqn.project(p_s2[0][None].double(), torch.tensor([[1.0, 1.0]], dtype=torch.float64),
                                   torch.ones(1, 2, dtype=torch.float64), support)[0]
        target_s1 = _delta(support, (3, 3))
        p_now = learner.critic_probs(learner.critic, np.array([1, 0]), np.array([[2.0, 0.0], [0.0, 0.0]]),
                                     np.array([1, 0]))
        hand = -0.5 * ((target_s1 * torch.log(p_now[0, 0].double())).sum()
                       + (target_s2 * torch.log(p_now[1, 1].double())).sum())
    losses = learner.update(rollout)
    assert losses["critic_loss"] == pytest.approx(float(hand), rel=1e-5)


def test_mocac_actor_step_matches_hand_advantage_gradient(toy):
    """Plain-SGD actor step = minus the gradient of -A log pi(a) - beta H[pi], with A from the updated critic."""
    beta = 0.05
    learner = MOCAC(toy, PRODUCT, MOCACConfig(actor_hidden=(4,), critic_hidden=(4,), entropy_coef=beta,
                                              max_grad_norm=1e9), seed=2)
    net = learner.policy.network
    before = [p.detach().clone() for p in net.parameters()]
    learner.actor_opt = torch.optim.SGD(net.parameters(), lr=1.0)
    rollout = [(np.int64(0), np.array([0.0, 0.0]), 0, 1, np.array([1.0, 1.0]), np.int64(2), np.array([1.0, 1.0]), False)]
    hand = [p.detach().clone().requires_grad_(True) for p in net.parameters()]
    learner.update(rollout)
    with torch.no_grad():  # the critic after its own step scores the actions
        p_s0 = learner.critic_probs(learner.critic, np.array([0]), np.zeros((1, 2)), np.array([0]))[0].double()
        returns = learner.support.atoms_tensor(torch.float64)                         # accrued 0, t = 0
        q = (p_s0 * PRODUCT(returns)[None, :]).sum(-1)                                # [A]
    w1, b1, w2, b2 = hand
    x0 = torch.tensor([_onehot(0) + [0.0, 0.0, 0.0]])
    logp = torch.log_softmax(torch.relu(x0 @ w1.T + b1) @ w2.T + b2, -1)[0].double()
    pi = logp.exp()
    adv = q[1] - (pi.detach() * q).sum()
    loss = -adv * logp[1] - beta * -(pi * logp).sum()
    loss.backward()
    for p0, p1, h in zip(before, net.parameters(), hand):
        torch.testing.assert_close(p1.detach() - p0, -h.grad.float(), rtol=1e-4, atol=1e-6)


# ----------------------------------------------------------------------------------------- NSW-Q
def test_nash_welfare_and_greedy_by_hand():
    gamma = np.array([1.0, 1.0])
    q = np.array([[5.0, 3.0], [6.0, 6.0]])
    assert nash_welfare(q, np.zeros(2), 0, gamma, 1e-6).tolist() == pytest.approx([math.log(15), math.log(36)])
    assert nsw_greedy(q, np.zeros(2), 0, gamma, 1e-6, np.array([True, True])) == 1
    assert nsw_greedy(q, np.zeros(2), 0, gamma, 1e-6, np.array([True, False])) == 0
    # the accrued return decides: q = [(0, 5), (5, 0)]
    q2 = np.array([[0.0, 5.0], [5.0, 0.0]])
    assert nsw_greedy(q2, np.array([10.0, 0.0]), 0, gamma, 1e-6, np.array([True, True])) == 0
    assert nsw_greedy(q2, np.array([0.0, 10.0]), 0, gamma, 1e-6, np.array([True, True])) == 1
    # gamma^t scales the future: at t = 2 with gamma 0.5, (1, 1) + 0.25 * (4, 0) = (2, 1) -> log 2
    assert nash_welfare(np.array([[4.0, 0.0]]), np.ones(2), 2, np.array([0.5, 0.5]), 1e-6)[0] == \
        pytest.approx(math.log(2.0))


def test_nsw_q_update_by_hand(toy_discounted):
    learner = NSWQ(toy_discounted, PRODUCT, NSWQConfig(learning_rate=0.5), seed=0)
    policy = learner.policy
    policy.row(np.int64(1), 1)[0] = [3.0, 3.0]
    policy.row(np.int64(0), 0)[0] = [1.0, 0.0]
    # Q(s0, a0) <- (1, 0) + 0.5 * ((2, 0) + 0.9 * (3, 3) - (1, 0)) = (2.85, 1.35)
    new = learner.update(np.int64(0), np.zeros(2), 0, 0, np.array([2.0, 0.0]), np.int64(1), done=False)
    assert new.tolist() == pytest.approx([2.85, 1.35])
    # terminal: no bootstrap. Q(s1, a0) <- (3, 3) + 0.5 * ((3, 3) - (3, 3)) = (3, 3); from zeros: 0.5 * r
    new = learner.update(np.int64(2), np.array([1.0, 1.0]), 1, 0, np.array([10.0, 0.0]), np.int64(4), done=True)
    assert new.tolist() == pytest.approx([5.0, 0.0])
    # a'* is chosen at s' with the updated accrued return G_acc + gamma^t r and time t + 1
    calls = []
    act = learner.policy.act
    learner.policy.act = lambda obs, acc, t, **kw: calls.append((int(obs), acc.tolist(), t)) or act(obs, acc, t, **kw)
    learner.update(np.int64(1), np.array([1.0, 2.0]), 1, 0, np.array([3.0, 3.0]), np.int64(0), done=False)
    assert calls[0][0] == 0 and calls[0][1] == pytest.approx([3.7, 4.7]) and calls[0][2] == 2
    assert td_update(np.zeros(2), np.array([1.0, 2.0]), np.array([4.0, 4.0]), np.array([0.5, 1.0]), 1.0).tolist() \
        == [3.0, 6.0]


# -------------------------------------------------------------------------------- learning the toy
def _first_action(policy, task) -> int:
    return policy.act(task.observation(task.initial_state()), None, 0, greedy=True)


@pytest.mark.parametrize(("name", "steps"), [("eupg", 2_000), ("mocac", 4_000)])
def test_esr_baselines_learn_the_toy(toy, name, steps):
    """EUPG and MOCAC optimise the ESR: a0 (u = 15 for sure) beats the gamble a1 (u = 11 either way)."""
    results = {}
    for seed in range(5):
        result = train_baseline(name, toy, PRODUCT, steps=steps, seed=seed)
        results[seed] = (_first_action(result.policy, toy), result.history[-1].greedy.esr)
    good = [s for s, (a, esr) in results.items() if a == 0 and esr == pytest.approx(15.0)]
    assert len(good) >= 4, results
    assert result.history[-1].optimum == pytest.approx(15.0)


def test_nsw_q_learning_picks_the_gamble_on_the_toy(toy):
    """NSW-Q scalarises the expected vector: NSW((6, 6)) = log 36 > log 15, so it ends on a1 (ESR 11)."""
    for seed in range(5):
        result = train_baseline("nsw-q", toy, PRODUCT, steps=2_000, seed=seed)
        assert _first_action(result.policy, toy) == 1, seed
        (final,) = result.evaluations
        assert final.greedy.esr == pytest.approx(11.0)
        assert final.fraction_greedy == pytest.approx(11.0 / 15.0)
        q = result.policy.q(np.int64(0), 0)
        assert q[1] == pytest.approx([6.0, 6.0], abs=1.5) and q[0] == pytest.approx([5.0, 3.0], abs=0.1)


def test_train_baseline_evaluates_on_schedule(toy):
    seen = []
    result = train_baseline("nsw-q", toy, PRODUCT, steps=100, seed=0, eval_every=40,
                            on_eval=lambda step, evals: seen.extend((step, e) for e in evals))
    assert [e.steps for e in result.history] == [40, 80, 100]
    assert seen == [(e.steps, e) for e in result.history]
    # the same result type as MO-CDQN's: one learner's greedy policy against the exact optimum
    assert set(result.history[0].curve_row()) == {"steps", "learner", "utility", "greedy_esr", "optimum", "fraction"}
    assert result.history[0].softmax is None and result.policy.n_learners == 1
    with pytest.raises(ValueError, match="name: unknown baseline 'dqn'"):
        train_baseline("dqn", toy, PRODUCT, steps=10, seed=0)


def test_evaluate_policy_scores_fixed_policies(toy):
    esr, mean_return = evaluate_policy(toy, lambda obs, acc, t: 0, PRODUCT, episodes=3, seed=0)
    assert esr == 15.0 and mean_return == (5.0, 3.0)
    esr, mean_return = evaluate_policy(toy, lambda obs, acc, t: 1 if t == 0 else 0, PRODUCT, episodes=40, seed=0)
    assert esr == 11.0 and 1.0 < mean_return[0] < 11.0 and mean_return[0] + mean_return[1] == pytest.approx(12.0)


# ------------------------------------------------------------------------------------ validation
@pytest.mark.parametrize(("cls", "field", "value", "message"), [
    (EUPGConfig, "learning_rate", 0.0, r"EUPGConfig\.learning_rate: must be in \(0\.0, 1\.0\]"),
    (EUPGConfig, "episodes_per_update", 0, r"EUPGConfig\.episodes_per_update: must be a whole number >= 1"),
    (EUPGConfig, "baseline_decay", 1.5, r"EUPGConfig\.baseline_decay: must be in \[0\.0, 1\.0\]"),
    (EUPGConfig, "hidden", (), r"EUPGConfig\.hidden: must be a non-empty tuple"),
    (MOCACConfig, "critic_learning_rate", -1e-3, r"MOCACConfig\.critic_learning_rate: must be in \(0\.0, 1\.0\]"),
    (MOCACConfig, "rollout_steps", 2.5, r"MOCACConfig\.rollout_steps: must be a whole number >= 1"),
    (MOCACConfig, "tau", 0.0, r"MOCACConfig\.tau: must be in \(0\.0, 1\.0\]"),
    (MOCACConfig, "entropy_coef", math.nan, r"MOCACConfig\.entropy_coef: must be in \[0\.0, 1000\.0\]"),
    (NSWQConfig, "learning_rate", 2.0, r"NSWQConfig\.learning_rate: must be in \(0\.0, 1\.0\]"),
    (NSWQConfig, "epsilon_end", -0.1, r"NSWQConfig\.epsilon_end: must be in \[0\.0, 1\.0\]"),
    (NSWQConfig, "log_floor", 0.0, r"NSWQConfig\.log_floor: must be in \(0\.0, 1000000\.0\]"),
])
def test_bad_config_values_name_the_field_and_range(cls, field, value, message):
    with pytest.raises(ValueError, match=message):
        cls(**{field: value})


def test_mocac_rejects_a_support_of_the_wrong_dimension(toy):
    with pytest.raises(ValueError, match="MOCACConfig.support: has 1 objectives"):
        MOCAC(toy, PRODUCT, MOCACConfig(support=mocdqn.Support(v_min=[0], v_max=[1], n_atoms=[2])))
