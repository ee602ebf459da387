"""MO-Gymnasium's Fruit-Tree at the paper's depth 7 (``fruit-tree-v0``), as the task "fruit-tree"."""
from ..task import Environment, register
from . import defaults, layout
from .model import DEPTH, FruitTreeModel

ENVIRONMENT = register(Environment(
    name="fruit-tree", aliases=("fruit_tree", "fruittree"), model=FruitTreeModel(), deterministic=True,
    has_action_mask=False, config=defaults.CONFIG, default_utility=defaults.UTILITY, label=layout.label, layout=layout.layout,
    state_form=layout.state_form,
))

__all__ = ["DEPTH", "ENVIRONMENT", "FruitTreeModel"]
