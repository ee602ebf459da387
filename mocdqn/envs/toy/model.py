"""The toy MO-MDP for the learner and the oracle: one-hot state index, its static model, its grid."""
from __future__ import annotations

import numpy as np

from .env import ACTION_MASKS, ToyMOMDP

ENV_ID = "mocdqn/toy-momdp-v0"


class ToyModel:
    env_kwargs: dict = {}
    reward_dim = 2
    objective_names = ("r0", "r1")
    action_names = ("a0", "a1")
    default_objectives = (0, 1)
    default_gamma = 1.0
    default_horizon = 2
    any_objectives = False

    def env_id(self, map):
        return ENV_ID

    def n_features(self, map):
        return 6

    def node_index(self, obs, map):
        return obs.reshape(obs.shape[0], -1)[:, 0].astype(np.int64)

    def legal(self, obs, map):
        return ACTION_MASKS[self.node_index(obs, map)].astype(bool)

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
