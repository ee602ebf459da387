"""Tasks: the one object through which the rest of the library sees an environment.

A `Task` is a frozen value (name, map, kept objectives, discounts, horizon) that knows how to build a
fresh environment, encode its observations for a network, bound its rewards, pick a default
categorical support, and expose the real environment's dynamics as an exact model for the oracle
and the dashboard. Build one with `make_task`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import gymnasium as gym
import mo_gymnasium
import numpy as np

from mocdqn.envs.deep_sea_treasure import DST_ENV_IDS, DST_MAP_ARRAYS
from mocdqn.envs.toy import ACTION_MASKS as TOY_ACTION_MASKS
from mocdqn.envs.toy import ToyMOMDP
from mocdqn.envs.wrappers import KeepObjectives

TASK_NAMES = ("toy", "fruit-tree", "deep-sea-treasure")
TASK_ALIASES = {
    "dst": "deep-sea-treasure",
    "deep_sea_treasure": "deep-sea-treasure",
    "fruit_tree": "fruit-tree",
    "fruittree": "fruit-tree",
    "toy-momdp": "toy",
}
DST_MAPS = ("default", "concave", "mirrored", "mocac")
DST_MAP_ALIASES = {"convex": "default"}
FRUIT_TREE_DEPTH = 7  # the paper's (Sec. 5.1.2)

State = Hashable
Transition = tuple[float, State, np.ndarray, bool]


class TaskError(ValueError):
    """A bad task parameter; the one-line message names the parameter and what is allowed."""


# --------------------------------------------------------------------------------------------------
# Per-environment adapters: what differs between environments, behind one small protocol.
# --------------------------------------------------------------------------------------------------


class _Adapter(Protocol):
    env_id_default: str
    env_kwargs: dict
    reward_dim: int
    objective_names: tuple[str, ...]
    action_names: tuple[str, ...]
    default_objectives: tuple[int, ...]
    default_gamma: float
    default_horizon: int
    any_objectives: bool  # whether a subset of objectives may be kept

    def env_id(self, map: str | None) -> str: ...
    def n_features(self, map: str | None) -> int: ...
    def node_index(self, obs: np.ndarray, map: str | None) -> np.ndarray: ...
    def legal(self, obs: np.ndarray, map: str | None) -> np.ndarray | None: ...
    def state_of(self, obs: Any) -> State: ...
    def observation(self, state: State) -> Any: ...
    def transitions(self, env: gym.Env, state: State, action: int) -> list[tuple[float, State, np.ndarray, bool]]: ...
    def support(self, map: str | None, objectives: tuple[int, ...]) -> dict: ...


def _quiet_make(env_id: str, **kwargs) -> gym.Env:
    """`mo_gymnasium.make`, without MO-Gym DST's own float64 reward-space warning (not ours to fix)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*precision lowered by casting to float32.*")
        return mo_gymnasium.make(env_id, **kwargs)


def _step_real_env(env: gym.Env, state: State, action: int) -> list[tuple[float, State, np.ndarray, bool]]:
    """One deterministic MO-Gymnasium step from `state`: set `current_state`, call the env's own `step`."""
    env.current_state = np.array(state, dtype=np.int32)
    obs, reward, terminated, _, _ = env.step(action)
    return [(1.0, tuple(int(x) for x in np.asarray(obs).reshape(-1)), np.asarray(reward), bool(terminated))]


class _Toy:
    env_id_default = "mocdqn/toy-momdp-v0"
    env_kwargs: dict = {}
    reward_dim = 2
    objective_names = ("r0", "r1")
    action_names = ("a0", "a1")
    default_objectives = (0, 1)
    default_gamma = 1.0
    default_horizon = 2
    any_objectives = False

    def env_id(self, map):
        return self.env_id_default

    def n_features(self, map):
        return 6

    def node_index(self, obs, map):
        return obs.reshape(obs.shape[0], -1)[:, 0].astype(np.int64)

    def legal(self, obs, map):
        return TOY_ACTION_MASKS[self.node_index(obs, map)].astype(bool)

    def state_of(self, obs):
        return (int(np.asarray(obs).reshape(-1)[0]),)

    def observation(self, state):
        return np.int64(state[0])

    def transitions(self, env, state, action):
        # The toy is stochastic, so its model is its own static table rather than a replayed step.
        return [(p, (s2,), r, term) for p, s2, r, term in ToyMOMDP.transitions(state[0], action)]

    def support(self, map, objectives):
        # Integer grid: every return of the toy (5, 3), (11, 1), (1, 11) is an atom.
        return {"v_min": [0.0, 0.0], "v_max": [11.0, 11.0], "n_atoms": [12, 12]}


class _FruitTree:
    env_id_default = "fruit-tree-v0"
    env_kwargs = {"depth": FRUIT_TREE_DEPTH}
    reward_dim = 6
    objective_names = ("protein", "carbs", "fats", "vitamins", "minerals", "water")
    action_names = ("left", "right")
    default_objectives = (0, 1, 2)  # the paper's single-policy setting
    default_gamma = 0.99
    default_horizon = FRUIT_TREE_DEPTH
    any_objectives = True

    def env_id(self, map):
        return self.env_id_default

    def n_features(self, map):
        return 2 ** (FRUIT_TREE_DEPTH + 1) - 1  # every node, leaves included: 255

    def legal(self, obs, map):
        return None  # every action is legal everywhere

    def node_index(self, obs, map):
        obs = obs.reshape(obs.shape[0], 2).astype(np.int64)
        return (1 << obs[:, 0]) - 1 + obs[:, 1]

    def state_of(self, obs):
        return tuple(int(x) for x in np.asarray(obs).reshape(-1))

    def observation(self, state):
        return np.array(state, dtype=np.int32)

    def transitions(self, env, state, action):
        row, index = state
        if not (0 <= row < FRUIT_TREE_DEPTH and 0 <= index < 2**row):
            raise ValueError(f"state: {state} is not an inner node of the depth-{FRUIT_TREE_DEPTH} tree")
        env.terminal = False  # the env's flag is sticky across steps
        return _step_real_env(env, state, action)

    def support(self, map, objectives):
        n = len(objectives)
        return {"v_min": [0.0] * n, "v_max": [10.0] * n, "n_atoms": [11] * n}


class _DeepSeaTreasure:
    env_id_default = DST_ENV_IDS["default"]
    env_kwargs: dict = {}
    reward_dim = 2
    objective_names = ("treasure", "time")  # MO-Gymnasium's order, despite its docstring
    action_names = ("up", "down", "left", "right")
    default_objectives = (0, 1)
    # gamma = 1 so that -time counts steps, as the debt/deadline utility needs (READING-NOTES item 10).
    default_gamma = 1.0
    default_horizon = 100  # MO-Gymnasium's max_episode_steps
    any_objectives = False

    def env_id(self, map):
        return DST_ENV_IDS[map]

    def n_features(self, map):
        n_rows, n_cols = DST_MAP_ARRAYS[map].shape
        return n_rows * n_cols

    def legal(self, obs, map):
        return None  # every action is legal everywhere

    def node_index(self, obs, map):
        obs = obs.reshape(obs.shape[0], 2).astype(np.int64)
        return obs[:, 0] * DST_MAP_ARRAYS[map].shape[1] + obs[:, 1]

    def state_of(self, obs):
        return tuple(int(x) for x in np.asarray(obs).reshape(-1))

    def observation(self, state):
        return np.array(state, dtype=np.int32)

    def transitions(self, env, state, action):
        n_rows, n_cols = env.sea_map.shape
        if not (0 <= state[0] < n_rows and 0 <= state[1] < n_cols):
            raise ValueError(f"state: {state} is outside the {n_rows}x{n_cols} map")
        return _step_real_env(env, state, action)

    def support(self, map, objectives):
        treasure_max = float(math.ceil(np.max(DST_MAP_ARRAYS[map])))
        # Unit spacing while it is cheap (default map: 25 atoms over [0, 24]); 51 atoms beyond that
        # (mocac: [0, 100]; concave and mirrored: [0, 124]).
        n_treasure = int(treasure_max) + 1 if treasure_max <= 50 else 51
        return {"v_min": [0.0, -50.0], "v_max": [treasure_max, 0.0], "n_atoms": [n_treasure, 51]}


_ADAPTERS: dict[str, _Adapter] = {"toy": _Toy(), "fruit-tree": _FruitTree(), "deep-sea-treasure": _DeepSeaTreasure()}


# --------------------------------------------------------------------------------------------------
# Task
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Task:
    """An environment with its kept objectives, discounts and horizon. Build with `make_task`.

    Hashable and compared by value (the lazily built model env and its caches take no part).
    The model methods (`transitions`, `states`, ...) cache in the instance; one Task is not meant to
    be shared between threads.
    States of the model are tuples: `(s,)` for the toy, `(row, index)` for Fruit-Tree, `(row, col)`
    for Deep-Sea-Treasure, i.e. the observation as a tuple of ints.
    """

    name: str
    map: str | None
    objectives: tuple[int, ...]
    objective_names: tuple[str, ...]
    gamma: tuple[float, ...]
    horizon: int
    n_actions: int
    action_names: tuple[str, ...]
    n_features: int

    def __post_init__(self):
        # Lazily built model env and memo tables: an attribute, not a field, so that ==, hash,
        # repr and dataclasses.asdict ignore it.
        object.__setattr__(self, "_cache", {})

    @property
    def n_objectives(self) -> int:
        return len(self.objectives)

    @property
    def _adapter(self) -> _Adapter:
        return _ADAPTERS[self.name]

    def __reduce__(self):
        # Pickle as the recipe, not the cached model env.
        return (_task_from_json, (self.to_json(),))

    # ---- environments ----------------------------------------------------------------------------

    def make_env(self, render_mode: str | None = None) -> gym.Env:
        """A fresh env (via `mo_gymnasium.make`) truncated at `horizon` steps, with only the kept objectives."""
        a = self._adapter
        env = _quiet_make(a.env_id(self.map), render_mode=render_mode, max_episode_steps=self.horizon, **a.env_kwargs)
        if self.objectives != tuple(range(a.reward_dim)):
            env = KeepObjectives(env, objectives=self.objectives)
        return env

    def _model_env(self) -> gym.Env:
        env = self._cache.get("env")
        if env is None:
            env = _quiet_make(self._adapter.env_id(self.map), **self._adapter.env_kwargs).unwrapped
            env.reset(seed=0)
            self._cache["env"] = env
        return env

    # ---- network input ---------------------------------------------------------------------------

    def encode(self, obs: Any) -> np.ndarray:
        """One observation -> float32 [n_features]: one-hot of the state's identity (READING-NOTES item 13)."""
        return self.encode_batch(np.asarray(obs)[None])[0]

    def encode_batch(self, obs: np.ndarray) -> np.ndarray:
        """[B, *obs_shape] -> float32 [B, n_features], one-hot: toy state index; Fruit-Tree node
        2**row - 1 + index; Deep-Sea-Treasure cell row * n_cols + col."""
        obs = np.asarray(obs)
        index = self._adapter.node_index(obs, self.map)
        if index.size and (index.min() < 0 or index.max() >= self.n_features):
            raise ValueError(f"obs: encodes node indices outside 0..{self.n_features - 1} for {self.name}")
        out = np.zeros((index.shape[0], self.n_features), dtype=np.float32)
        out[np.arange(index.shape[0]), index] = 1.0
        return out

    @property
    def deterministic(self) -> bool:
        """Whether every transition has a single outcome (all but the toy's s2)."""
        return self.name != "toy"

    @property
    def has_action_mask(self) -> bool:
        """Whether some states forbid some actions (the toy's s1 and s2 have a single action)."""
        return self.name == "toy"

    def legal_actions(self, obs: np.ndarray) -> np.ndarray:
        """[B, *obs_shape] -> bool [B, n_actions]: which actions are legal (all, except where a
        task has an action mask; the env's `info["action_mask"]` says the same)."""
        obs = np.asarray(obs)
        mask = self._adapter.legal(obs, self.map)
        if mask is None:
            return np.ones((obs.shape[0], self.n_actions), dtype=bool)
        return mask

    # ---- scales ----------------------------------------------------------------------------------

    def reward_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) float32 [n_objectives]: the env's `reward_space` restricted to the kept objectives."""
        space = self._model_env().reward_space
        idx = list(self.objectives)
        return space.low[idx].astype(np.float32), space.high[idx].astype(np.float32)

    def default_support(self) -> dict:
        """`{"v_min": [...], "v_max": [...], "n_atoms": [...]}`, one entry per kept objective."""
        support = self._adapter.support(self.map, self.objectives)
        return {key: list(values) for key, values in support.items()}

    def to_json(self) -> dict:
        """The recipe: `make_task(**task.to_json()) == task`."""
        return {
            "name": self.name,
            "map": self.map,
            "objectives": list(self.objectives),
            "gamma": list(self.gamma),
            "horizon": self.horizon,
        }

    # ---- exact model (the real env's dynamics) ---------------------------------------------------

    def initial_state(self) -> State:
        """The state a reset env starts in (all our tasks have one)."""
        if "initial" not in self._cache:
            obs, _ = self._model_env().reset(seed=0)
            self._cache["initial"] = self._adapter.state_of(obs)
        return self._cache["initial"]

    def transitions(self, state: State, action: int) -> list[Transition]:
        """`[(probability, next_state, reward float32 [n_objectives], terminated), ...]` for a non-terminal
        state. Fruit-Tree and Deep-Sea-Treasure are stepped for real (set `current_state`, call `step`);
        the toy reads its static model. The time limit is not part of the model: see `horizon`.
        """
        action = int(action)
        if not 0 <= action < self.n_actions:
            raise ValueError(f"action: must be in 0..{self.n_actions - 1}, got {action}")
        state = _as_state(state)
        table = self._cache.setdefault("transitions", {})
        key = (state, action)
        if key not in table:
            idx = np.array(self.objectives)
            outcomes = []
            for p, next_state, reward, terminated in self._adapter.transitions(self._model_env(), state, action):
                kept = np.array(reward, dtype=np.float32)[idx]
                kept.flags.writeable = False  # cached and shared
                outcomes.append((float(p), next_state, kept, bool(terminated)))
            table[key] = tuple(outcomes)
        return list(table[key])

    def state_of(self, obs: Any) -> State:
        """The model state of an observation (the inverse of `observation`)."""
        return self._adapter.state_of(obs)

    def observation(self, state: State) -> Any:
        """The observation the env emits in `state`."""
        return self._adapter.observation(_as_state(state))

    def states(self) -> list[State]:
        """Every state reachable from the initial state within `horizon` steps, in breadth-first order
        (terminal states included, not expanded)."""
        if "states" not in self._cache:
            start = self.initial_state()
            seen, order, frontier = {start}, [start], [start]
            for _ in range(self.horizon):
                expand = []
                for state in frontier:
                    for action in range(self.n_actions):
                        for _, next_state, _, terminated in self.transitions(state, action):
                            if next_state not in seen:
                                seen.add(next_state)
                                order.append(next_state)
                                if not terminated:
                                    expand.append(next_state)
                frontier = expand
            self._cache["states"] = order
        return list(self._cache["states"])


def _as_state(state: Any) -> State:
    """Accept (s,), s, [row, col], arrays...: the model's tuple-of-ints form."""
    return tuple(int(x) for x in np.asarray(state).reshape(-1))


def _task_from_json(recipe: dict) -> Task:
    return make_task(**recipe)


# --------------------------------------------------------------------------------------------------
# make_task
# --------------------------------------------------------------------------------------------------


def make_task(
    name: str,
    *,
    objectives: Sequence[int] | str | None = None,
    map: str | None = None,
    gamma: float | Sequence[float] | str | None = None,
    horizon: int | None = None,
) -> Task:
    """Validate the parameters and build a `Task`; raises `TaskError` naming the bad parameter.

    Args:
        name: "toy", "fruit-tree" or "deep-sea-treasure" (aliases "toy-momdp", "fruit_tree", "fruittree", "dst").
        objectives: indices of the env's objectives to keep, or a string "0,1,2". Fruit-Tree: any distinct
            indices in 0..5, default (0, 1, 2); other envs keep all their objectives.
        map: Deep-Sea-Treasure only: "default" (alias "convex"), "concave", "mirrored", "mocac".
        gamma: one discount for all objectives or one per kept objective, each in (0, 1] (also "0.9" or
            "0.9,0.99"). Default: toy 1.0, fruit-tree 0.99, deep-sea-treasure 1.0.
        horizon: truncate episodes at this many steps. Default: toy 2, fruit-tree 7, deep-sea-treasure 100.
    """
    canonical = _canonical_name(name)
    adapter = _ADAPTERS[canonical]
    map_ = _canonical_map(canonical, map)
    kept = _parse_objectives(canonical, adapter, objectives)
    gammas = _parse_gamma(gamma, adapter.default_gamma, len(kept))
    horizon_ = _parse_horizon(horizon, adapter.default_horizon)
    return Task(
        name=canonical,
        map=map_,
        objectives=kept,
        objective_names=tuple(adapter.objective_names[i] for i in kept),
        gamma=gammas,
        horizon=horizon_,
        n_actions=len(adapter.action_names),
        action_names=adapter.action_names,
        n_features=adapter.n_features(map_),
    )


def _canonical_name(name: Any) -> str:
    key = name.strip().lower() if isinstance(name, str) else None
    key = TASK_ALIASES.get(key, key)
    if key not in TASK_NAMES:
        raise TaskError(f"env: unknown environment {name!r}; allowed: {', '.join(TASK_NAMES)}")
    return key


def _canonical_map(name: str, map: Any) -> str | None:
    if name != "deep-sea-treasure":
        if map is not None:
            raise TaskError(f"map: only deep-sea-treasure has maps, got map={map!r} for {name}")
        return None
    if map is None:
        return "default"
    key = map.strip().lower() if isinstance(map, str) else None
    key = DST_MAP_ALIASES.get(key, key)
    if key not in DST_MAPS:
        raise TaskError(f"map: unknown map {map!r}; allowed: {', '.join(DST_MAPS)} (convex = default)")
    return key


def _parse_objectives(name: str, adapter: _Adapter, objectives: Any) -> tuple[int, ...]:
    d = adapter.reward_dim
    if objectives is None:
        return adapter.default_objectives
    if isinstance(objectives, str):
        parts = [p.strip() for p in objectives.split(",") if p.strip()]
        try:
            objectives = [int(p) for p in parts]
        except ValueError:
            raise TaskError(f"objectives: expected comma-separated integers, got {objectives!r}") from None
    if isinstance(objectives, (int, np.integer)) and not isinstance(objectives, bool):
        objectives = [objectives]
    if not isinstance(objectives, Sequence | np.ndarray):
        raise TaskError(f"objectives: expected a sequence of integers, got {objectives!r}")
    kept: list[int] = []
    for i in objectives:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise TaskError(f"objectives: indices must be integers, got {i!r}")
        if not 0 <= i < d:
            raise TaskError(f"objectives: index {int(i)} out of range for {name} ({d} objectives: 0..{d - 1})")
        if int(i) in kept:
            raise TaskError(f"objectives: duplicate index {int(i)} in {tuple(int(j) for j in objectives)}")
        kept.append(int(i))
    if not kept:
        raise TaskError(f"objectives: must keep at least one of {name}'s {d} objectives (0..{d - 1})")
    if not adapter.any_objectives and tuple(kept) != tuple(range(d)):
        raise TaskError(f"objectives: {name} keeps all its objectives {tuple(range(d))}, got {tuple(kept)}")
    return tuple(kept)


def _parse_gamma(gamma: Any, default: float, d: int) -> tuple[float, ...]:
    if gamma is None:
        return (float(default),) * d
    if isinstance(gamma, str):
        parts = [p.strip() for p in gamma.split(",") if p.strip()]
        try:
            gamma = [float(p) for p in parts]
        except ValueError:
            raise TaskError(f"gamma: expected a number or comma-separated numbers, got {gamma!r}") from None
    values = list(gamma) if isinstance(gamma, Sequence | np.ndarray) else [gamma]
    if len(values) not in (1, d):
        allowed = "1 value" if d == 1 else f"1 or {d} values (one per objective)"
        raise TaskError(f"gamma: needs {allowed}, got {len(values)}")
    out = []
    for g in values:
        if isinstance(g, bool) or not isinstance(g, (int, float, np.integer, np.floating)):
            raise TaskError(f"gamma: must be numbers in (0, 1], got {g!r}")
        if not (0.0 < float(g) <= 1.0):  # also rejects nan
            raise TaskError(f"gamma: must be in (0, 1], got {g}")
        out.append(float(g))
    return tuple(out * d if len(out) == 1 else out)


def _parse_horizon(horizon: Any, default: int) -> int:
    if horizon is None:
        return default
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise TaskError(f"horizon: must be a positive integer, got {horizon!r}")
    return int(horizon)


__all__ = [
    "DST_MAPS",
    "FRUIT_TREE_DEPTH",
    "TASK_NAMES",
    "Task",
    "TaskError",
    "make_task",
]
