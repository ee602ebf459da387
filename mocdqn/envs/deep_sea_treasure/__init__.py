"""MO-Gymnasium's Deep-Sea-Treasure on a named map (``deep-sea-treasure-v0`` and its concave and
mirrored maps; other folders add maps with :func:`register_map`), as the task "deep-sea-treasure"."""
from ..task import Environment, register
from . import defaults, layout
from .maps import MAP_ALIASES, MAPS, ROCK, SeaMap, register_map
from .model import DeepSeaTreasureModel

ENVIRONMENT = register(Environment(
    name="deep-sea-treasure", aliases=("dst", "deep_sea_treasure"), model=DeepSeaTreasureModel(),
    deterministic=True, has_action_mask=False, config=defaults.CONFIG, default_utility=defaults.UTILITY, label=layout.label,
    layout=layout.layout, state_form=layout.state_form, maps=MAPS, map_aliases=MAP_ALIASES,
    default_map="default",
))

__all__ = ["ENVIRONMENT", "MAPS", "MAP_ALIASES", "ROCK", "DeepSeaTreasureModel", "SeaMap", "register_map"]
