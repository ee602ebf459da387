"""Deep-Sea-Treasure maps by name: MO-Gymnasium's three, and any map another folder registers."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mo_gymnasium.envs.deep_sea_treasure.deep_sea_treasure import CONCAVE_MAP, DEFAULT_MAP, MIRRORED_MAP

ROCK = -10.0  # MO-Gymnasium's encoding of a cell the submarine cannot enter


@dataclass(frozen=True)
class SeaMap:
    """A map (treasure values, ROCK for rock, 0 for sea) and the Gymnasium id of the env that sails it."""

    array: np.ndarray
    env_id: str

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.array.shape)


#: name -> map; "default" first. `register_map` adds more (the MOCAC map's folder does).
MAPS: dict[str, SeaMap] = {
    "default": SeaMap(DEFAULT_MAP, "deep-sea-treasure-v0"),
    "concave": SeaMap(CONCAVE_MAP, "deep-sea-treasure-concave-v0"),
    "mirrored": SeaMap(MIRRORED_MAP, "deep-sea-treasure-mirrored-v0"),
}
MAP_ALIASES = {"convex": "default"}


def register_map(name: str, array: np.ndarray, env_id: str) -> SeaMap:
    """Make ``map=name`` sail the env registered as ``env_id`` on ``array``."""
    MAPS[name] = SeaMap(np.asarray(array), env_id)
    return MAPS[name]
