"""benchmarks/resource_gathering_model.py against the real MO-Gymnasium ``resource-gathering-v0``.

Every (state, action) pair the oracle can ask about (every decision state reachable from the start,
every action) is stepped in the real env, put in that state, from resets of distinct seeds: every
outcome seen must be one of the model's, and the frequencies must match its probabilities. The only
random outcome is an enemy's attack (model: 0.1); its counts are tested per pair (5 standard deviations)
and over all pairs at once (chi-square at p = 1e-6), with enough samples that the same counts reject an
attack probability of 0.11. Then random-policy episodes of the registered env (time limit included)
must follow transitions the model gives positive probability, and the oracle must solve the model.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from benchmarks.resource_gathering_model import (
    DEFAULT_GAMMA,
    ENEMY_ATTACK_PROB,
    ENV_ID,
    HOME,
    MAP,
    MOVES,
    REGISTERED_HORIZON,
    ResourceGatheringModel,
    best_linear_esr,
    optimum,
    oracle_policy,
    policy_esr,
    route,
    solve,
)

mo_gymnasium = pytest.importorskip("mo_gymnasium")

#: Samples per (state, action): a deterministic pair needs few (any deviation fails), a stochastic one
#: enough to pin the attack probability (28 pairs x 3000: the pooled frequency has sd 0.001).
N_STOCHASTIC = 3000
N_DETERMINISTIC = 5
RECOMMENDED = "expr:min(r1, r2) + c*r0; c=2"


@pytest.fixture(scope="module")
def env():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = mo_gymnasium.make(ENV_ID)
    yield env
    env.close()


@pytest.fixture(scope="module")
def model():
    return ResourceGatheringModel()


def _key(obs, reward, terminated) -> tuple:
    return (tuple(int(x) for x in np.asarray(obs).reshape(-1)), tuple(float(x) for x in np.asarray(reward)), bool(terminated))


def _outcomes(model, state, action) -> dict[tuple, float]:
    return {(s2, tuple(float(x) for x in r), ended): p for p, s2, r, ended in model.transitions(state, action)}


def _chi2_quantile(df: int, z: float) -> float:
    """Wilson-Hilferty: the chi-square quantile whose normal equivalent is z (accurate to ~1% for df >= 10)."""
    return df * (1 - 2 / (9 * df) + z * math.sqrt(2 / (9 * df))) ** 3


def test_layout_is_the_envs(env):
    inner = env.unwrapped
    assert tuple(map(tuple, inner.map.tolist())) == MAP
    assert tuple(int(x) for x in inner.initial_pos) == HOME
    assert {a: tuple(int(x) for x in d) for a, d in inner.dir.items()} == dict(enumerate(MOVES))
    assert inner.size == len(MAP)
    assert env.spec.max_episode_steps == REGISTERED_HORIZON
    assert env.action_space.n == ResourceGatheringModel.n_actions
    assert inner.reward_space.shape == (ResourceGatheringModel.n_objectives,)


def test_initial_state_is_the_reset_observation(env, model):
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        assert obs.dtype == np.int32
        assert tuple(int(x) for x in obs) == model.initial_state()
    assert np.array_equal(model.observation(model.initial_state()), obs)


def test_transitions_are_well_formed(model):
    states = model.states(decisions_only=True)
    assert len(states) == 93 and model.initial_state() == states[0]
    n_stochastic = 0
    for s in states:
        for a in range(model.n_actions):
            out = model.transitions(s, a)
            assert math.isclose(sum(p for p, *_ in out), 1.0, abs_tol=1e-12)
            assert all(p > 0 for p, *_ in out)
            assert len({(s2, tuple(r.tolist()), e) for _, s2, r, e in out}) == len(out)   # merged
            for _, s2, r, ended in out:
                assert isinstance(s2, tuple) and all(type(x) is int for x in s2)
                assert r.dtype == np.float32 and r.shape == (3,) and isinstance(ended, bool)
            cell = MAP[out[0][1][0]][out[0][1][1]]
            assert (len(out) == 2) == (cell in ("E1", "E2"))
            n_stochastic += len(out) == 2
    assert n_stochastic == 28
    with pytest.raises(ValueError):
        model.transitions(model.initial_state(), 4)
    for bad in [(5, 0, 0, 0), (0, 0, 2, 0), (0, 0, 0), (0.5, 0, 0, 0)]:
        with pytest.raises(ValueError):
            model.transitions(bad, 0)
    for kwargs in [{"gamma": 0.0}, {"gamma": 1.5}, {"gamma": (0.9, 0.9)}, {"horizon": 0}, {"horizon": 2.5}]:
        with pytest.raises(ValueError):
            ResourceGatheringModel(**kwargs)


def test_step_frequencies_match_the_model(env, model):
    pairs = [(s, a) for s in model.states(decisions_only=True) for a in range(model.n_actions)]
    seed = 0
    stat, df = 0.0, 0            # pooled chi-square over the stochastic pairs, against the model ...
    stat_alt = 0.0               # ... and against a model whose enemies attack with 0.11
    hits = samples = 0
    for state, action in pairs:
        expected = _outcomes(model, state, action)
        n = N_STOCHASTIC if len(expected) > 1 else N_DETERMINISTIC
        counts = dict.fromkeys(expected, 0)
        for _ in range(n):
            env.reset(seed=seed)     # distinct seeds for every sample of every pair: independent draws
            seed += 1
            model.set_env_state(env, state)
            obs, reward, terminated, truncated, _ = env.step(action)
            key = _key(obs, reward, terminated)
            assert key in counts, f"{state} action {action}: outcome {key} is not in the model {expected}"
            assert not truncated
            counts[key] += 1
        if len(expected) > 1:
            hit = next(k for k in expected if k[2] and k[1][0] == -1.0)
            k, p = counts[hit], expected[hit]
            assert p == ENEMY_ATTACK_PROB
            sd = math.sqrt(n * p * (1 - p))
            assert abs(k - n * p) <= 5 * sd, f"{state} action {action}: {k} attacks in {n}, expected {n * p:.0f} +- {sd:.0f}"
            for q, acc in ((p, "model"), (0.11, "alt")):
                chi = (k - n * q) ** 2 / (n * q) + (n - k - n * (1 - q)) ** 2 / (n * (1 - q))
                if acc == "model":
                    stat += chi
                else:
                    stat_alt += chi
            df += 1
            hits += k
            samples += n
    assert df == 28
    limit = _chi2_quantile(df, 4.753)    # upper 1e-6 point of chi-square(28), ~ 80
    assert stat < limit, f"chi-square {stat:.1f} over {df} stochastic pairs (limit {limit:.1f})"
    assert stat_alt > limit, f"too few samples to tell 0.1 from 0.11 (chi-square {stat_alt:.1f})"
    assert abs(hits / samples - ENEMY_ATTACK_PROB) < 5 * math.sqrt(0.09 / samples)


def test_random_episodes_follow_the_model(model):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = mo_gymnasium.make(ENV_ID)      # the registered env: its time limit is the model's horizon
    rng = np.random.default_rng(0)
    kinds: dict[str, int] = {}
    steps = 0
    for episode in range(1000):
        obs, _ = env.reset(seed=10_000 + episode)
        state = tuple(int(x) for x in obs)
        assert state == model.initial_state()
        # random policy, biased away from "down" at the start half the time so that episodes go further
        for t in range(model.horizon):
            action = int(rng.integers(4)) if episode % 2 else int(rng.choice([0, 2, 3]) if t == 0 else rng.integers(4))
            obs, reward, terminated, truncated, _ = env.step(action)
            steps += 1
            key = _key(obs, reward, terminated)
            outcomes = _outcomes(model, state, action)
            assert key in outcomes and outcomes[key] > 0, f"{state} action {action} at t={t}: {key} not in {outcomes}"
            assert truncated == (t + 1 == model.horizon)
            state = key[0]
            if terminated or truncated:
                kind = "truncated" if not terminated else ("attacked" if key[1][0] < 0 else
                                                           "home " + "".join("gG"[int(x)] for x in key[1][1:]))
                kinds[kind] = kinds.get(kind, 0) + 1
                break
        else:
            pytest.fail("the episode outlived the registered time limit")
    env.close()
    assert kinds.get("attacked", 0) > 10 and kinds.get("truncated", 0) > 10, kinds
    assert steps > 15_000, steps


def test_the_oracle_solves_the_model():
    opt = solve(RECOMMENDED)
    assert opt.value == pytest.approx(DEFAULT_GAMMA ** 17, rel=1e-12)      # both resources, 18 steps, no enemy
    assert len(opt.trajectory) == 18 and opt.final_return == pytest.approx((0.0, 0.9 ** 17, 0.9 ** 17))
    cells = [MAP[s.state[0]][s.state[1]] for s in opt.trajectory]
    assert "E1" not in cells and "E2" not in cells
    assert optimum(RECOMMENDED) == opt.value
    assert policy_esr(RECOMMENDED, oracle_policy(RECOMMENDED)) == pytest.approx(opt.value, rel=1e-12)
    # below 18 steps the safe route does not fit: the best is to pass E1 once, late (16 steps)
    assert optimum(RECOMMENDED, horizon=17) == pytest.approx(0.9 * 0.9 ** 15 - 2 * 0.1 * 0.9 ** 12, rel=1e-12)
    assert len(route(oracle_policy(RECOMMENDED, horizon=17), horizon=17)) == 16
    # undiscounted, the safe route is best for any increasing utility: risk never matters
    assert optimum(RECOMMENDED, gamma=1.0, horizon=30) == pytest.approx(1.0)


def test_no_linear_scalarisation_reaches_the_optimum():
    """The optimal policy of every linear utility that values a resource beats the safe route on that
    utility (so it is never linear-optimal), and under the recommended utility scores at most 0.12248,
    73% of the optimum (the whole 1/20 simplex: benchmarks/resource_gathering_model.py; 1/8 here)."""
    g = DEFAULT_GAMMA
    assert g ** 6 + g ** 8 < 1          # the safe route's E[G] lies below the gold-only / gem-only segment
    safe = np.array([0.0, g ** 17, g ** 17])
    for w in [(0.0, 0.5, 0.5), (0.8, 0.1, 0.1), (0.3, 0.3, 0.4), (0.5, 0.45, 0.05), (0.2, 0.05, 0.75)]:
        assert optimum("weighted:w=" + ",".join(map(str, w))) > float(np.dot(w, safe)) + 1e-3
    e1_once = 0.9 * g ** 13 - 2 * 0.1 * g ** 6      # gold safely, E1 on step 7, gem, home: 14 steps
    decide = oracle_policy("weighted:w=0.4,0.35,0.25")
    assert policy_esr(RECOMMENDED, decide) == pytest.approx(e1_once, rel=1e-12)
    value, _, cells = best_linear_esr(RECOMMENDED, n=8)
    assert value <= e1_once + 1e-12 < 0.75 * optimum(RECOMMENDED)


def test_linear_optima_dominate_mo_gymnasiums_front(env):
    """Every point of MO-Gymnasium's own Pareto front is the expected return of some policy, so no linear
    utility's exact optimum on the model may be below its best front point (a model whose enemies were
    deadlier, or whose returns were discounted differently, would be)."""
    gamma = 0.95
    front = np.array(env.unwrapped.pareto_front(gamma))
    for w in [(0.0, 0.5, 0.5), (0.2, 0.4, 0.4), (0.6, 0.2, 0.2), (0.1, 0.8, 0.1), (0.3, 0.1, 0.6)]:
        value = optimum("weighted:w=" + ",".join(map(str, w)), gamma=gamma)
        assert value >= float((front @ np.array(w)).max()) - 1e-12
