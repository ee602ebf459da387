"""MO-Gymnasium's Fruit-Tree for the learner and the oracle: one-hot tree node, the real env stepped."""
from __future__ import annotations

import numpy as np

from ..task import step_real_env

DEPTH = 7  # the paper's (Sec. 5.1.2)


class FruitTreeModel:
    env_kwargs = {"depth": DEPTH}
    reward_dim = 6
    objective_names = ("protein", "carbs", "fats", "vitamins", "minerals", "water")
    action_names = ("left", "right")
    default_objectives = (0, 1, 2)  # the paper's single-policy setting
    default_gamma = 0.99
    default_horizon = DEPTH
    any_objectives = True

    def env_id(self, map):
        return "fruit-tree-v0"

    def n_features(self, map):
        return 2 ** (DEPTH + 1) - 1  # every node, leaves included: 255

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
        if not (0 <= row < DEPTH and 0 <= index < 2**row):
            raise ValueError(f"state: {state} is not an inner node of the depth-{DEPTH} tree")
        env.terminal = False  # the env's flag is sticky across steps
        return step_real_env(env, state, action)

    def support(self, map, objectives):
        n = len(objectives)
        return {"v_min": [0.0] * n, "v_max": [10.0] * n, "n_atoms": [11] * n}
