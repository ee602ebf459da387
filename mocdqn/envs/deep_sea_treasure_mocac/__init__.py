"""The MOCAC paper's Deep-Sea-Treasure map: registered as ``mocdqn/deep-sea-treasure-mocac-v0`` and
as ``make_task("deep-sea-treasure", map="mocac")``."""
import gymnasium

from ..deep_sea_treasure import register_map
from .env import MOCAC_FRONT, MOCAC_MAP, MOCAC_SHAPE, MOCAC_TREASURES, DeepSeaTreasureMOCAC

ENV_ID = "mocdqn/deep-sea-treasure-mocac-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="mocdqn.envs.deep_sea_treasure_mocac.env:DeepSeaTreasureMOCAC",
                       max_episode_steps=100)
register_map("mocac", MOCAC_MAP, ENV_ID)

__all__ = ["ENV_ID", "MOCAC_FRONT", "MOCAC_MAP", "MOCAC_SHAPE", "MOCAC_TREASURES", "DeepSeaTreasureMOCAC"]
