"""Deep-Sea-Treasure for the learner and the oracle: one-hot cell, the real env stepped, the grid sized per map."""
from __future__ import annotations

import math

import numpy as np

from ..task import step_real_env
from .maps import MAPS


class DeepSeaTreasureModel:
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
        return MAPS[map].env_id

    def n_features(self, map):
        n_rows, n_cols = MAPS[map].shape
        return n_rows * n_cols

    def legal(self, obs, map):
        return None  # every action is legal everywhere

    def node_index(self, obs, map):
        obs = obs.reshape(obs.shape[0], 2).astype(np.int64)
        return obs[:, 0] * MAPS[map].shape[1] + obs[:, 1]

    def state_of(self, obs):
        return tuple(int(x) for x in np.asarray(obs).reshape(-1))

    def observation(self, state):
        return np.array(state, dtype=np.int32)

    def transitions(self, env, state, action):
        n_rows, n_cols = env.sea_map.shape
        if not (0 <= state[0] < n_rows and 0 <= state[1] < n_cols):
            raise ValueError(f"state: {state} is outside the {n_rows}x{n_cols} map")
        return step_real_env(env, state, action)

    def support(self, map, objectives):
        treasure_max = float(math.ceil(np.max(MAPS[map].array)))
        # Unit spacing while it is cheap (default map: 25 atoms over [0, 24]); 51 atoms beyond that
        # (mocac: [0, 100]; concave and mirrored: [0, 124]).
        n_treasure = int(treasure_max) + 1 if treasure_max <= 50 else 51
        return {"v_min": [0.0, -50.0], "v_max": [treasure_max, 0.0], "n_atoms": [n_treasure, 51]}
