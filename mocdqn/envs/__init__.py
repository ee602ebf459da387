"""Environments and tasks. Importing this package imports every environment folder below it, each
of which registers itself (its Gymnasium ids, its `Environment` for `make_task`) and nothing else:

- ``toy/``: the paper's toy MO-MDP (``mocdqn/toy-momdp-v0``)
- ``fruit_tree/``: MO-Gymnasium's Fruit-Tree at depth 7
- ``deep_sea_treasure/``: MO-Gymnasium's Deep-Sea-Treasure and its maps
- ``deep_sea_treasure_mocac/``: the MOCAC paper's 12x11 map (``mocdqn/deep-sea-treasure-mocac-v0``)

Adding an environment is adding a folder (an ``__init__.py`` that calls :func:`register`): here, or in
any installed package that names it under the ``mocdqn.environments`` entry points.
"""
import importlib
import pkgutil
from importlib.metadata import entry_points

import gymnasium

from .generic import GymTask, NoExactModel
from .task import Environment, Model, ModelGraph, Task, TaskError, environment, environment_names, gym_ids, make_task, register
from .wrappers import KeepObjectives

for _folder in pkgutil.iter_modules(__path__):
    if _folder.ispkg:
        importlib.import_module(f"{__name__}.{_folder.name}")
for _plugin in entry_points(group="mocdqn.environments"):
    _plugin.load()          # the environment's folder registers itself as it is imported

#: The Gymnasium ids this package registers.
REGISTERED_IDS = tuple(sorted(env_id for env_id in gymnasium.registry if env_id.startswith("mocdqn/")))

__all__ = [
    "REGISTERED_IDS",
    "Environment",
    "GymTask",
    "NoExactModel",
    "KeepObjectives",
    "Model",
    "ModelGraph",
    "Task",
    "TaskError",
    "environment",
    "environment_names",
    "gym_ids",
    "make_task",
    "register",
]
