"""What the page draws of Fruit-Tree: the binary tree, each leaf with the fruit of the step into it."""
from __future__ import annotations

from ..task import ModelGraph, Task, state_id


def label(task: Task, state) -> str:
    return f"node {state[0]}.{state[1]}"


def state_form(task: Task) -> str:
    return f"[row, index] of a tree node, row 0..{task.horizon}, index 0..2**row-1, e.g. [0, 0]"


def layout(task: Task, graph: ModelGraph) -> dict:
    depth = task.horizon
    fruit = {e["to"]: e["reward"] for e in graph.edges if e["terminal"]}
    nodes = [{"id": state_id(s), "x": (s[1] + 0.5) / 2 ** s[0], "y": s[0], "leaf": s[0] == depth,
              "fruit": fruit.get(s)} for s in graph.states]
    edges = [{"from": state_id(e["from"]), "to": state_id(e["to"]), "action": e["action"],
              "label": task.action_names[e["action"]], "prob": e["prob"]} for e in graph.edges]
    return {"kind": "tree", "depth": depth, "nodes": nodes, "edges": edges}
