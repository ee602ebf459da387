"""Tasks: the one object through which the rest of the library sees an environment.

A `Task` is a frozen value (name, map, kept objectives, discounts, horizon) that knows how to build a
fresh environment, encode its observations for a network, bound its rewards, pick a default
categorical support, and expose the real environment's dynamics as an exact model for the oracle
and the dashboard. Build one with `make_task`.

What differs between environments is declared once, by the environment's own folder under
``mocdqn/envs/`` (see :class:`Environment`): each folder registers itself with :func:`register`
when the package is imported, so adding an environment touches that folder only.
"""

from __future__ import annotations

import json
import threading
import warnings
from collections import deque
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import mo_gymnasium
import numpy as np

from mocdqn.envs.wrappers import KeepObjectives

State = Hashable
Transition = tuple[float, State, np.ndarray, bool]


class TaskError(ValueError):
    """A bad task parameter; the one-line message names the parameter and what is allowed."""


# --------------------------------------------------------------------------------------------------
# What an environment's folder declares
# --------------------------------------------------------------------------------------------------


class Model(Protocol):
    """An environment's dimensions, network encoding and exact dynamics (its folder's ``model.py``)."""

    reward_dim: int
    objective_names: tuple[str, ...]
    action_names: tuple[str, ...]
    default_objectives: tuple[int, ...]
    default_gamma: float
    default_horizon: int
    any_objectives: bool  # whether a subset of objectives may be kept
    env_kwargs: dict

    def env_id(self, map: str | None) -> str: ...
    def n_features(self, map: str | None) -> int: ...
    def node_index(self, obs: np.ndarray, map: str | None) -> np.ndarray: ...
    def legal(self, obs: np.ndarray, map: str | None) -> np.ndarray | None: ...
    def state_of(self, obs: Any) -> State: ...
    def observation(self, state: State) -> Any: ...
    def transitions(self, env: gym.Env, state: State, action: int) -> list[Transition]: ...
    def support(self, map: str | None, objectives: tuple[int, ...]) -> dict: ...


@dataclass(frozen=True)
class ModelGraph:
    """The exact model below the start, breadth first up to the horizon (:meth:`Task.graph`).

    ``parent[s]`` is ``(previous state, action, reward)`` on a shortest path from the start (None at
    the start); ``edges`` are dicts ``{"from", "to", "action", "reward", "prob", "terminal"}``.
    """

    start: State
    states: list[State]
    terminal: frozenset
    parent: dict
    edges: list[dict]


@dataclass(frozen=True)
class Environment:
    """Everything mocdqn knows of one environment, declared by its folder under ``mocdqn/envs/``.

    Attributes:
        name: the canonical name (``make_task(name)``); aliases: other names accepted for it.
        model: dimensions, encoding and exact dynamics (:class:`Model`).
        deterministic: every transition has a single outcome (evaluation needs one greedy episode).
        has_action_mask: some states forbid some actions.
        config: tuned MO-CDQN hyper-parameters (``defaults.py``), applied by ``default_config``.
        default_utility: the utility spec a user is offered first (``defaults.py``).
        label, layout, state_form: what the page draws and says (``layout.py``).
        maps: map name -> anything (a registry other folders may add to); empty: no maps.
        map_aliases: other names of maps; default_map: the map when none is given.
    """

    name: str
    model: Model
    deterministic: bool
    has_action_mask: bool
    config: Mapping[str, Any]
    label: Callable[[Task, State], str]
    layout: Callable[[Task, ModelGraph], dict]
    state_form: Callable[[Task], str]
    aliases: tuple[str, ...] = ()
    default_utility: str = "product"
    maps: Mapping[str, Any] = field(default_factory=dict)
    map_aliases: Mapping[str, str] = field(default_factory=dict)
    default_map: str | None = None

    def to_json(self) -> dict:
        """What a client needs to offer this environment (the dashboard's training form)."""
        m = self.model
        return {"name": self.name, "aliases": list(self.aliases), "objective_names": list(m.objective_names),
                "default_objectives": list(m.default_objectives), "any_objectives": m.any_objectives,
                "action_names": list(m.action_names), "default_gamma": m.default_gamma,
                "default_horizon": m.default_horizon, "deterministic": self.deterministic,
                "maps": list(self.maps), "default_map": self.default_map, "default_utility": self.default_utility}


_ENVIRONMENTS: dict[str, Environment] = {}

#: How `make_task` builds the task of a Gymnasium environment it has no exact model of: set by
#: :mod:`mocdqn.envs.generic` when it is imported (``{"make": make_gym_task}``).
_GENERIC: dict[str, Callable[..., Task]] = {}


def register(env: Environment) -> Environment:
    """Make ``env`` known to `make_task` (its folder calls this when ``mocdqn.envs`` is imported)."""
    _ENVIRONMENTS[env.name] = env
    return env


def environment(name: str) -> Environment:
    """The registered environment of a canonical name."""
    return _ENVIRONMENTS[name]


def environment_names() -> tuple[str, ...]:
    """The canonical names of every registered environment."""
    return tuple(_ENVIRONMENTS)


def quiet_make(env_id: str, **kwargs) -> gym.Env:
    """`mo_gymnasium.make`, without MO-Gym DST's own float64 reward-space warning (not ours to fix)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*precision lowered by casting to float32.*")
        return mo_gymnasium.make(env_id, **kwargs)


def step_real_env(env: gym.Env, state: State, action: int) -> list[Transition]:
    """One deterministic MO-Gymnasium step from `state`: set `current_state`, call the env's own `step`."""
    env.current_state = np.array(state, dtype=np.int32)
    obs, reward, terminated, _, _ = env.step(action)
    return [(1.0, tuple(int(x) for x in np.asarray(obs).reshape(-1)), np.asarray(reward), bool(terminated))]


# --------------------------------------------------------------------------------------------------
# Task
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Task:
    """An environment with its kept objectives, discounts and horizon. Build with `make_task`.

    Hashable and compared by value (the lazily built model env and its caches take no part).
    The model methods (`transitions`, `states`, `graph`, ...) cache in the instance, under a lock of
    the instance: one Task may be shared between threads.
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
        object.__setattr__(self, "_lock", threading.RLock())   # the model env is stepped in place

    @property
    def n_objectives(self) -> int:
        return len(self.objectives)

    @property
    def environment(self) -> Environment:
        """What the environment's folder declares (metadata, model, page layout, tuned defaults)."""
        return environment(self.name)

    @property
    def _adapter(self) -> Model:
        return environment(self.name).model

    def __reduce__(self):
        # Pickle as the recipe, not the cached model env.
        return (_task_from_json, (self.to_json(),))

    # ---- environments ----------------------------------------------------------------------------

    def make_env(self, render_mode: str | None = None) -> gym.Env:
        """A fresh env (via `mo_gymnasium.make`) truncated at `horizon` steps, with only the kept objectives."""
        env = self._new_env(render_mode)
        if self.objectives != tuple(range(int(env.unwrapped.reward_space.shape[0]))):
            env = KeepObjectives(env, objectives=self.objectives)
        return env

    def _new_env(self, render_mode: str | None) -> gym.Env:
        """The environment `make_env` wraps: all its objectives, truncated at `horizon`."""
        a = self._adapter
        return quiet_make(a.env_id(self.map), render_mode=render_mode, max_episode_steps=self.horizon, **a.env_kwargs)

    def _model_env(self) -> gym.Env:
        with self._lock:
            env = self._cache.get("env")
            if env is None:
                env = quiet_make(self._adapter.env_id(self.map), **self._adapter.env_kwargs).unwrapped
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
    def has_exact_model(self) -> bool:
        """Whether the task has an exact model (the oracle, the walks, the drawn layout): the modelled
        environments do; a :class:`~mocdqn.envs.generic.GymTask` does not."""
        return True

    @property
    def support_note(self) -> list[str]:
        """Why the default support is what it is (a modelled environment's is tuned by hand: none)."""
        return []

    @property
    def deterministic(self) -> bool:
        """Whether every transition has a single outcome, as the environment declares."""
        return self.environment.deterministic

    @property
    def has_action_mask(self) -> bool:
        """Whether some states forbid some actions, as the environment declares."""
        return self.environment.has_action_mask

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
        with self._lock:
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
        found = table.get(key)
        if found is None:
            with self._lock:
                idx = np.array(self.objectives)
                outcomes = []
                for p, next_state, reward, terminated in self._adapter.transitions(self._model_env(), state, action):
                    kept = np.array(reward, dtype=np.float32)[idx]
                    kept.flags.writeable = False  # cached and shared
                    outcomes.append((float(p), next_state, kept, bool(terminated)))
                found = table[key] = tuple(outcomes)
        return list(found)

    def state_of(self, obs: Any) -> State:
        """The model state of an observation (the inverse of `observation`)."""
        return self._adapter.state_of(obs)

    def observation(self, state: State) -> Any:
        """The observation the env emits in `state`."""
        return self._adapter.observation(_as_state(state))

    def states(self) -> list[State]:
        """Every state reachable from the initial state within `horizon` steps, in breadth-first order
        (terminal states included, not expanded)."""
        with self._lock:
            return self._states()

    def _states(self) -> list[State]:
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

    def graph(self) -> ModelGraph:
        """The exact model as a graph (breadth-first from the start, up to the horizon); cached."""
        with self._lock:
            if "graph" not in self._cache:
                self._cache["graph"] = _model_graph(self)
            return self._cache["graph"]

    def label(self, state: State) -> str:
        """How the page names ``state`` ("s2", "(3, 4) treasure 8.2", "node 2.1")."""
        return self.environment.label(self, _as_state(state))

    def layout(self) -> dict:
        """What the page draws: the environment's geometry (``{"kind": "graph" | "grid" | "tree", ...}``)."""
        return self.environment.layout(self, self.graph())

    @property
    def state_form(self) -> str:
        """The form of a state, in words, for error messages ("[row, col] of a reachable ... cell")."""
        return self.environment.state_form(self)


def _model_graph(task: Task) -> ModelGraph:
    """Breadth-first over the exact model: states, terminal states, first paths and every edge."""
    start = task.initial_state()
    terminal: set = set()
    parent: dict = {start: None}
    edges: list[dict] = []
    depth = {start: 0}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        if s in terminal or depth[s] >= task.horizon:
            continue
        for a in range(task.n_actions):
            try:
                outcomes = task.transitions(s, a)
            except ValueError:      # e.g. the toy's terminal states have no transitions
                terminal.add(s)
                break
            for p, s2, r, term in outcomes:
                edges.append({"from": s, "to": s2, "action": a, "reward": np.asarray(r, dtype=float).tolist(),
                              "prob": float(p), "terminal": bool(term)})
                if term:
                    terminal.add(s2)
                if s2 not in parent:
                    parent[s2] = (s, a, np.asarray(r, dtype=float))
                    depth[s2] = depth[s] + 1
                    queue.append(s2)
    return ModelGraph(start, task.states(), frozenset(terminal), parent, edges)


def _as_state(state: Any) -> State:
    """Accept (s,), s, [row, col], arrays...: the model's tuple-of-ints form."""
    return tuple(int(x) for x in np.asarray(state).reshape(-1))


def _task_from_json(recipe: dict) -> Task:
    return make_task(**recipe)


# --------------------------------------------------------------------------------------------------
# make_task
# --------------------------------------------------------------------------------------------------


def make_task(
    name: str | gym.Env,
    *,
    objectives: Sequence[int] | str | None = None,
    map: str | None = None,
    gamma: float | Sequence[float] | str | None = None,
    horizon: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    stochastic: bool | None = None,
    derived: Mapping[str, Any] | None = None,
) -> Task:
    """Validate the parameters and build a `Task`; raises `TaskError` naming the bad parameter.

    Args:
        name: a registered environment (`environment_names()`: the paper's "toy", "fruit-tree" and
            "deep-sea-treasure"), one of its aliases ("toy-momdp", "fruit_tree", "fruittree", "dst"), or
            its Gymnasium id (`gym_ids()`: "fruit-tree-v0", "deep-sea-treasure-v0",
            "deep-sea-treasure-concave-v0", "mocdqn/toy-momdp-v0", ...; a map's id names the map), or an env
            object made from one of those ids (with the keyword arguments the exact model assumes:
            Fruit-Tree at depth 7).
        objectives: indices of the env's objectives to keep, or a string "0,1,2". Fruit-Tree: any distinct
            indices in 0..5, default (0, 1, 2); other envs keep all their objectives.
        map: for an environment with maps (Deep-Sea-Treasure: "default" (alias "convex"), "concave",
            "mirrored", "mocac").
        gamma: one discount for all objectives or one per kept objective, each in (0, 1] (also "0.9" or
            "0.9,0.99"). Default: toy 1.0, fruit-tree 0.99, deep-sea-treasure 1.0.
        horizon: truncate episodes at this many steps. Default: toy 2, fruit-tree 7, deep-sea-treasure 100;
            another Gymnasium environment: its registered time limit, else 200.
        env_kwargs: keyword arguments of ``mo_gymnasium.make`` for a Gymnasium id. An id of one of the
            modelled environments made with other keyword arguments than its model assumes is trained as
            any other Gymnasium environment (no exact model).
        stochastic: declare whether a Gymnasium environment without an exact model is stochastic (default:
            its probe decides, :mod:`mocdqn.envs.generic`); the modelled environments declare it themselves.
        derived: what a `GymTask`'s probe derived (its recipe's ``derived``; a loaded checkpoint passes it).

    Any other registered Gymnasium id with discrete actions and a vector reward (``resource-gathering-v0``,
    ``four-room-v0``, ``mo-mountaincar-v0``, ...) or an env object made from one becomes a
    :class:`~mocdqn.envs.generic.GymTask`: encoding and support derived from the environment, no exact model.
    """
    unmodelled = False       # an env object that is not exactly one of the modelled environments
    if isinstance(name, gym.Env):
        name, map, given_kwargs = _from_env_object(name, map)
        if given_kwargs is not None:
            if env_kwargs is not None and dict(env_kwargs) != given_kwargs:
                raise TaskError(f"env_kwargs: the env object was made with {given_kwargs!r}; "
                                f"got env_kwargs={dict(env_kwargs)!r} as well")
            env_kwargs, unmodelled = given_kwargs, True
    if isinstance(name, str) and name.strip() in gym.registry and (unmodelled or _generic(name.strip(), env_kwargs, derived)):
        if map is not None:
            raise TaskError(f"map: only the modelled environments have maps, got map={map!r} for {name.strip()}")
        return _GENERIC["make"](name.strip(), env_kwargs=env_kwargs, objectives=objectives, gamma=gamma, horizon=horizon,
                             stochastic=stochastic, derived=derived)
    if derived is not None or stochastic is not None:
        raise TaskError(f"stochastic: {name} has an exact model, which declares its own dynamics")
    by_id = _from_gym_id(name)
    if by_id is not None:
        canonical, id_map = by_id
        if map is not None and _canonical_map(environment(canonical), map) != id_map:
            raise TaskError(f"map: {name} is the {canonical} map {id_map!r}; got map={map!r} as well (give one of them)")
        map = id_map
    else:
        canonical = _canonical_name(name)
    env = environment(canonical)
    adapter = env.model
    map_ = _canonical_map(env, map)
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


def gym_ids() -> dict[str, tuple[str, str | None]]:
    """The Gymnasium id of every registered environment (and of each of its maps) -> (name, map):
    ``"deep-sea-treasure-concave-v0" -> ("deep-sea-treasure", "concave")``. `make_task` takes these too."""
    out: dict[str, tuple[str, str | None]] = {}
    for env in _ENVIRONMENTS.values():
        for m in env.maps or [None]:
            out.setdefault(env.model.env_id(m), (env.name, m))
    return out


def _from_env_object(env: gym.Env, map: Any) -> tuple[str, Any, dict | None]:
    """An env object -> its Gymnasium id, the map it implies and, when it is not exactly one of the modelled
    environments (another id, or other keyword arguments than the model assumes), the keyword arguments it
    was made with (None: the modelled task)."""
    spec = env.spec or env.unwrapped.spec
    env_id = spec.id if spec is not None else None
    if env_id is None or env_id not in gym.registry:
        raise TaskError(f"env: an environment of class {type(env.unwrapped).__name__} without a registered Gymnasium id; "
                        f"register it (gymnasium.register) and pass the id, or make it with mo_gymnasium.make")
    given = dict(spec.kwargs or {})
    registered = dict(gym.spec(env_id).kwargs or {})
    extra = {k: v for k, v in given.items() if k not in registered or not _same_kwarg(v, registered[k])}
    known = gym_ids().get(env_id)
    if known is None:
        return env_id, map, _jsonable(env_id, extra)
    expected = environment(known[0]).model.env_kwargs
    wanted = {**registered, **expected}
    differs = sorted(k for k in set(wanted) | set(given)
                     if k not in given or k not in wanted or not _same_kwarg(given[k], wanted[k]))
    if differs:
        return env_id, map, _jsonable(env_id, extra)
    return env_id, map, None


def _jsonable(env_id: str, kwargs: dict) -> dict:
    out = {}
    for k, v in kwargs.items():
        v = v.tolist() if isinstance(v, np.ndarray) else v
        try:
            json.dumps(v)
        except TypeError:
            raise TaskError(f"env: {env_id} was made with {k}={v!r}, which is not a JSON value; mocdqn stores an env's "
                            f"keyword arguments in its checkpoints, so make it with JSON values") from None
        out[k] = v
    return out


def _generic(env_id: str, env_kwargs: Mapping | None, derived: Mapping | None) -> bool:
    """Whether a registered id is trained without an exact model: it has none, or it is asked with keyword
    arguments other than its model's, or its recipe says so."""
    if derived is not None:
        return True
    known = gym_ids().get(env_id)
    if known is None:
        return True
    if not env_kwargs:
        return False
    expected = environment(known[0]).model.env_kwargs
    return any(k not in expected or not _same_kwarg(v, expected[k]) for k, v in dict(env_kwargs).items())


def _same_kwarg(a: Any, b: Any) -> bool:
    try:
        return bool(np.array_equal(np.asarray(a), np.asarray(b))) if isinstance(a, np.ndarray) or isinstance(b, np.ndarray) else a == b
    except (TypeError, ValueError):
        return False


def _from_gym_id(name: Any) -> tuple[str, str | None] | None:
    if not isinstance(name, str):
        return None
    return gym_ids().get(name.strip())


def _canonical_name(name: Any) -> str:
    key = name.strip().lower() if isinstance(name, str) else None
    for env in _ENVIRONMENTS.values():
        if key == env.name or key in env.aliases:
            return env.name
    allowed = ", ".join(environment_names())
    ids = ", ".join(gym_ids())
    raise TaskError(f"env: unknown environment {name!r}; allowed: {allowed} (or their Gymnasium ids {ids})")


def _canonical_map(env: Environment, map: Any) -> str | None:
    if not env.maps:
        if map is not None:
            with_maps = ", ".join(e.name for e in _ENVIRONMENTS.values() if e.maps)
            raise TaskError(f"map: only {with_maps} has maps, got map={map!r} for {env.name}")
        return None
    if map is None:
        return env.default_map
    key = map.strip().lower() if isinstance(map, str) else None
    key = env.map_aliases.get(key, key)
    if key not in env.maps:
        aliases = ", ".join(f"{a} = {m}" for a, m in env.map_aliases.items())
        raise TaskError(f"map: unknown map {map!r}; allowed: {', '.join(env.maps)}" + (f" ({aliases})" if aliases else ""))
    return key


def _parse_objectives(name: str, adapter: Model, objectives: Any) -> tuple[int, ...]:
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




def state_id(state: State) -> str:
    """A state's id in the page and the API: its numbers joined by commas ("0,3")."""
    return ",".join(str(int(x)) for x in state)


__all__ = [
    "Environment",
    "Model",
    "ModelGraph",
    "Task",
    "TaskError",
    "environment",
    "environment_names",
    "gym_ids",
    "make_task",
    "register",
    "state_id",
]
