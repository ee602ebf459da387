"""An exact model of MO-Gymnasium's ``resource-gathering-v0`` for mocdqn's ESR oracle (benchmarks only).

    python benchmarks/resource_gathering_model.py [--gamma 0.9] [--horizon 100] [--utility SPEC ...]

prints, for each utility, the exact ESR optimum, its optimal trajectory, the best ESR any linear
scalarisation's optimal policy reaches under that utility, and the oracle's run time.

The environment (Barrett & Narayanan 2008, ``mo_gymnasium/envs/resource_gathering``) is a 5x5 grid::

        col 0   1    2    3    4
    row 0  .    .   R1   E2    .        R1 gold, R2 gem, E1/E2 enemies, H home (the start)
    row 1  .    .   E1    .   R2
    row 2  .    .    .    .    .
    row 3  .    .    .    .    .
    row 4  .    .    H    .    .

The observation (and the model's state) is ``(row, col, has_gold, has_gem)``, int32; actions
0 up, 1 down, 2 left, 3 right; a move off the grid leaves the agent where it is. After the move the
cell the agent stands on acts: R1 sets has_gold, R2 has_gem (no reward, the episode goes on); on E1
or E2 the enemy attacks with probability 0.1 (``np_random.random() < 0.1``): reward (-1, 0, 0) and
the episode terminates, otherwise nothing happens (bumping a wall on an enemy cell is attacked again);
on H the episode terminates with reward (0, has_gold, has_gem). Rewards: (enemy, gold, gem). The
registered time limit is 100 steps (``max_episode_steps``); here it is the ``horizon``, never a
terminal flag, and rewards are per step, undiscounted: the oracle discounts (``gamma``).

Every reward comes on the step that ends the episode, so the accrued return is 0 at every decision
and the oracle's tree has at most (states x horizon) nodes: horizon 100 solves in a fraction of a
second. The return of an episode ending on step k is gamma^(k-1) times one of (0,0,0), (-1,0,0),
(0,1,0), (0,0,1), (0,1,1).

Why gamma = 0.9 by default: undiscounted, the 18-step route that collects both resources without
passing an enemy returns (0, 1, 1) with certainty, and every utility that is increasing in each
objective takes it: risk never matters. Discounting makes the risky shortcuts faster (12 or 14
steps through the enemies) and so a real trade-off; at gamma <= ~0.905 the safe route's expected
return (0, g^17, g^17) lies strictly below the segment between the safe gold-only and gem-only
routes ((0, g^11, 0), (0, 0, g^9): g^6 + g^8 < 1), so no linear scalarisation ever picks it, while
a utility that wants both resources and fears a hit (``expr:min(r1, r2) + c*r0; c=2``) does.
"""
from __future__ import annotations

import argparse
import json
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

ENV_ID = "resource-gathering-v0"
#: MO-Gymnasium's map (``ResourceGathering.map``), row by row.
MAP: tuple[tuple[str, ...], ...] = (
    (" ", " ", "R1", "E2", " "),
    (" ", " ", "E1", " ", "R2"),
    (" ", " ", " ", " ", " "),
    (" ", " ", " ", " ", " "),
    (" ", " ", "H", " ", " "),
)
SIZE = 5
HOME = (4, 2)                       # ``initial_pos``
MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))  # ``dir``: up, down, left, right
ACTION_NAMES = ("up", "down", "left", "right")
OBJECTIVE_NAMES = ("enemy", "gold", "gem")
ENEMY_ATTACK_PROB = 0.1             # ``self.np_random.random() < 0.1`` in ``step``
REGISTERED_HORIZON = 100            # ``max_episode_steps`` of the registration
DEFAULT_GAMMA = 0.9                 # see the module docstring

State = tuple[int, int, int, int]
Outcome = tuple[float, State, np.ndarray, bool]

_ZERO = (0.0, 0.0, 0.0)
_HIT = (-1.0, 0.0, 0.0)


class ResourceGatheringModel:
    """resource-gathering-v0 as an exact model: the duck-typed task `mocdqn.exact.oracle.Oracle` solves.

    Args:
        gamma: discount, one float for all three objectives or one per objective, each in (0, 1].
        horizon: the time limit in steps (MO-Gymnasium registers 100); an episode is cut after
            ``horizon`` steps, the reward of the last step included.
    """

    name = "resource-gathering-model"
    env_id = ENV_ID
    n_actions = 4
    action_names = ACTION_NAMES
    objectives = (0, 1, 2)
    objective_names = OBJECTIVE_NAMES
    n_objectives = 3
    attack_prob = ENEMY_ATTACK_PROB

    def __init__(self, gamma: float | Sequence[float] = DEFAULT_GAMMA, horizon: int = REGISTERED_HORIZON):
        gammas = (gamma,) * 3 if np.ndim(gamma) == 0 else tuple(gamma)
        if len(gammas) != 3:
            raise ValueError(f"gamma: one value or three (one per objective), got {len(gammas)}")
        gammas = tuple(float(g) for g in gammas)
        if not all(0.0 < g <= 1.0 for g in gammas):
            raise ValueError(f"gamma: each must be in (0, 1], got {gammas}")
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise ValueError(f"horizon: must be a positive integer, got {horizon!r}")
        self.gamma: tuple[float, ...] = gammas
        self.horizon = int(horizon)
        self._transitions: dict[tuple[State, int], tuple[Outcome, ...]] = {}

    # ---- what the oracle reads ------------------------------------------------------------------

    def initial_state(self) -> State:
        """The reset observation as a tuple: home, nothing collected."""
        return (HOME[0], HOME[1], 0, 0)

    def transitions(self, state: Any, action: int) -> list[Outcome]:
        """``[(probability, next_state, reward float32 [3], terminated), ...]`` of one step of the real env
        from ``state``: identical outcomes merged, probabilities summing to 1. The time limit is not in
        it (see ``horizon``)."""
        state = self.state_of(state)
        action = int(action)
        if not 0 <= action < self.n_actions:
            raise ValueError(f"action: must be in 0..{self.n_actions - 1}, got {action}")
        key = (state, action)
        found = self._transitions.get(key)
        if found is None:
            found = self._transitions[key] = _step(state, action)
        return list(found)

    def to_json(self) -> dict:
        """The recipe, and the oracle's memo key: ``ResourceGatheringModel(**{k: recipe[k] for k in
        ("gamma", "horizon")})`` is the same model."""
        return {"name": self.name, "env_id": self.env_id, "gamma": list(self.gamma), "horizon": self.horizon,
                "objectives": list(self.objectives), "attack_prob": self.attack_prob}

    # ---- conveniences -----------------------------------------------------------------------------

    def state_of(self, obs: Any) -> State:
        """An observation (or any sequence of 4 ints) as the model's state tuple, checked."""
        values = np.asarray(obs).reshape(-1)
        if values.size != 4:
            raise ValueError(f"state: needs 4 values (row, col, has_gold, has_gem), got {values.size}")
        state = tuple(int(x) for x in values)
        if np.any(values != np.asarray(state)):
            raise ValueError(f"state: must be integers, got {values.tolist()}")
        row, col, gold, gem = state
        if not (0 <= row < SIZE and 0 <= col < SIZE and gold in (0, 1) and gem in (0, 1)):
            raise ValueError(f"state: (row, col) must be in the 5x5 grid and the flags 0 or 1, got {state}")
        return state  # type: ignore[return-value]

    def observation(self, state: Any) -> np.ndarray:
        """The observation the env emits in ``state`` (int32 [4])."""
        return np.array(self.state_of(state), dtype=np.int32)

    def states(self, decisions_only: bool = False) -> list[State]:
        """Every state reachable from the start within the horizon, breadth first (each at its first
        depth); ``decisions_only``: only those where a decision is taken (reached by a step that does not
        end the episode, or the start), i.e. the states the oracle asks `transitions` of."""
        start = self.initial_state()
        order, seen = [start], {start}
        expanded, depth, queue = [start], {start: 0}, deque([start])
        while queue:
            s = queue.popleft()
            for a in range(self.n_actions):
                for _, s2, _, ended in self.transitions(s, a):
                    if s2 not in seen:
                        seen.add(s2)
                        order.append(s2)
                    if not ended and s2 not in depth and depth[s] + 1 < self.horizon:
                        depth[s2] = depth[s] + 1
                        expanded.append(s2)
                        queue.append(s2)
        return expanded if decisions_only else order

    def make_env(self, **kwargs):
        """The real env, truncated at ``horizon`` steps."""
        import mo_gymnasium

        return mo_gymnasium.make(self.env_id, max_episode_steps=self.horizon, **kwargs)

    @staticmethod
    def set_env_state(env, state: Sequence[int]) -> None:
        """Put the real env (wrapped or not) in ``state``: its position and its two flags."""
        inner = env.unwrapped
        inner.current_pos = np.array(state[:2], dtype=np.int32)
        inner.has_gold = int(state[2])
        inner.has_gem = int(state[3])

    def __eq__(self, other) -> bool:
        return isinstance(other, ResourceGatheringModel) and self.to_json() == other.to_json()

    def __hash__(self) -> int:
        return hash(json.dumps(self.to_json(), sort_keys=True))

    def __repr__(self) -> str:
        return f"ResourceGatheringModel(gamma={self.gamma}, horizon={self.horizon})"


def _step(state: State, action: int) -> tuple[Outcome, ...]:
    """``ResourceGathering.step`` in closed form."""
    row, col, gold, gem = state
    dr, dc = MOVES[action]
    if 0 <= row + dr < SIZE and 0 <= col + dc < SIZE:
        row, col = row + dr, col + dc
    cell = MAP[row][col]
    if cell == "R1":
        gold = 1
    elif cell == "R2":
        gem = 1
    nxt = (row, col, gold, gem)
    if cell in ("E1", "E2"):
        raw = [(1.0 - ENEMY_ATTACK_PROB, nxt, _ZERO, False), (ENEMY_ATTACK_PROB, nxt, _HIT, True)]
    elif cell == "H":
        raw = [(1.0, nxt, (0.0, float(gold), float(gem)), True)]
    else:
        raw = [(1.0, nxt, _ZERO, False)]
    merged: dict[tuple, float] = {}
    for p, s2, r, ended in raw:
        merged[(s2, r, ended)] = merged.get((s2, r, ended), 0.0) + p
    out = []
    for (s2, r, ended), p in merged.items():
        reward = np.array(r, dtype=np.float32)
        reward.flags.writeable = False  # cached and shared
        out.append((float(p), s2, reward, bool(ended)))
    return tuple(out)


# ---- the oracle on this model -----------------------------------------------------------------------


def _utility(spec):
    from mocdqn.utilities import utility

    return utility(spec, n_objectives=3)


def solve(utility_spec, gamma: float = DEFAULT_GAMMA, horizon: int = REGISTERED_HORIZON):
    """The exact ESR optimum (`mocdqn.exact.oracle.Optimum`: value, first action, an optimal trajectory
    following the most probable outcome, the worst ESR) from the start."""
    from mocdqn.exact.oracle import exact_optimum

    return exact_optimum(ResourceGatheringModel(gamma, horizon), _utility(utility_spec))


def optimum(utility_spec, gamma: float = DEFAULT_GAMMA, horizon: int = REGISTERED_HORIZON) -> float:
    """max over policies of E[u(G)] from the start of resource-gathering-v0, exactly."""
    return solve(utility_spec, gamma, horizon).value


Decide = Callable[[State, np.ndarray, int], int]


def oracle_policy(utility_spec, gamma: float = DEFAULT_GAMMA, horizon: int = REGISTERED_HORIZON) -> Decide:
    """The oracle's optimal policy for a utility, ``decide(state, accrued, t) -> action`` (ties: lowest action)."""
    from mocdqn.exact.oracle import Oracle

    oracle = Oracle(ResourceGatheringModel(gamma, horizon), _utility(utility_spec))
    return lambda state, accrued, t: oracle.optimal_action(state, accrued, t)


def policy_esr(utility_spec, decide: Decide, gamma: float = DEFAULT_GAMMA, horizon: int = REGISTERED_HORIZON) -> float:
    """E[u(G)] of the policy ``decide`` from the start, exactly (every outcome of the model)."""
    from mocdqn.exact.walks import policy_value

    model = ResourceGatheringModel(gamma, horizon)
    value = policy_value(model, decide, _utility(utility_spec), model.initial_state())
    if value is None:
        raise RuntimeError("policy_esr: the policy's outcome tree is too large")
    return value


def route(decide: Decide, gamma: float = DEFAULT_GAMMA, horizon: int = REGISTERED_HORIZON) -> list[tuple[int, int]]:
    """The cells a policy visits from the start when no enemy attacks (its only way of ending but a hit)."""
    model = ResourceGatheringModel(gamma, horizon)
    state, cells = model.initial_state(), []
    for t in range(horizon):
        p, state, _, ended = max(model.transitions(state, decide(state, np.zeros(3), t)), key=lambda o: o[0])
        cells.append(state[:2])
        if ended:
            break
    return cells


def weight_grid(n: int) -> list[tuple[float, float, float]]:
    """The simplex w0 + w1 + w2 = 1 in steps of 1/n, without w1 = w2 = 0 (weights that ignore both resources:
    every enemy-free policy is then optimal and which one a method returns is arbitrary)."""
    return [(i / n, j / n, (n - i - j) / n) for i in range(n + 1) for j in range(n + 1 - i) if i < n]


def best_linear_esr(utility_spec, gamma: float = DEFAULT_GAMMA, horizon: int = REGISTERED_HORIZON,
                    n: int = 20) -> tuple[float, tuple[float, ...], list[tuple[int, int]]]:
    """The best ESR under ``utility_spec`` of any linear scalarisation's optimal policy, over the weights of
    `weight_grid(n)`: ``(ESR, weights, route)``. A linear utility is a sum of the objectives, so its ESR
    optimum is also the SER one: this is the best that linear scalarisation (ESR or SER) can offer."""
    best: tuple[float, tuple[float, ...], list] | None = None
    seen: dict[tuple, float] = {}
    for w in weight_grid(n):
        decide = oracle_policy("weighted:w=" + ",".join(f"{x:.6g}" for x in w), gamma, horizon)
        cells = route(decide, gamma, horizon)
        key = tuple(cells)
        if key not in seen:  # a deterministic policy is its route: evaluate each once
            seen[key] = policy_esr(utility_spec, decide, gamma, horizon)
        if best is None or seen[key] > best[0] + 1e-12:
            best = (seen[key], w, cells)
    assert best is not None
    return best


def describe(opt) -> str:
    """An optimal trajectory in words: the actions, then the cells it passes."""
    actions = "".join("UDLR"[s.action] for s in opt.trajectory)
    return f"{len(opt.trajectory)} steps {actions}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gamma", type=float, default=DEFAULT_GAMMA)
    p.add_argument("--horizon", type=int, default=REGISTERED_HORIZON)
    p.add_argument("--utility", action="append", help="utility spec (repeatable)")
    p.add_argument("--grid", type=int, default=20, help="linear weights: the simplex in steps of 1/GRID")
    args = p.parse_args()
    import torch

    torch.set_num_threads(1)
    specs = args.utility or ["expr:min(r1, r2) + c*r0; c=2", "expr:min(r1, r2) + c*r0; c=1",
                             "expr:where(min(r1, r2) >= th, 1, 0) - c*where(r0 < 0, 1, 0); th=0.16, c=2"]
    print(f"resource-gathering-v0, gamma {args.gamma}, horizon {args.horizon}")
    for spec in specs:
        t0 = time.perf_counter()
        opt = solve(spec, args.gamma, args.horizon)
        seconds = time.perf_counter() - t0
        lin, w, cells = best_linear_esr(spec, args.gamma, args.horizon, args.grid)
        print(f"{spec}\n  optimum {opt.value:.6f} (worst {opt.worst:.6f}), {describe(opt)}, final return "
              f"{tuple(round(x, 4) for x in opt.final_return)}; oracle {seconds:.3f} s\n"
              f"  best linear policy: ESR {lin:.6f} at w={w}, route {len(cells)} steps through {cells}")


if __name__ == "__main__":
    main()


__all__ = ["ACTION_NAMES", "DEFAULT_GAMMA", "ENEMY_ATTACK_PROB", "ENV_ID", "HOME", "MAP", "MOVES", "OBJECTIVE_NAMES",
           "REGISTERED_HORIZON", "ResourceGatheringModel", "best_linear_esr", "describe", "optimum", "oracle_policy",
           "policy_esr", "route", "solve", "weight_grid"]
