"""The paper's toy MO-MDP (Sec. 5.1.1), registered as ``mocdqn/toy-momdp-v0`` and as the task "toy"."""
import gymnasium

from ..task import Environment, register
from . import defaults, layout
from .env import ACTION_MASKS, ToyMOMDP
from .model import ENV_ID, ToyModel

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="mocdqn.envs.toy.env:ToyMOMDP", max_episode_steps=2)

ENVIRONMENT = register(Environment(
    name="toy", aliases=("toy-momdp",), model=ToyModel(), deterministic=False, has_action_mask=True,
    config=defaults.CONFIG, default_utility=defaults.UTILITY, label=layout.label, layout=layout.layout, state_form=layout.state_form,
))

__all__ = ["ACTION_MASKS", "ENVIRONMENT", "ENV_ID", "ToyMOMDP"]
