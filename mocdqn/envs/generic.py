"""Any discrete-action MO-Gymnasium environment as a `Task`, without an exact model.

`make_task("resource-gathering-v0")` (or an env object made by `mo_gymnasium.make`) builds a
:class:`GymTask`. What the paper's three environments declare by hand (their folders under
``mocdqn/envs/``) is derived here from the environment itself, once, when the task is made, by a
short seeded *probe* (random-policy episodes), and stored in the task's recipe (``to_json``), hence
in every checkpoint, so that a loaded agent sees exactly the encoding and support it was trained with:

- **observation encoding** (:class:`Encoding`): the observation is flattened
  (`gymnasium.spaces.flatten`: a `Discrete` becomes a one-hot, `MultiBinary` bits, `MultiDiscrete`
  one one-hot per entry, `Dict`/`Tuple` their parts side by side); then an integer-valued entry of
  finite bounds with at most `MAX_ONE_HOT` values is one-hot encoded (a grid world's row and column),
  an entry of finite bounds is scaled to [-1, 1] by them, and any other entry is standardised by the
  probe's mean and standard deviation.
- **support bounds** (:func:`derive_support`): from `reward_space`, the horizon and gamma where those
  bound every return tightly enough, else from the probe's returns, widened; the reason is kept in
  ``support_note`` and printed by ``mocdqn train``.
- **stochasticity**: the probe runs the same seeded action sequences from resets of different seeds;
  any difference in start, observations, rewards or ends makes the task stochastic (a user may
  declare it instead: ``make_task(id, stochastic=True)``).

Such a task has no exact model: `transitions`, `states`, `graph` and `layout` raise
:class:`NoExactModel`; evaluation is Monte-Carlo (:func:`mocdqn.evaluation.evaluate`). Its model
"states" are flattened observations as tuples of floats (`initial_state` is the observation of
``reset(seed=0)``).
"""
from __future__ import annotations

import importlib.util
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import FlattenObservation

from . import task as _task
from .task import (
    Environment,
    ModelGraph,
    State,
    Task,
    TaskError,
    Transition,
    _parse_gamma,
    _parse_horizon,
    _parse_objectives,
    environment_names,
    quiet_make,
)

#: An integer entry of finite bounds with at most this many values is one-hot encoded.
MAX_ONE_HOT = 32
#: Random-policy probe: at most this many episodes and environment steps.
PROBE_EPISODES = 64
PROBE_STEPS = 20_000
#: Atoms per objective of a derived support, by number of objectives (the grid has n^d atoms).
DEFAULT_ATOMS = {1: 51, 2: 31, 3: 11, 4: 7}
#: Default horizon of an environment registered without a time limit.
DEFAULT_HORIZON = 200
#: Default discount of an environment mocdqn knows nothing of.
DEFAULT_GAMMA = 0.99

#: MO-CDQN's defaults on an environment without tuned ones (`mocdqn.learn.config.default_config`):
#: a smaller network than the library's default and a gradient step every other environment step;
#: 20 evaluation episodes, as its ESR is Monte-Carlo.
GENERIC_CONFIG = dict(hidden=(128, 128), train_frequency=2, eval_every=5_000, eval_episodes=20)

#: Names of the objectives and actions of some MO-Gymnasium environments (from their documentation);
#: others get r0, r1, ... and a0, a1, ...
KNOWN_NAMES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "resource-gathering-v0": (("enemy", "gold", "gem"), ("up", "down", "left", "right")),
    "four-room-v0": (("blue", "green", "red"), ("up", "down", "left", "right")),
    "fishwood-v0": (("fish", "wood"), ("fish", "chop")),
    "breakable-bottles-v0": (("time", "delivered", "potential"), ("left", "right", "pick-up")),
    "mo-mountaincar-v0": (("time", "reverse", "forward"), ("left", "none", "right")),
    "mo-mountaincar-3d-v0": (("time", "reverse", "forward"), ("left", "none", "right")),
    "mo-mountaincar-timemove-v0": (("time", "move"), ("left", "none", "right")),
    "mo-mountaincar-timespeed-v0": (("time", "speed"), ("left", "none", "right")),
    "minecart-v0": (("ore1", "ore2", "fuel"), ("noop", "left", "right", "accelerate", "brake", "mine")),
    "minecart-deterministic-v0": (("ore1", "ore2", "fuel"), ("noop", "left", "right", "accelerate", "brake", "mine")),
}


class NoExactModel(TaskError):
    """The task has no exact model (a Gymnasium environment mocdqn does not model): no oracle, no walks."""


# ------------------------------------------------------------------------------------------------
# Observation encoding
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Encoding:
    """How a flattened observation ``x [n_obs]`` becomes the network's input ``[n_features]``.

    Entries ``onehot`` (indices into x) are one-hot over ``low..low+count-1`` each (values outside are
    clipped to the range); the others are ``(x - center) / scale``. The one-hots come first, then the
    scaled entries, in index order.
    """

    n_obs: int
    onehot: tuple[int, ...]
    low: tuple[int, ...]
    count: tuple[int, ...]
    scaled: tuple[int, ...]
    center: tuple[float, ...]
    scale: tuple[float, ...]
    how: tuple[str, ...]          # per observation entry: "one-hot", "bounds" or "probe"

    @property
    def n_features(self) -> int:
        return int(sum(self.count)) + len(self.scaled)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``[B, n_obs]`` -> float32 ``[B, n_features]``."""
        x = np.asarray(x, dtype=np.float64).reshape(len(x), -1)
        if x.shape[1] != self.n_obs:
            raise ValueError(f"obs: expected flattened observations of {self.n_obs} values, got {x.shape[1]}")
        B = x.shape[0]
        out = np.zeros((B, self.n_features), dtype=np.float32)
        if self.onehot:
            offsets = np.concatenate([[0], np.cumsum(self.count)[:-1]]).astype(np.int64)
            idx = np.rint(x[:, list(self.onehot)]).astype(np.int64) - np.asarray(self.low)[None]
            idx = np.clip(idx, 0, np.asarray(self.count)[None] - 1) + offsets[None]
            out[np.arange(B)[:, None], idx] = 1.0
        if self.scaled:
            k = int(sum(self.count))
            out[:, k:] = (x[:, list(self.scaled)] - np.asarray(self.center)[None]) / np.asarray(self.scale)[None]
        return out

    def to_json(self) -> dict:
        return {"n_obs": self.n_obs, "onehot": list(self.onehot), "low": list(self.low), "count": list(self.count),
                "scaled": list(self.scaled), "center": list(self.center), "scale": list(self.scale), "how": list(self.how)}

    @classmethod
    def from_json(cls, data: Mapping) -> Encoding:
        try:
            return cls(int(data["n_obs"]), tuple(int(i) for i in data["onehot"]), tuple(int(i) for i in data["low"]),
                       tuple(int(i) for i in data["count"]), tuple(int(i) for i in data["scaled"]),
                       tuple(float(v) for v in data["center"]), tuple(float(v) for v in data["scale"]),
                       tuple(str(h) for h in data["how"]))
        except (KeyError, TypeError, ValueError) as e:
            raise TaskError(f"encoding: malformed observation encoding in the task's recipe ({e})") from None


def make_encoding(space: spaces.Space, samples: np.ndarray) -> Encoding:
    """The encoding of ``space`` (flattened), with ``samples [N, n_obs]`` (flattened observations the probe
    saw) for the entries whose bounds are not finite."""
    flat = spaces.flatten_space(space)
    if not isinstance(flat, spaces.Box):
        raise TaskError(f"observation_space: {space} cannot be flattened to numbers; allowed: Box, Discrete, "
                        f"MultiBinary, MultiDiscrete and Dict/Tuple of those")
    lo = np.asarray(flat.low, dtype=np.float64).reshape(-1)
    hi = np.asarray(flat.high, dtype=np.float64).reshape(-1)
    integer = _integer_entries(space)
    if integer.size != lo.size:           # a space kind flatten_space handles but this walk does not
        integer = np.zeros(lo.size, dtype=bool)
    onehot, low, count, scaled, center, scale, how = [], [], [], [], [], [], []
    mean = samples.mean(0) if len(samples) else np.zeros_like(lo)
    std = samples.std(0) if len(samples) else np.ones_like(lo)
    for i in range(lo.size):
        finite = math.isfinite(lo[i]) and math.isfinite(hi[i])
        if finite and integer[i] and 2 <= hi[i] - lo[i] + 1 <= MAX_ONE_HOT:
            onehot.append(i), low.append(int(lo[i])), count.append(int(hi[i] - lo[i] + 1)), how.append("one-hot")
        elif finite:
            scaled.append(i), center.append(float((lo[i] + hi[i]) / 2)), scale.append(float(max((hi[i] - lo[i]) / 2, 1e-6)))
            how.append("bounds")
        else:
            scaled.append(i), center.append(float(mean[i])), scale.append(float(max(std[i], 1e-3))), how.append("probe")
    return Encoding(lo.size, tuple(onehot), tuple(low), tuple(count), tuple(scaled), tuple(center), tuple(scale), tuple(how))


def _integer_entries(space: spaces.Space) -> np.ndarray:
    """Per entry of ``flatten_space(space)``: whether it is an integer `Box` entry (a grid coordinate, a count).
    The one-hots and bits that flattening makes of `Discrete`, `MultiDiscrete` and `MultiBinary` are not:
    they are already an encoding."""
    if isinstance(space, spaces.Box):
        return np.full(int(np.prod(space.shape)), np.issubdtype(space.dtype, np.integer))
    if isinstance(space, spaces.Dict):
        parts = [_integer_entries(s) for s in space.spaces.values()]
    elif isinstance(space, spaces.Tuple):
        parts = [_integer_entries(s) for s in space.spaces]
    else:
        parts = [np.zeros(spaces.flatdim(space), dtype=bool)]
    return np.concatenate(parts) if parts else np.zeros(0, dtype=bool)


# ------------------------------------------------------------------------------------------------
# The probe
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Probe:
    """What seeded random-policy episodes of an environment showed."""

    observations: np.ndarray      # [N, n_obs] flattened observations seen
    returns: np.ndarray           # [E, d] discounted episode returns (all objectives of the env)
    reward_low: np.ndarray        # [d] smallest one-step reward seen
    reward_high: np.ndarray       # [d]
    stochastic: bool
    why_stochastic: str


def probe(env_id: str, env_kwargs: Mapping, gamma: Sequence[float], horizon: int, *, seed: int = 0,
          episodes: int = PROBE_EPISODES, max_steps: int = PROBE_STEPS) -> Probe:
    """Random-policy episodes (seeded), and a stochasticity check: the same action sequence replayed from
    resets of two different seeds must give the same trajectory in a deterministic environment."""
    env = _make(env_id, env_kwargs, horizon)
    d = int(np.asarray(env.unwrapped.reward_space.shape)[0])
    g = np.ones(d) * np.asarray(gamma, dtype=np.float64)[:d] if len(gamma) == d else np.full(d, float(gamma[0]))
    rng = np.random.default_rng(seed)
    n_actions = int(env.action_space.n)
    obs_seen, returns, steps = [], [], 0
    r_lo, r_hi = np.full(d, np.inf), np.full(d, -np.inf)
    stochastic, why = False, ""
    replay = _make(env_id, env_kwargs, horizon)
    for ep in range(episodes):
        if steps >= max_steps:
            break
        obs, _ = env.reset(seed=seed + ep)
        twin, _ = replay.reset(seed=seed + ep + 1_000_003)
        check = not stochastic and ep < 16
        if check and not np.array_equal(obs, twin):
            stochastic, why, check = True, "the start state depends on the reset's seed", False
        obs_seen.append(obs)
        acc, t, done = np.zeros(d), 0, False
        while not done:
            a = int(rng.integers(n_actions))
            obs, r, term, trunc, _ = env.step(a)
            r = np.asarray(r, dtype=np.float64).reshape(-1)
            if check:
                obs2, r2, term2, trunc2, _ = replay.step(a)
                if not (np.array_equal(obs, obs2) and np.allclose(r, np.asarray(r2, dtype=np.float64).reshape(-1))
                        and term == term2):
                    stochastic, why, check = True, f"the same actions from the same start gave different outcomes (step {t})", False
            obs_seen.append(obs)
            r_lo, r_hi = np.minimum(r_lo, r), np.maximum(r_hi, r)
            acc += g ** t * r
            t += 1
            steps += 1
            done = term or trunc
        returns.append(acc)
    env.close()
    replay.close()
    flat = np.stack([np.asarray(o, dtype=np.float64).reshape(-1) for o in obs_seen])
    return Probe(flat, np.stack(returns), r_lo, r_hi, stochastic, why)


def _make(env_id: str, env_kwargs: Mapping, horizon: int, render_mode: str | None = None) -> gym.Env:
    try:
        env = quiet_make(env_id, render_mode=render_mode, max_episode_steps=horizon, **dict(env_kwargs))
    except gym.error.Error as e:
        raise TaskError(f"env: {env_id} cannot be made: {e}") from None
    except TypeError as e:
        raise TaskError(f"env-kwargs: {env_id} does not take them: {e}") from None
    except ImportError as e:
        raise TaskError(f"env: {env_id} needs a package that is not installed: {e}") from None
    if not isinstance(spaces.flatten_space(env.observation_space), spaces.Box):
        raise TaskError(f"observation_space: {env.observation_space} of {env_id} cannot be flattened to numbers")
    return FlattenObservation(env) if not _flat_box(env.observation_space) else env


def _flat_box(space: spaces.Space) -> bool:
    return isinstance(space, spaces.Box) and len(space.shape) == 1


# ------------------------------------------------------------------------------------------------
# Supports
# ------------------------------------------------------------------------------------------------


def derive_support(reward_low: np.ndarray, reward_high: np.ndarray, gamma: Sequence[float], horizon: int,
                   probe_returns: np.ndarray | None = None, probe_low: np.ndarray | None = None,
                   probe_high: np.ndarray | None = None, n_atoms: int | None = None,
                   names: Sequence[str] | None = None) -> dict:
    """Bounds of the categorical grid, one per objective, and the reason for each.

    ``B`` = every return the reward space allows within the horizon (per objective: the sum over at most
    ``horizon`` steps of ``gamma^t r_t``, each ``r_t`` in [low, high]; an episode has at least one step).
    When ``B`` is finite and at most twice as wide as the probe's range, ``B`` is the support: no return
    can fall outside it. Otherwise (an unbounded reward space, or a bound far looser than anything seen,
    e.g. a treasure paid once but bounded as if paid every step), the support is the probe's returns and
    one-step rewards, widened by a quarter of their span on each side, and clipped to ``B``.

    Returns ``{"v_min", "v_max", "n_atoms", "how": [one sentence per objective]}``.
    """
    lo_r, hi_r = np.asarray(reward_low, dtype=np.float64), np.asarray(reward_high, dtype=np.float64)
    d = lo_r.size
    g = np.broadcast_to(np.asarray(gamma, dtype=np.float64), (d,))
    names = list(names) if names is not None else [f"r{j}" for j in range(d)]
    n = n_atoms or DEFAULT_ATOMS.get(d, 5)
    v_min, v_max, how = [], [], []
    for j in range(d):
        s = float(horizon) if g[j] == 1.0 else float((1 - g[j] ** horizon) / (1 - g[j]))
        b_lo = min(lo_r[j], lo_r[j] * s) if math.isfinite(lo_r[j]) else -math.inf
        b_hi = max(hi_r[j], hi_r[j] * s) if math.isfinite(hi_r[j]) else math.inf
        seen = []
        if probe_returns is not None and len(probe_returns):
            seen += [float(probe_returns[:, j].min()), float(probe_returns[:, j].max())]
        for one in (probe_low, probe_high):
            if one is not None and math.isfinite(float(one[j])):
                seen.append(float(one[j]))
        for one in (lo_r[j], hi_r[j]):
            if math.isfinite(one):
                seen.append(float(one))
        if not seen:
            raise TaskError(f"support: {names[j]} has no finite reward bound and nothing was seen; give --v-min/--v-max")
        p_lo, p_hi = min(seen), max(seen)
        span = max(p_hi - p_lo, 1e-6 if p_hi == p_lo == 0 else abs(p_hi) * 0.1 + 1e-6)
        w_lo, w_hi = max(p_lo - span / 4, b_lo), min(p_hi + span / 4, b_hi)
        if math.isfinite(b_lo) and math.isfinite(b_hi) and (b_hi - b_lo) <= 2 * (w_hi - w_lo) + 1e-9:
            lo, hi = b_lo, b_hi
            how.append(f"{names[j]}: [{lo:.4g}, {hi:.4g}], every return the reward space allows in {horizon} steps")
        else:
            lo, hi = w_lo, w_hi
            bound = f"[{b_lo:.4g}, {b_hi:.4g}]"
            how.append(f"{names[j]}: [{lo:.4g}, {hi:.4g}], the probe's returns [{p_lo:.4g}, {p_hi:.4g}] widened by a "
                       f"quarter of their span (the reward space allows {bound}; pass --v-min/--v-max to change it)")
        if hi <= lo:
            hi = lo + 1.0
        v_min.append(float(lo)), v_max.append(float(hi))
    return {"v_min": v_min, "v_max": v_max, "n_atoms": [int(n)] * d, "how": how}


# ------------------------------------------------------------------------------------------------
# The task
# ------------------------------------------------------------------------------------------------


def _label(task: GymTask, state: State) -> str:
    return "obs (" + ", ".join(f"{x:.3g}" for x in state) + ")"


def _no_layout(task: GymTask, graph: ModelGraph) -> dict:
    raise NoExactModel(f"layout: {task.name} has no exact model, so no drawn layout; its states are the visited ones")


def _state_form(task: GymTask) -> str:
    return f"a flattened observation of {task.encoding.n_obs} numbers"


@dataclass(frozen=True)
class GymTask(Task):
    """A discrete-action MO-Gymnasium environment without an exact model (see the module's docstring).
    Build with ``make_task(gym_id_or_env, env_kwargs=..., stochastic=...)``."""

    env_kwargs_json: str = "{}"
    encoding_json: str = "{}"
    support_json: str = "{}"
    stochastic: bool = False
    why_stochastic: str = ""

    @property
    def env_kwargs(self) -> dict:
        return json.loads(self.env_kwargs_json)

    @property
    def encoding(self) -> Encoding:
        enc = self._cache.get("encoding")
        if enc is None:
            enc = self._cache["encoding"] = Encoding.from_json(json.loads(self.encoding_json))
        return enc

    @property
    def has_exact_model(self) -> bool:
        return False

    @property
    def environment(self) -> Environment:
        env = self._cache.get("environment")
        if env is None:
            env = self._cache["environment"] = Environment(
                name=self.name, model=None, deterministic=not self.stochastic, has_action_mask=False, config={},
                label=_label, layout=_no_layout, state_form=_state_form)
        return env

    @property
    def deterministic(self) -> bool:
        return not self.stochastic

    @property
    def has_action_mask(self) -> bool:
        return False

    @property
    def support_note(self) -> list[str]:
        """Why the default support is what it is, one sentence per objective."""
        return list(json.loads(self.support_json).get("how", []))

    def _new_env(self, render_mode: str | None) -> gym.Env:
        """What `Task.make_env` wraps: the env truncated at `horizon`, its observations flattened."""
        return _make(self.name, self.env_kwargs, self.horizon, render_mode)

    def _model_env(self) -> gym.Env:
        with self._lock:
            env = self._cache.get("env")
            if env is None:
                env = self._cache["env"] = _make(self.name, self.env_kwargs, self.horizon)
            return env

    def encode_batch(self, obs: np.ndarray) -> np.ndarray:
        """[B, n_obs] flattened observations -> float32 [B, n_features] (:class:`Encoding`)."""
        obs = np.asarray(obs)
        return self.encoding(obs.reshape(obs.shape[0], -1))

    def legal_actions(self, obs: np.ndarray) -> np.ndarray:
        return np.ones((np.asarray(obs).shape[0], self.n_actions), dtype=bool)

    def reward_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        space = self._model_env().unwrapped.reward_space
        idx = list(self.objectives)
        return np.asarray(space.low, np.float32)[idx], np.asarray(space.high, np.float32)[idx]

    def default_support(self) -> dict:
        s = json.loads(self.support_json)
        return {"v_min": list(s["v_min"]), "v_max": list(s["v_max"]), "n_atoms": list(s["n_atoms"])}

    def to_json(self) -> dict:
        """The recipe, with what the probe derived (so that loading does not probe again)."""
        return {"name": self.name, "env_kwargs": self.env_kwargs, "objectives": list(self.objectives),
                "gamma": list(self.gamma), "horizon": self.horizon,
                "derived": {"encoding": json.loads(self.encoding_json), "support": json.loads(self.support_json),
                            "stochastic": self.stochastic, "why_stochastic": self.why_stochastic,
                            "objective_names": list(self.objective_names), "action_names": list(self.action_names)}}

    # ---- no exact model ---------------------------------------------------------------------------

    def _none(self, what: str):
        raise NoExactModel(f"{what}: {self.name} has no exact model in mocdqn (only {', '.join(_exact_names())} have one); "
                           f"evaluate it by Monte-Carlo episodes")

    def transitions(self, state: State, action: int) -> list[Transition]:
        self._none("transitions")

    def states(self) -> list[State]:
        self._none("states")

    def graph(self) -> ModelGraph:
        self._none("graph")

    def initial_state(self) -> State:
        """The flattened observation of ``reset(seed=0)`` (a stochastic start has others)."""
        with self._lock:
            if "initial" not in self._cache:
                obs, _ = self._model_env().reset(seed=0)
                self._cache["initial"] = self.state_of(obs)
            return self._cache["initial"]

    def state_of(self, obs: Any) -> State:
        return tuple(float(x) for x in np.asarray(obs, dtype=np.float64).reshape(-1))

    def observation(self, state: State) -> np.ndarray:
        return np.asarray(state, dtype=np.float32).reshape(-1)

    def label(self, state: State) -> str:
        return _label(self, tuple(state))

    @property
    def state_form(self) -> str:
        return _state_form(self)


def _exact_names() -> list[str]:
    return list(environment_names())


def make_gym_task(env_id: str, *, env_kwargs: Mapping | None = None, objectives: Any = None, gamma: Any = None,
                  horizon: int | None = None, stochastic: bool | None = None, derived: Mapping | None = None,
                  n_atoms: int | None = None) -> GymTask:
    """The `GymTask` of a registered Gymnasium id (`make_task` calls this for ids it has no exact model of)."""
    if env_id not in gym.registry:
        raise TaskError(f"env: {env_id!r} is not a registered Gymnasium id")
    kwargs = dict(env_kwargs or {})
    try:
        kwargs_json = json.dumps(kwargs, sort_keys=True)
    except TypeError:
        raise TaskError(f"env-kwargs: must be JSON values (numbers, strings, lists, objects), got {kwargs!r}") from None
    spec = gym.spec(env_id)
    default_horizon = int(spec.max_episode_steps or DEFAULT_HORIZON)
    horizon_ = _parse_horizon(horizon, default_horizon)
    env = _make(env_id, kwargs, horizon_)
    if not isinstance(env.action_space, spaces.Discrete):
        raise TaskError(f"env: {env_id} has actions {env.action_space}; mocdqn needs a Discrete action space")
    reward_space = getattr(env.unwrapped, "reward_space", None)
    if not isinstance(reward_space, spaces.Box) or len(reward_space.shape) != 1:
        raise TaskError(f"env: {env_id} has no vector reward_space (a multi-objective MO-Gymnasium environment has one)")
    d_full = int(reward_space.shape[0])
    known = KNOWN_NAMES.get(env_id)
    obj_names = known[0] if known and len(known[0]) == d_full else tuple(f"r{j}" for j in range(d_full))
    n_actions = int(env.action_space.n)
    act_names = known[1] if known and len(known[1]) == n_actions else tuple(f"a{i}" for i in range(n_actions))

    class _Adapter:          # what _parse_objectives reads
        reward_dim = d_full
        default_objectives = tuple(range(d_full))
        any_objectives = True
    kept = _parse_objectives(env_id, _Adapter, objectives)
    gammas = _parse_gamma(gamma, DEFAULT_GAMMA, len(kept))
    if derived is not None:
        enc = derived["encoding"]
        support = derived["support"]
        is_stochastic = bool(derived["stochastic"]) if stochastic is None else bool(stochastic)
        why = str(derived.get("why_stochastic", ""))
    else:
        full_gamma = np.ones(d_full)
        full_gamma[list(kept)] = gammas
        seen = probe(env_id, kwargs, full_gamma.tolist(), horizon_)
        enc = make_encoding(env.observation_space if not isinstance(env, FlattenObservation) else env.env.observation_space,
                            seen.observations).to_json()
        idx = list(kept)
        support = derive_support(np.asarray(reward_space.low)[idx], np.asarray(reward_space.high)[idx], gammas, horizon_,
                                 seen.returns[:, idx], seen.reward_low[idx], seen.reward_high[idx], n_atoms,
                                 [obj_names[i] for i in idx])
        if stochastic is None:
            is_stochastic, why = seen.stochastic, seen.why_stochastic
        else:
            is_stochastic, why = bool(stochastic), "declared"
    env.close()
    encoding = Encoding.from_json(enc)
    return GymTask(name=env_id, map=None, objectives=kept, objective_names=tuple(obj_names[i] for i in kept),
                   gamma=gammas, horizon=horizon_, n_actions=n_actions, action_names=act_names,
                   n_features=encoding.n_features, env_kwargs_json=kwargs_json,
                   encoding_json=json.dumps(encoding.to_json(), sort_keys=True),
                   support_json=json.dumps(support, sort_keys=True), stochastic=is_stochastic, why_stochastic=why)


#: What the modules of `KNOWN_NAMES`' environments import beyond MO-Gymnasium's own requirements.
NEEDS = {"minecart-v0": ("scipy",), "minecart-deterministic-v0": ("scipy",)}


def _offered() -> tuple[str, ...]:
    """The environments of `KNOWN_NAMES` that are registered and whose packages are installed, found without
    importing or making any: what the training form offers (any other id trains through the CLI and the API)."""
    return tuple(env_id for env_id in KNOWN_NAMES if env_id in gym.registry
                 and all(importlib.util.find_spec(m) is not None for m in NEEDS.get(env_id, ())))


def gym_environments() -> list[dict]:
    """What the dashboard's training form offers of the environments without an exact model (the fields of
    `Environment.to_json`; ``deterministic`` null: the probe decides when the task is made)."""
    rows = []
    for env_id in _offered():
        spec = gym.spec(env_id)
        objectives, actions = KNOWN_NAMES[env_id]
        rows.append({"name": env_id, "aliases": [], "objective_names": list(objectives),
                     "default_objectives": list(range(len(objectives))), "any_objectives": True,
                     "action_names": list(actions), "default_gamma": DEFAULT_GAMMA,
                     "default_horizon": int(spec.max_episode_steps or DEFAULT_HORIZON), "deterministic": None,
                     "maps": [], "default_map": None, "default_utility": "weighted", "exact_model": False})
    return rows


_task._GENERIC["make"] = make_gym_task       # make_task's way to the tasks without an exact model

__all__ = ["DEFAULT_ATOMS", "GENERIC_CONFIG", "NEEDS", "Encoding", "GymTask", "NoExactModel", "Probe", "derive_support",
           "gym_environments", "make_encoding", "make_gym_task", "probe"]
