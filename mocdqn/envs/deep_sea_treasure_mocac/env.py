"""Deep-Sea-Treasure on the MOCAC paper's 12x11 map, with MO-Gymnasium's dynamics."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.spaces import Box
from gymnasium.utils import EzPickle
from mo_gymnasium.envs.deep_sea_treasure.deep_sea_treasure import DEFAULT_MAP, DeepSeaTreasure

from ..deep_sea_treasure.maps import ROCK

# (row, col) -> treasure value of the map used by MOCAC (Reymond et al.), reference [15] of the paper.
MOCAC_TREASURES: dict[tuple[int, int], float] = {
    (2, 0): 18.0,
    (2, 1): 26.0,
    (2, 2): 31.0,
    (4, 3): 44.0,
    (4, 4): 48.2,
    (5, 5): 56.0,
    (8, 6): 72.0,
    (8, 7): 76.3,
    (10, 8): 90.0,
    (11, 9): 100.0,
}
MOCAC_SHAPE = (12, 11)  # rows, columns; column 10 is open water all the way down


def _mocac_map() -> np.ndarray:
    sea = np.zeros(MOCAC_SHAPE)
    for (row, col), value in MOCAC_TREASURES.items():
        sea[row, col] = value
        sea[row + 1 :, col] = ROCK
    return sea


MOCAC_MAP = _mocac_map()
# Every treasure lies at Manhattan distance row + col from (0, 0) along row 0 then down its column.
MOCAC_FRONT = [np.array([v, -(r + c)]) for (r, c), v in sorted(MOCAC_TREASURES.items(), key=lambda kv: kv[1])]

class DeepSeaTreasureMOCAC(DeepSeaTreasure):
    """
    ## Description
    Deep-Sea-Treasure on the 12x11 map of MOCAC (Reymond et al., "Actor-critic multi-objective
    reinforcement learning for non-linear utility functions"), with MO-Gymnasium's dynamics. Ten
    treasures worth 18 to 100 lie along a staircase sea floor; every cell below a treasure is rock,
    and the right-most column is open water down to the bottom.

    ## Observation Space
    `Box(0, [11, 10], (2,), int32)`: the submarine's [row, column]. With `float_state=True`, the same
    scaled to [0, 1] per axis.

    ## Action Space
    `Discrete(4)`: 0 up, 1 down, 2 left, 3 right. Moving off the grid or into rock leaves the
    submarine in place.

    ## Reward Space
    2-dimensional, in MO-Gymnasium's order: [treasure value (0 until a treasure is reached), -1 per step].

    ## Starting State
    (0, 0).

    ## Episode Termination
    On reaching a treasure. Registered with `max_episode_steps=100` like MO-Gymnasium's maps.

    ## Arguments
    - render_mode: as MO-Gymnasium's `DeepSeaTreasure` (`"human"`, `"rgb_array"`).
    - float_state: if True, observations are scaled to [0, 1].

    ## Credits
    Map from the MOCAC paper (reference [15] of MO-CDQN); dynamics, rendering and assets from
    MO-Gymnasium's `DeepSeaTreasure`, which this class reuses, overriding only what hard-codes its maps.
    """

    def __init__(self, render_mode: str | None = None, float_state: bool = False):
        # The parent accepts only its own three maps; build it on one, then swap in ours and redo
        # the attributes that depend on the map's shape and values.
        super().__init__(render_mode=render_mode, dst_map=DEFAULT_MAP, float_state=float_state)
        EzPickle.__init__(self, render_mode, float_state)
        self.sea_map = MOCAC_MAP.copy()
        self.map_name = "mocac"
        self._pareto_front = MOCAC_FRONT
        n_rows, n_cols = self.sea_map.shape
        if float_state:
            self.observation_space = Box(low=0.0, high=1.0, shape=(2,), dtype=np.float32)
        else:
            self.observation_space = Box(low=0, high=np.array([n_rows - 1, n_cols - 1]), shape=(2,), dtype=np.int32)
        self.reward_space = Box(
            low=np.array([0, -1], dtype=np.float32),
            high=np.array([np.max(self.sea_map), -1], dtype=np.float32),
            dtype=np.float32,
        )
        # Window geometry, as the parent computes it from the map's shape.
        ratio = n_cols / n_rows
        padding = 10
        self.pix_inside = (min(64 * n_cols, 512) * ratio, min(64 * n_rows, 512))
        self.window_size = (self.pix_inside[0] + 2 * padding, self.pix_inside[1])
        self.pix_square_size = (self.pix_inside[0] // n_cols + 1, self.pix_inside[1] // n_rows + 1)

    def _is_valid_state(self, state) -> bool:
        n_rows, n_cols = self.sea_map.shape
        return 0 <= state[0] < n_rows and 0 <= state[1] < n_cols and self._get_map_value(state) != ROCK

    def _get_state(self):
        if self.float_state:
            return (self.current_state / (np.array(self.sea_map.shape) - 1)).astype(np.float32)
        return self.current_state.copy()

    def reset(self, seed=None, **kwargs):
        gym.Env.reset(self, seed=seed)
        self.current_state = np.array([0, 0], dtype=np.int32)
        self.step_count = 0.0
        if self.render_mode == "human":
            self.render()
        return self._get_state(), {}
