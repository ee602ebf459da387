"""What the page draws of Deep-Sea-Treasure: the map's grid of sea, rock and treasure cells."""
from __future__ import annotations

from ..task import ModelGraph, Task
from .maps import MAPS, ROCK


def label(task: Task, state) -> str:
    v = float(MAPS[task.map].array[state[0], state[1]])
    return f"({state[0]}, {state[1]})" + (f" treasure {v:g}" if v > 0 else "")


def state_form(task: Task) -> str:
    return "[row, col] of a reachable sea or treasure cell, e.g. [0, 0]"


def layout(task: Task, graph: ModelGraph) -> dict:
    grid = MAPS[task.map].array
    cells = []
    for r in range(grid.shape[0]):
        for c in range(grid.shape[1]):
            v = float(grid[r, c])
            kind = "rock" if v == ROCK else ("treasure" if v > 0 else "sea")
            cells.append({"row": r, "col": c, "type": kind, "value": v if kind == "treasure" else None})
    return {"kind": "grid", "rows": int(grid.shape[0]), "cols": int(grid.shape[1]), "cells": cells}
