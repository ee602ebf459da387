"""Environment checks, parametrised over every task and every Gymnasium id we register."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import mo_gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from mocdqn.envs import REGISTERED_IDS, KeepObjectives, TaskError, make_task
from mocdqn.envs.deep_sea_treasure import MAPS, ROCK
from mocdqn.envs.deep_sea_treasure_mocac import MOCAC_MAP, MOCAC_TREASURES
from mocdqn.envs.toy import ToyMOMDP

DST_MAPS = tuple(MAPS)
DST_MAP_ARRAYS = {name: m.array for name, m in MAPS.items()}

# MO-Gymnasium's DeepSeaTreasure builds its reward Box from a float64 map: its warning, not ours.
pytestmark = pytest.mark.filterwarnings("ignore:.*precision lowered.*")

TASK_CASES = [
    ("toy", {}),
    ("fruit-tree", {"objectives": (0, 1, 2)}),
    ("fruit-tree", {"objectives": (0, 1)}),
    ("fruit-tree", {"objectives": (3, 5)}),
    *[("deep-sea-treasure", {"map": m}) for m in DST_MAPS],
]
TASK_IDS = [f"{name}-{'-'.join(str(v) for v in kw.values()) or 'default'}" for name, kw in TASK_CASES]


@pytest.fixture(params=TASK_CASES, ids=TASK_IDS)
def task(request):
    name, kwargs = request.param
    return make_task(name, **kwargs)


def _rollout(env, seed: int, n_steps: int, action_seed: int = 0):
    """Uniformly random actions from a seeded generator; returns [(obs, action, reward, term, trunc, next_obs)]."""
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(n_steps):
        action = int(rng.integers(env.action_space.n))
        next_obs, reward, terminated, truncated, _ = env.step(action)
        out.append((obs, action, np.asarray(reward).copy(), terminated, truncated, next_obs))
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset(seed=seed + len(out))
    return out


def _check_env_quietly(env):
    with warnings.catch_warnings():
        # check_env expects scalar rewards; MO envs return vectors by design.
        warnings.filterwarnings("ignore", message=".*reward returned by `step\\(\\)` must be a float.*")
        warnings.filterwarnings("ignore", message=".*precision lowered.*")
        check_env(env, skip_render_check=True)


# ---- our registered ids -----------------------------------------------------------------------------


@pytest.mark.parametrize("env_id", REGISTERED_IDS)
def test_registered_id_passes_check_env(env_id):
    _check_env_quietly(mo_gymnasium.make(env_id).unwrapped)


@pytest.mark.parametrize("env_id", REGISTERED_IDS)
def test_registered_id_rewards_within_reward_space(env_id):
    env = mo_gymnasium.make(env_id)
    space = env.unwrapped.reward_space
    assert env.unwrapped.reward_dim == space.shape[0]
    for _, _, reward, *_ in _rollout(env, seed=0, n_steps=300):
        assert reward.dtype == np.float32
        assert space.contains(reward), reward


@pytest.mark.parametrize("env_id", REGISTERED_IDS)
def test_registered_id_deterministic_under_seed(env_id):
    a, b = (_rollout(mo_gymnasium.make(env_id), seed=3, n_steps=200) for _ in range(2))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[2], y[2])
        np.testing.assert_array_equal(x[5], y[5])
        assert x[3:5] == y[3:5]


# ---- every task -------------------------------------------------------------------------------------


def test_task_env_passes_check_env(task):
    _check_env_quietly(task.make_env().unwrapped)


def test_task_rewards_within_reward_space(task):
    env = task.make_env()
    space = env.get_wrapper_attr("reward_space")
    low, high = task.reward_bounds()
    assert space.shape == (task.n_objectives,) == low.shape == high.shape
    np.testing.assert_array_equal(space.low, low)
    np.testing.assert_array_equal(space.high, high)
    for _, _, reward, *_ in _rollout(env, seed=0, n_steps=400):
        assert reward.shape == (task.n_objectives,)
        assert space.contains(reward), reward


def test_task_env_deterministic_under_seed(task):
    a, b = (_rollout(task.make_env(), seed=11, n_steps=150, action_seed=5) for _ in range(2))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[0], y[0])
        np.testing.assert_array_equal(x[2], y[2])
        assert x[3:5] == y[3:5]


def test_transitions_agree_with_the_real_env(task):
    """Every observed step is one of the model's outcomes, and the model's probabilities sum to 1."""
    for obs, action, reward, terminated, _truncated, next_obs in _rollout(task.make_env(), seed=1, n_steps=400):
        outcomes = task.transitions(task.state_of(obs), action)
        assert sum(p for p, *_ in outcomes) == pytest.approx(1.0)
        matches = [
            (p, s2)
            for p, s2, r, term in outcomes
            if s2 == task.state_of(next_obs) and np.array_equal(r, reward) and term == terminated
        ]
        assert matches and all(p > 0 for p, _ in matches), (obs, action, next_obs, reward, outcomes)
        np.testing.assert_array_equal(task.observation(task.state_of(next_obs)), next_obs)


def test_episodes_are_truncated_at_the_horizon():
    task = make_task("dst", horizon=5)
    env = task.make_env()
    env.reset(seed=0)
    for step in range(1, 6):
        _, _, terminated, truncated, _ = env.step(0)  # up: stays at (0, 0) forever
        assert not terminated
        assert truncated == (step == 5)


def test_encode_and_encode_batch_agree_and_are_one_hot(task):
    states = task.states()
    observations = [task.observation(s) for s in states]
    batch = task.encode_batch(np.stack([np.asarray(o) for o in observations]))
    assert batch.dtype == np.float32 and batch.shape == (len(states), task.n_features)
    for row, obs in zip(batch, observations):
        np.testing.assert_array_equal(task.encode(obs), row)
    np.testing.assert_array_equal(batch.sum(1), 1.0)
    assert set(np.unique(batch)) <= {0.0, 1.0}
    assert len({int(i) for i in batch.argmax(1)}) == len(states)  # distinct states, distinct features


@pytest.mark.parametrize(
    ("name", "kwargs", "obs", "index"),
    [
        ("toy", {}, np.int64(4), 4),
        ("fruit-tree", {}, np.array([0, 0]), 0),
        ("fruit-tree", {}, np.array([3, 5]), 2**3 - 1 + 5),
        ("fruit-tree", {}, np.array([7, 127]), 254),
        ("dst", {}, np.array([10, 9]), 10 * 11 + 9),
        ("dst", {"map": "mirrored"}, np.array([1, 10]), 1 * 20 + 10),
        ("dst", {"map": "mocac"}, np.array([11, 9]), 11 * 11 + 9),
    ],
)
def test_encode_index(name, kwargs, obs, index):
    assert int(np.flatnonzero(make_task(name, **kwargs).encode(obs))[0]) == index


def test_states_counts():
    assert sorted(make_task("toy").states()) == [(s,) for s in range(6)]
    assert len(make_task("fruit-tree").states()) == 255
    for m in DST_MAPS:
        task = make_task("dst", map=m)
        sea = DST_MAP_ARRAYS[m]
        water_or_treasure = {(int(r), int(c)) for r, c in zip(*np.nonzero(sea != ROCK))}
        assert set(task.states()) == water_or_treasure, m
    assert len(make_task("dst").states()) == 121 - 49


def test_initial_states():
    assert make_task("toy").initial_state() == (0,)
    assert make_task("fruit-tree").initial_state() == (0, 0)
    assert make_task("dst").initial_state() == (0, 0)
    assert make_task("dst", map="mirrored").initial_state() == (0, 10)
    assert make_task("dst", map="mocac").initial_state() == (0, 0)


def test_default_supports_cover_the_returns():
    assert make_task("toy").default_support() == {"v_min": [0.0, 0.0], "v_max": [11.0, 11.0], "n_atoms": [12, 12]}
    assert make_task("fruit-tree", objectives=(3, 5)).default_support() == {
        "v_min": [0.0, 0.0],
        "v_max": [10.0, 10.0],
        "n_atoms": [11, 11],
    }
    assert make_task("dst").default_support() == {"v_min": [0.0, -50.0], "v_max": [24.0, 0.0], "n_atoms": [25, 51]}
    assert make_task("dst", map="mocac").default_support() == {
        "v_min": [0.0, -50.0],
        "v_max": [100.0, 0.0],
        "n_atoms": [51, 51],
    }


def test_reward_bounds():
    low, high = make_task("dst").reward_bounds()
    np.testing.assert_allclose(low, [0, -1])
    np.testing.assert_allclose(high, [23.7, -1], rtol=1e-6)
    low, high = make_task("fruit-tree", objectives=(3, 5)).reward_bounds()
    np.testing.assert_array_equal(low, [0, 0])
    np.testing.assert_array_equal(high, [10, 10])


# ---- the toy ----------------------------------------------------------------------------------------


def test_toy_model():
    assert [(p, s, r.tolist(), term) for p, s, r, term in ToyMOMDP.transitions(0, 0)] == [(1.0, 1, [2, 0], False)]
    assert [(p, s, r.tolist(), term) for p, s, r, term in ToyMOMDP.transitions(0, 1)] == [(1.0, 2, [1, 1], False)]
    for a in (0, 1):  # in s1 and s2 both actions do the same
        assert [(p, s, r.tolist(), t) for p, s, r, t in ToyMOMDP.transitions(1, a)] == [(1.0, 3, [3, 3], True)]
        assert [(p, s, r.tolist(), t) for p, s, r, t in ToyMOMDP.transitions(2, a)] == [
            (0.5, 4, [10, 0], True),
            (0.5, 5, [0, 10], True),
        ]
    with pytest.raises(ValueError, match="^state:"):
        ToyMOMDP.transitions(3, 0)


def test_toy_branch_frequencies_are_one_half():
    env = make_task("toy").make_env()
    ends, n = [], 2000
    for seed in range(n):
        env.reset(seed=seed)
        env.step(1)
        obs, reward, terminated, _, _ = env.step(seed % 2)
        assert terminated
        ends.append(int(obs))
    assert set(ends) == {4, 5}
    assert abs(ends.count(4) / n - 0.5) < 0.04  # 3.6 standard deviations


def test_toy_safe_branch_returns_5_3():
    env = make_task("toy").make_env()
    env.reset(seed=0)
    total = env.step(0)[1] + env.step(1)[1]
    np.testing.assert_array_equal(total, [5, 3])


# ---- Deep-Sea-Treasure maps -------------------------------------------------------------------------


def test_mocac_map_treasures_and_rocks():
    assert MOCAC_MAP.shape == (12, 11)
    for (row, col), value in MOCAC_TREASURES.items():
        assert MOCAC_MAP[row, col] == value
        assert np.all(MOCAC_MAP[row + 1 :, col] == ROCK)
        assert np.all(MOCAC_MAP[:row, col] == 0)
    assert np.all(MOCAC_MAP[:, 10] == 0)
    treasures = {(int(r), int(c)) for r, c in zip(*np.nonzero(MOCAC_MAP > 0))}
    assert treasures == set(MOCAC_TREASURES)
    assert sorted(MOCAC_TREASURES.values()) == [18, 26, 31, 44, 48.2, 56, 72, 76.3, 90, 100]


def test_mocac_dynamics():
    task = make_task("dst", map="mocac")
    up, down, left, right = range(4)

    def step(state, action):
        ((p, s2, r, term),) = task.transitions(state, action)
        return s2, r.tolist(), term

    assert step((1, 0), down) == ((2, 0), [18, -1], True)
    assert step((3, 3), left) == ((3, 3), [0, -1], False)  # (3, 2) is rock
    assert step((0, 0), up) == ((0, 0), [0, -1], False)  # off the grid
    assert step((10, 10), down) == ((11, 10), [0, -1], False)
    assert step((11, 10), down) == ((11, 10), [0, -1], False)
    assert step((11, 10), left) == ((11, 9), [100, -1], True)
    env = mo_gymnasium.make("mocdqn/deep-sea-treasure-mocac-v0")
    assert env.spec.max_episode_steps == 100
    assert env.unwrapped.observation_space.contains(np.array([11, 10], dtype=np.int32))


def test_mo_gym_maps_come_from_mo_gym():
    for m, env_id in [("default", "deep-sea-treasure-v0"), ("concave", "deep-sea-treasure-concave-v0")]:
        env = make_task("dst", map=m).make_env()
        assert env.spec.id == env_id
        np.testing.assert_array_equal(env.unwrapped.sea_map, mo_gymnasium.make(env_id).unwrapped.sea_map)
    assert make_task("dst", map="convex") == make_task("dst")


# ---- KeepObjectives ---------------------------------------------------------------------------------


@pytest.mark.parametrize(("kwargs", "kept"), [({"objectives": (3, 5)}, [3, 5]), ({"k": 2}, [0, 1]), ({"objectives": [5, 0, 2]}, [5, 0, 2])])
def test_keep_objectives_shrinks_reward_space_and_selects_columns(kwargs, kept):
    full = mo_gymnasium.make("fruit-tree-v0", depth=7)
    wrapped = KeepObjectives(mo_gymnasium.make("fruit-tree-v0", depth=7), **kwargs)
    space = wrapped.get_wrapper_attr("reward_space")
    assert space.shape == (len(kept),) and wrapped.get_wrapper_attr("reward_dim") == len(kept)
    np.testing.assert_array_equal(space.low, full.unwrapped.reward_space.low[kept])
    np.testing.assert_array_equal(space.high, full.unwrapped.reward_space.high[kept])
    for x, y in zip(_rollout(full, seed=0, n_steps=50), _rollout(wrapped, seed=0, n_steps=50)):
        np.testing.assert_array_equal(x[2][kept], y[2])


def test_keep_objectives_on_another_env():
    env = KeepObjectives(mo_gymnasium.make("deep-sea-treasure-v0"), objectives=[1])
    env.reset(seed=0)
    _, reward, *_ = env.step(3)
    np.testing.assert_array_equal(reward, [-1])


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"objectives": [6]}, "objectives"),
        ({"objectives": [-1]}, "objectives"),
        ({"objectives": [1, 1]}, "objectives"),
        ({"objectives": []}, "objectives"),
        ({"objectives": ["a"]}, "objectives"),
        ({"k": 0}, "k"),
        ({"k": 7}, "k"),
        ({}, "objectives/k"),
        ({"objectives": [0], "k": 1}, "objectives/k"),
    ],
)
def test_keep_objectives_errors_name_the_parameter(kwargs, parameter):
    with pytest.raises(ValueError, match=f"^{parameter}: "):
        KeepObjectives(mo_gymnasium.make("fruit-tree-v0", depth=7), **kwargs)


# ---- make_task --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "kwargs", "message"),
    [
        (("foo",), {}, "env: unknown environment 'foo'; allowed: deep-sea-treasure, fruit-tree, toy"),
        (("dst",), {"map": "bar"}, "map: unknown map 'bar'; allowed: default, concave, mirrored, mocac"),
        (("toy",), {"map": "default"}, "map: only deep-sea-treasure has maps"),
        (("fruit-tree",), {"objectives": (7,)}, "objectives: index 7 out of range for fruit-tree (6 objectives: 0..5)"),
        (("fruit-tree",), {"objectives": (1, 1)}, "objectives: duplicate index 1"),
        (("fruit-tree",), {"objectives": ()}, "objectives: must keep at least one"),
        (("fruit-tree",), {"objectives": "0,x"}, "objectives: expected comma-separated integers"),
        (("dst",), {"objectives": (1,)}, "objectives: deep-sea-treasure keeps all its objectives"),
        (("toy",), {"gamma": 1.5}, "gamma: must be in (0, 1], got 1.5"),
        (("toy",), {"gamma": 0.0}, "gamma: must be in (0, 1], got 0.0"),
        (("toy",), {"gamma": (0.9, 0.9, 0.9)}, "gamma: needs 1 or 2 values (one per objective), got 3"),
        (("toy",), {"horizon": 0}, "horizon: must be a positive integer, got 0"),
    ],
)
def test_make_task_errors_name_the_parameter(args, kwargs, message):
    with pytest.raises(TaskError) as info:
        make_task(*args, **kwargs)
    assert str(info.value).startswith(message)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


def test_make_task_defaults_and_aliases():
    toy = make_task("toy-momdp")
    assert (toy.name, toy.gamma, toy.horizon, toy.objectives, toy.n_actions) == ("toy", (1.0, 1.0), 2, (0, 1), 2)
    assert toy.objective_names == ("r0", "r1") and toy.action_names == ("a0", "a1") and toy.n_features == 6
    ft = make_task("fruit_tree")
    assert ft == make_task("fruittree") == make_task("fruit-tree", objectives="0,1,2", gamma=0.99)
    assert (ft.gamma, ft.horizon, ft.objectives, ft.n_features) == ((0.99,) * 3, 7, (0, 1, 2), 255)
    assert ft.objective_names == ("protein", "carbs", "fats") and ft.action_names == ("left", "right")
    assert make_task("fruit-tree", objectives=(3, 5)).objective_names == ("vitamins", "water")
    dst = make_task("dst")
    assert (dst.name, dst.map, dst.gamma, dst.horizon, dst.n_actions) == ("deep-sea-treasure", "default", (1.0, 1.0), 100, 4)
    assert dst.objective_names == ("treasure", "time") and dst.action_names == ("up", "down", "left", "right")
    assert make_task("dst", gamma=(0.9, 1.0)).gamma == (0.9, 1.0)
    assert make_task("dst", map="mocac").n_features == 132
    assert make_task("dst", map="mirrored").n_features == 220


def test_task_round_trips_and_is_a_value(task):
    again = make_task(**task.to_json())
    assert again == task and hash(again) == hash(task)
    assert {task: 1}[again] == 1
    task.states()  # fill the caches: they must not affect pickling or equality
    assert pickle.loads(pickle.dumps(task)) == task
    assert set(task.to_json()) == {"name", "map", "objectives", "gamma", "horizon"}
    assert make_task("fruit-tree", objectives=(0, 1)) != make_task("fruit-tree", objectives=(0, 1, 2))


def test_make_env_returns_fresh_envs(task):
    a, b = task.make_env(), task.make_env()
    assert a is not b and a.unwrapped is not b.unwrapped
    assert isinstance(a, gym.Env)
    assert a.spec.max_episode_steps == task.horizon
