"""What the front end draws: every reachable state of an agent's task, where it sits, and how it was reached.

States come from the task's exact model (`Task.states`, `Task.transitions`). Each state carries the
(accrued, t) at which the distribution view opens it: along the agent's own greedy path (learner 0,
its utility) where that path visits the state, otherwise along a shortest path from the start.
"""
from __future__ import annotations

from collections import deque
from functools import lru_cache

import numpy as np

import mocdqn
from mocdqn.envs.deep_sea_treasure import DST_MAP_ARRAYS, ROCK

from .registry import AgentEntry


def state_id(state) -> str:
    return ",".join(str(int(x)) for x in state)


@lru_cache(maxsize=16)
def model_graph(recipe: tuple) -> dict:
    """BFS over the exact model of ``make_task(**dict(recipe))``: states, terminal states, first paths.

    Returns ``{"states": [...], "terminal": set, "parent": {state: (prev, action, reward)}, "edges": [...]}``.
    """
    task = mocdqn.make_task(**recipe_dict(recipe))
    start = task.initial_state()
    states = task.states()
    terminal: set = set()
    parent: dict = {start: None}
    edges: list[dict] = []
    depth = {start: 0}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        if s in terminal or depth[s] >= task.horizon:
            continue
        for a in range(task.n_actions):
            try:
                outcomes = task.transitions(s, a)
            except ValueError:      # e.g. the toy's terminal states have no transitions
                terminal.add(s)
                break
            for p, s2, r, term in outcomes:
                edges.append({"from": s, "to": s2, "action": a, "reward": np.asarray(r, dtype=float).tolist(),
                              "prob": float(p), "terminal": bool(term)})
                if term:
                    terminal.add(s2)
                if s2 not in parent:
                    parent[s2] = (s, a, np.asarray(r, dtype=float))
                    depth[s2] = depth[s] + 1
                    queue.append(s2)
    return {"states": states, "terminal": terminal, "parent": parent, "edges": edges, "start": start}


def recipe_dict(recipe: tuple) -> dict:
    d = dict(recipe)
    for k in ("objectives", "gamma"):
        if d.get(k) is not None:
            d[k] = list(d[k])
    return d


def recipe_key(task: mocdqn.Task) -> tuple:
    r = task.to_json()
    return tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in sorted(r.items()))


def terminal_states(task: mocdqn.Task) -> set:
    return model_graph(recipe_key(task))["terminal"]


def _shortest_path_conditions(task: mocdqn.Task, graph: dict) -> dict:
    """state -> (accrued, t) along the BFS tree from the start."""
    gamma = np.asarray(task.gamma, dtype=float)
    out = {}
    for s in graph["states"]:
        chain = []
        cur = s
        while graph["parent"].get(cur) is not None:
            prev, a, r = graph["parent"][cur]
            chain.append(r)
            cur = prev
        chain.reverse()
        acc = np.zeros(task.n_objectives)
        for t, r in enumerate(chain):
            acc = acc + gamma ** t * r
        out[s] = (acc.tolist(), len(chain))
    return out


def states_listing(entry: AgentEntry) -> dict:
    """The ``GET /api/agents/{id}/states`` payload (cached per loaded agent)."""
    return _states_cached(entry.token, entry)


_cache: dict = {}


def _states_cached(token, entry: AgentEntry) -> dict:
    hit = _cache.get(token)
    if hit is not None:
        return hit
    with entry.lock:
        agent = entry.agent
        task = agent.task
        graph = model_graph(recipe_key(task))
        path = mocdqn.greedy_path(agent)
        on_path = {}
        for step in path:
            on_path.setdefault(tuple(step.state), (list(step.accrued), step.t))
        if path:   # the state the path ends in is on it too
            last = path[-1]
            gamma = np.asarray(task.gamma, dtype=float)
            nxt = max(task.transitions(last.state, last.action), key=lambda o: o[0])[1]
            acc = (np.asarray(last.accrued) + gamma ** last.t * np.asarray(last.reward)).tolist()
            on_path.setdefault(tuple(nxt), (acc, last.t + 1))
    shortest = _shortest_path_conditions(task, graph)
    rows = []
    for s in graph["states"]:
        acc, t = on_path.get(s, shortest[s])
        rows.append({"id": state_id(s), "state": list(s), "label": _label(task, s), "accrued": acc,
                     "t": int(min(t, task.horizon - 1)), "on_greedy_path": s in on_path,
                     "terminal": s in graph["terminal"]})
    out = {"layout": layout(task, graph), "start": state_id(graph["start"]), "states": rows}
    if len(_cache) > 64:
        _cache.clear()
    _cache[token] = out
    return out


def _label(task: mocdqn.Task, s) -> str:
    if task.name == "toy":
        return f"s{s[0]}"
    if task.name == "deep-sea-treasure":
        v = float(DST_MAP_ARRAYS[task.map][s[0], s[1]])
        return f"({s[0]}, {s[1]})" + (f" treasure {v:g}" if v > 0 else "")
    return f"node {s[0]}.{s[1]}"


def layout(task: mocdqn.Task, graph: dict) -> dict:
    """Per-environment geometry: toy graph, DST grid, Fruit-Tree binary tree."""
    if task.name == "toy":
        pos = {0: (0, 1), 1: (1, 0), 2: (1, 2), 3: (2, 0), 4: (2, 1.5), 5: (2, 2.5)}
        nodes = [{"id": state_id(s), "x": pos[s[0]][0], "y": pos[s[0]][1], "label": f"s{s[0]}"} for s in graph["states"]]
        edges = []
        seen = set()
        for e in graph["edges"]:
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
    if task.name == "deep-sea-treasure":
        grid = DST_MAP_ARRAYS[task.map]
        cells = []
        for r in range(grid.shape[0]):
            for c in range(grid.shape[1]):
                v = float(grid[r, c])
                kind = "rock" if v == ROCK else ("treasure" if v > 0 else "sea")
                cells.append({"row": r, "col": c, "type": kind, "value": v if kind == "treasure" else None})
        return {"kind": "grid", "rows": int(grid.shape[0]), "cols": int(grid.shape[1]), "cells": cells}
    # fruit tree: node (row, index); leaves at row == depth carry the fruit of the step into them
    depth = task.horizon
    fruit = {}
    for e in graph["edges"]:
        if e["terminal"]:
            fruit[e["to"]] = e["reward"]
    nodes = [{"id": state_id(s), "x": (s[1] + 0.5) / 2 ** s[0], "y": s[0], "leaf": s[0] == depth,
              "fruit": fruit.get(s)} for s in graph["states"]]
    edges = [{"from": state_id(e["from"]), "to": state_id(e["to"]), "action": e["action"],
              "label": task.action_names[e["action"]], "prob": e["prob"]} for e in graph["edges"]]
    return {"kind": "tree", "depth": depth, "nodes": nodes, "edges": edges}
