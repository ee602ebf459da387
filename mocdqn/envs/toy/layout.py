"""What the page draws of the toy: its six states as a graph, the illegal actions left out."""
from __future__ import annotations

import numpy as np

from ..task import ModelGraph, Task, state_id

POSITIONS = {0: (0, 1), 1: (1, 0), 2: (1, 2), 3: (2, 0), 4: (2, 1.5), 5: (2, 2.5)}


def label(task: Task, state) -> str:
    return f"s{state[0]}"


def state_form(task: Task) -> str:
    return "[s] with s in 0..5 (the toy's states s0..s5)"


def layout(task: Task, graph: ModelGraph) -> dict:
    nodes = [{"id": state_id(s), "x": POSITIONS[s[0]][0], "y": POSITIONS[s[0]][1], "label": f"s{s[0]}"}
             for s in graph.states]
    edges = []
    seen = set()
    for e in graph.edges:
        if not task.legal_actions(np.asarray(task.observation(e["from"]))[None])[0, e["action"]]:
            continue   # s1 and s2 have a single legal action
        key = (e["from"], e["to"], e["action"])
        if key in seen:
            continue
        seen.add(key)
        r = ", ".join(f"{x:g}" for x in e["reward"])
        edges.append({"from": state_id(e["from"]), "to": state_id(e["to"]), "action": e["action"],
                      "label": f"{task.action_names[e['action']]}: ({r})" + (f" p={e['prob']:g}" if e["prob"] < 1 else ""),
                      "prob": e["prob"]})
    return {"kind": "graph", "nodes": nodes, "edges": edges}
