"""Utility-conditioned agents: per-sample utility evaluation, the conditioning grammar, and one agent that
answers a utility family over a range with the policy learned for each of its parameter values."""
from __future__ import annotations

import multiprocessing as mp

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.learn.agent import translated_atoms
from mocdqn.utilities import UtilityError, condition

#: every parameterised family, every parameter ranged where it can be
FAMILIES = [
    ("dst-debt:debt=5..23.7,deadline=10..25,fee=0..3,penalty=-150..-50", 2),
    ("dst-debt:debt=5..23.7,deadline=10..25", 2),
    ("weighted:w=simplex", 2),
    ("weighted:w=simplex", 4),
    ("ggi:w=simplex", 3),
    ("ideal-distance:w=simplex,ideal=5..15", 3),
    ("nash:floor=0.001..1", 2),
    ("expr:where(r0 >= c, r0 - k, r1) * min(r1, k); c=0..5, k=0.5..2", 2),
    ("expr:r0 * r1 + c * r0; c=0..8", 2),
    # unions: one agent over several families, the family picked by a one-hot part of theta
    ("weighted:w=simplex|ggi:w=simplex", 2),
    ("dst-debt:debt=5..23.7|expr:r0 - c * r1; c=0..2", 2),
]


@pytest.mark.parametrize("spec,d", FAMILIES)
def test_per_sample_evaluation_equals_the_one_utility_evaluation_bit_for_bit(spec, d):
    """[B] thetas against [B, K, d] returns in one call = each theta's own utility on its row, at float64,
    on returns laid out as the agent makes them (objective-major translated atoms, a [B, K, d] view)."""
    c = condition(spec, d)
    rng = np.random.default_rng(1)
    B, K = 16, 30
    theta = c.sample(rng, B)
    atoms = torch.as_tensor(rng.uniform(-30, 30, size=(K, d)))
    accrued = torch.as_tensor(rng.uniform(-5, 25, size=(B, d)))
    returns = translated_atoms(atoms, accrued, torch.as_tensor(rng.integers(0, 20, size=B)),
                               torch.full((d,), 0.97, dtype=torch.float64))
    assert returns.dtype == torch.float64
    batched = c.evaluate(returns, theta)
    assert batched.shape == (B, K)
    for b in range(B):
        one = c.utility_of(theta[b])(returns[b])
        assert torch.equal(batched[b], one), (spec, b)


def test_condition_specs_round_trip_and_name_what_is_wrong():
    for spec, d in FAMILIES:
        c = condition(spec, d)
        assert condition(c.spec, d) == c
        assert condition(c.to_json(), d) == c
        assert c.outside(c.home) is None
        for probe in c.probes():
            assert c.outside(probe) is None
    bad = {
        "dst-debt:debt=5..23.7/1": "sweep",
        "dst-debt:debt=20": "no parameter has a range",
        "dst-debt:dbt=1..2": "unknown parameter 'dbt'",
        "dst-debt:debt=5..4": "lo < hi",
        "nash:floor=-1..1": "'floor' must be > 0",
        "weighted:w=0.5,0.5|0.3,0.7": "sweep",
        "dst-debt:debt=simplex": "weight vectors only",
    }
    for spec, words in bad.items():
        with pytest.raises(UtilityError, match=words):
            condition(spec, 2)
    with pytest.raises(UtilityError, match="exactly 2 objectives"):
        condition("dst-debt:debt=5..23.7", 3)


def test_a_union_of_families_picks_each_samples_family_and_says_which_it_answers():
    c = condition("weighted:w=simplex|ggi:w=simplex", 2)
    assert c.families == ("weighted", "ggi") and c.dim == 2 + 2 + 2
    assert [u.name for u in c.probes()] == ["weighted"] * 3 + ["ggi"] * 3
    np.testing.assert_allclose(c.theta_of("ggi:w=0.3,0.7"), [0, 1, 0.5, 0.5, 0.3, 0.7])
    assert c.utility_of(c.theta_of("ggi:w=0.3,0.7")) == mocdqn.utility("ggi:w=0.3,0.7", 2)
    assert "not of the conditioned families weighted, ggi" in c.outside("product")
    theta = c.sample(np.random.default_rng(0), 400)
    assert set(theta[:, :2].argmax(1)) == {0, 1}
    with pytest.raises(UtilityError, match="given twice"):
        condition("weighted:w=simplex|weighted:w=simplex", 2)


def test_outside_the_ranges_is_said_and_answered_by_the_nearest_trained_parameters():
    c = condition("dst-debt:debt=5..23.7,deadline=10..25", 2)
    assert c.outside("dst-debt:debt=20,deadline=19") is None
    assert "outside the trained range 5..23.7" in c.outside("dst-debt:debt=30,deadline=19")
    assert "fee=3 differs" in c.outside("dst-debt:debt=20,deadline=19,fee=3")
    assert "not of the conditioned family" in c.outside("product")
    np.testing.assert_array_equal(c.nearest("dst-debt:debt=30,deadline=9"), [23.7, 10.0])
    w = condition("weighted:w=simplex", 2)
    assert "not on the simplex" in w.outside("weighted:w=0.9,0.9")
    np.testing.assert_allclose(w.nearest("weighted:w=0.9,0.9"), [0.5, 0.5])


def test_a_conditioned_agent_saves_loads_resolves_and_resumes(tmp_path):
    from mocdqn.io.checkpoint import load, read_config
    from mocdqn.training import train_run

    task = mocdqn.make_task("deep-sea-treasure")
    spec = "dst-debt:debt=5..23.7,deadline=10..25"
    cfg = mocdqn.default_config(task.name, eval_every=600, eval_episodes=1, learning_starts=200)
    result = train_run(task, [], steps=600, seed=3, config=cfg, out=tmp_path, conditioning=spec, resumable=True)
    agent = result.agent
    assert agent.algorithm == "conditioned" and agent.n_learners == 1
    # training evaluated the conditioning's probes, each against its own exact optimum
    assert [e.utility for e in result.evaluations] == [u.spec for u in agent.conditioning.probes()]
    assert read_config(tmp_path)["conditioning"]["spec"] == spec
    loaded = load(tmp_path)
    assert loaded.conditioning == agent.conditioning
    obs = task.observation(task.initial_state())
    inside = loaded.return_distribution(obs, utility="dst-debt:debt=20,deadline=14.5")
    assert inside.answered_by == "conditioned" and inside.caveat is None
    np.testing.assert_array_equal(inside.probs, agent.return_distribution(obs, utility="dst-debt:debt=20,deadline=14.5").probs)
    # another theta is another input: the distributions differ
    other = loaded.return_distribution(obs, utility="dst-debt:debt=6,deadline=24")
    assert not np.array_equal(inside.probs, other.probs)
    outside = loaded.return_distribution(obs, utility="dst-debt:debt=30,deadline=19")
    assert outside.answered_by == "nearest-conditioned"
    assert "debt=30 is outside the trained range" in outside.caveat and "debt=23.7" in outside.caveat
    assert loaded.return_distribution(obs, utility="product").answered_by == "rescalarised"
    with pytest.raises(ValueError, match="one learner"):
        loaded.return_distribution(obs, learner=1)
    # the replay kept every row's behaviour theta, inside the ranges, and resuming goes on from it
    more = train_run(task, [], steps=1000, seed=3, config=cfg, out=tmp_path, conditioning=spec, resume=True)
    assert more.agent.steps == 1000
    with pytest.raises(mocdqn.training.ResumeError, match="conditioning"):
        train_run(task, [], steps=2000, seed=3, config=cfg, out=tmp_path, conditioning="dst-debt:debt=5..20", resume=True)


def test_behaviour_theta_is_drawn_per_episode_and_stored_with_each_row():
    from mocdqn.learn.trainer import Trainer, new_agent

    task = mocdqn.make_task("toy")
    cfg = mocdqn.default_config("toy", n_envs=4, theta_relabel_fraction=0.0)
    trainer = Trainer(new_agent(task, [], cfg, conditioning="expr:r0 * r1 + c * r0; c=0..8", seed=0), seed=0)
    thetas = []
    for _ in range(6):
        before = trainer._theta.copy()
        trainer.env_step(1)
        thetas.append(before)
    rows = trainer.replay.theta[:trainer.replay.size]
    # row i of pass k holds environment i's theta at that step; every episode (2 steps) has one theta
    np.testing.assert_array_equal(rows.reshape(6, 4, 1), np.stack(thetas))
    assert np.all(rows[0:4] == rows[4:8]) and not np.all(rows[0:4] == rows[8:12])
    assert rows.min() >= 0.0 and rows.max() <= 8.0
    batch = trainer.sample(1)
    np.testing.assert_array_equal(batch.theta, trainer.replay.theta[batch.indices])
    trainer.config = cfg.replace(theta_relabel_fraction=1.0)
    fresh = trainer.sample(1)
    assert not np.array_equal(fresh.theta, trainer.replay.theta[fresh.indices])


def _toy_conditioned(seed: int) -> list[tuple[float, int, int]]:
    torch.set_num_threads(1)
    import mocdqn
    from mocdqn.exact.oracle import exact_optimum

    task = mocdqn.make_task("toy")
    cfg = mocdqn.default_config("toy", eval_every=10**6, eval_episodes=1)
    agent = mocdqn.train(task, condition="expr:r0 * r1 + c * r0; c=0..8", steps=2500, seed=seed, config=cfg)
    obs = task.observation(task.initial_state())
    out = []
    for c in (0.0, 1.0, 2.0, 3.0, 5.0, 6.0, 7.0, 8.0):
        u = mocdqn.utility(f"expr:r0 * r1 + c * r0; c={c}", n_objectives=2)
        dist = agent.return_distribution(obs, utility=u)
        assert dist.answered_by == "conditioned"
        out.append((c, dist.greedy_action, exact_optimum(task, u).first_action))
    return out


@pytest.mark.slow
def test_toy_conditioned_agent_flips_its_first_action_where_the_oracle_does():
    """u_c = r0 r1 + c r0 on the toy MO-MDP: a0 (the sure (5, 3)) is optimal for c < 4, a1 (the coin flip
    between (11, 1) and (1, 11)) for c > 4. One conditioned agent, trained on c in [0, 8] for the paper's
    1,250 episodes, picks the oracle's first action on both sides of the flip, for both seeds."""
    with mp.get_context("spawn").Pool(2) as pool:
        runs = pool.map(_toy_conditioned, [0, 1], chunksize=1)
    for run in runs:
        oracle = {c: o for c, _, o in run}
        assert [oracle[c] for c in (0.0, 1.0, 2.0, 3.0)] == [0] * 4 and [oracle[c] for c in (5.0, 6.0, 7.0, 8.0)] == [1] * 4
        assert [(c, g) for c, g, _ in run] == [(c, o) for c, _, o in run], runs
