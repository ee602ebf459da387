"""Environments and tasks. Importing this package registers our Gymnasium ids (and nothing else):

- `mocdqn/toy-momdp-v0`: the paper's toy MO-MDP (`mocdqn.envs.toy.ToyMOMDP`)
- `mocdqn/deep-sea-treasure-mocac-v0`: Deep-Sea-Treasure on the MOCAC paper's 12x11 map
"""

import gymnasium

REGISTERED_IDS = ("mocdqn/toy-momdp-v0", "mocdqn/deep-sea-treasure-mocac-v0")

if "mocdqn/toy-momdp-v0" not in gymnasium.registry:
    gymnasium.register(id="mocdqn/toy-momdp-v0", entry_point="mocdqn.envs.toy:ToyMOMDP", max_episode_steps=2)
if "mocdqn/deep-sea-treasure-mocac-v0" not in gymnasium.registry:
    gymnasium.register(
        id="mocdqn/deep-sea-treasure-mocac-v0",
        entry_point="mocdqn.envs.deep_sea_treasure:DeepSeaTreasureMOCAC",
        max_episode_steps=100,
    )

from mocdqn.envs.deep_sea_treasure import DST_ENV_IDS, MOCAC_MAP, MOCAC_TREASURES, DeepSeaTreasureMOCAC  # noqa: E402
from mocdqn.envs.tasks import (  # noqa: E402
    DST_MAP_ALIASES,
    DST_MAPS,
    FRUIT_TREE_DEPTH,
    TASK_ALIASES,
    TASK_NAMES,
    Task,
    TaskError,
    make_task,
)
from mocdqn.envs.toy import ToyMOMDP  # noqa: E402
from mocdqn.envs.wrappers import KeepObjectives  # noqa: E402

__all__ = [
    "DST_ENV_IDS",
    "DST_MAPS",
    "DST_MAP_ALIASES",
    "FRUIT_TREE_DEPTH",
    "MOCAC_MAP",
    "MOCAC_TREASURES",
    "REGISTERED_IDS",
    "TASK_ALIASES",
    "TASK_NAMES",
    "DeepSeaTreasureMOCAC",
    "KeepObjectives",
    "Task",
    "TaskError",
    "ToyMOMDP",
    "make_task",
]
