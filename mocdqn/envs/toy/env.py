"""The paper's toy MO-MDP (Sec. 5.1.1): one stochastic branch that separates ESR from SER."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

Outcome = tuple[float, int, np.ndarray, bool]

N_STATES = 6
TERMINAL_STATES = frozenset({3, 4, 5})

# (state, action) -> ((probability, next_state, reward, terminated), ...). Text of Sec. 5.1.1,
# not the caption of Fig. 2 (READING-NOTES item 7). In s1 and s2 the two actions are the same.
_MODEL: dict[tuple[int, int], tuple[tuple[float, int, tuple[float, float], bool], ...]] = {
    (0, 0): ((1.0, 1, (2.0, 0.0), False),),
    (0, 1): ((1.0, 2, (1.0, 1.0), False),),
    **{(1, a): ((1.0, 3, (3.0, 3.0), True),) for a in (0, 1)},
    **{(2, a): ((0.5, 4, (10.0, 0.0), True), (0.5, 5, (0.0, 10.0), True)) for a in (0, 1)},
}


#: Legal actions per state (`info["action_mask"]`): the paper gives s1 and s2 a single action.
ACTION_MASKS = np.array([[1, 1], [1, 0], [1, 0], [1, 0], [1, 0], [1, 0]], dtype=np.int8)


class ToyMOMDP(gym.Env, EzPickle):
    """
    ## Description
    The bi-objective toy MO-MDP of the MO-CDQN paper (Sec. 5.1.1). From s0 the agent either takes a safe
    path (a0: reward (2, 0) to s1, then (3, 3)) or a gamble (a1: reward (1, 1) to s2, then (10, 0) or
    (0, 10) with probability 0.5 each). The true return distributions at s0 are
    `Z(s0, a0) = delta(5, 3)` and `Z(s0, a1) = 0.5 delta(11, 1) + 0.5 delta(1, 11)`. Under the product
    utility the ESR-optimal first action is a0 (15 > 11), whereas scalarising the expected return
    (u(E[G]) = 6 * 6 = 36) prefers a1: the failure mode of NSW-Q-learning.

    ## Observation Space
    `Discrete(6)`: the index of the current state s0..s5, returned by `reset` and `step` as a Python
    `int`, as Gymnasium's toy-text envs do (morl-baselines wraps an `int` observation of a `Discrete`
    space as `[obs]`, but turns a NumPy scalar into a 0-d tensor, or `torch.Tensor(n)` into n
    uninitialised numbers, and its networks fail on the shape).

    ## Action Space
    `Discrete(2)`: a0 and a1. They differ only in s0. The paper gives s1 and s2 a single action, so
    there only a0 is legal: `info["action_mask"]` (int8 [2], Gymnasium's convention) says so after
    every reset and step. An illegal a1 is still accepted and has the same effect as a0.

    ## Reward Space
    2-dimensional, each objective in [0, 10]:
    - s0 -a0-> s1: (2, 0);  s0 -a1-> s2: (1, 1)
    - s1 -> s3: (3, 3)
    - s2 -> s4: (10, 0) or s2 -> s5: (0, 10), probability 0.5 each, drawn with `self.np_random`.

    ## Starting State
    s0.

    ## Episode Termination
    On reaching s3, s4 or s5, i.e. after exactly two steps.

    ## Arguments
    - render_mode: `None` or `"ansi"` (a one-line text description of the state).

    ## Credits
    From "Distributional Multi-Objective Reinforcement Learning under the Expected Scalarized Return"
    (MO-CDQN), Sec. 5.1.1 and Fig. 1.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None):
        EzPickle.__init__(self, render_mode)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: must be None or 'ansi', got {render_mode!r}")
        self.render_mode = render_mode
        self.observation_space = spaces.Discrete(N_STATES)
        self.action_space = spaces.Discrete(2)
        self.reward_space = spaces.Box(low=0.0, high=10.0, shape=(2,), dtype=np.float32)
        self.reward_dim = 2
        self._state = 0

    @staticmethod
    def transitions(state: int, action: int) -> list[Outcome]:
        """The exact model: `[(probability, next_state, reward float32 [2], terminated), ...]`.

        Raises ValueError for a terminal state (nothing happens after s3, s4, s5) or a bad action.
        """
        state, action = int(state), int(action)
        if state in TERMINAL_STATES:
            raise ValueError(f"state: s{state} is terminal; only s0, s1, s2 have transitions")
        if (state, action) not in _MODEL:
            raise ValueError(f"state/action: expected state in 0..2 and action in 0..1, got ({state}, {action})")
        return [(p, s2, np.array(r, dtype=np.float32), term) for p, s2, r, term in _MODEL[(state, action)]]

    def reset(self, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._state = 0
        return int(self._state), {"action_mask": ACTION_MASKS[self._state].copy()}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action: must be 0 or 1, got {action!r}")
        outcomes = self.transitions(self._state, int(action))
        # Draw only where there is a choice, so the random stream is consumed at s2 alone.
        i = 0 if len(outcomes) == 1 else int(self.np_random.choice(len(outcomes), p=[o[0] for o in outcomes]))
        _, self._state, reward, terminated = outcomes[i]
        return int(self._state), reward, terminated, False, {"action_mask": ACTION_MASKS[self._state].copy()}

    def render(self):
        if self.render_mode == "ansi":
            return f"s{self._state}" + (" (terminal)" if self._state in TERMINAL_STATES else "")
        return None
