"""How one decision point's learned distributions changed during training (``timeline.safetensors``)."""
from __future__ import annotations

import numpy as np
import torch

import mocdqn
from mocdqn.io import checkpoint as ckpt
from mocdqn.learn.agent import UNDEFINED_ACTION, greedy_actions
from mocdqn.learn.particles import binned
from mocdqn.utilities import UtilityError

from ..errors import from_library
from .decision import _finite
from .errors import Invalid, NotFound
from .registry import TIMELINE_NAME, AgentEntry


def parse_pair(text: str | None, d: int) -> tuple[int, int]:
    if d == 1:
        return (0, 0)
    try:
        pair = [int(x) for x in (text or "0,1").split(",") if x.strip()]
    except ValueError:
        raise Invalid("objectives", f"objectives: expected two comma-separated indices in 0..{d - 1}, got {text!r}") from None
    if len(pair) != 2 or pair[0] == pair[1] or not all(0 <= o < d for o in pair):
        raise Invalid("objectives", f"objectives: two different indices in 0..{d - 1}, got {text!r}")
    return pair[0], pair[1]


#: Decimals of a snapshot's cell probabilities: 1e-6 is far below what the page draws (a cell counts as
#: holding mass from 1e-3 of the peak), and fewer digits and cells keep the answer small (41 snapshots
#: of 4 actions on a 39 x 26 grid: 980 KB dense at 10 decimals, about 150 KB sparse at 6).
TIMELINE_DECIMALS = 6


def sparse_cells(joint: np.ndarray) -> dict:
    """The cells holding mass of a flattened joint ([cells], row-major over the axes):
    {"index": [k], "p": [P]}, the other cells 0."""
    index = np.flatnonzero(joint)
    return {"index": index.tolist(), "p": joint[index].tolist()}


def timeline(entry: AgentEntry, objectives: str | None, learner: int, utility: str | None = None) -> dict:
    """The snapshots of the decision point the timeline was recorded at (``state``, ``accrued``, ``t``:
    the start, whatever the page shows), each action's E[u] under ``utility`` (default: the learner's
    own, ``scored_by`` "learner"; else "given", the snapshot re-scalarised by that utility)."""
    agent = entry.agent
    task, support = agent.task, agent.support
    if not 0 <= learner < agent.n_learners:
        raise Invalid("learner", f"learner: must be in 0..{agent.n_learners - 1}, got {learner}")
    pair = parse_pair(objectives, task.n_objectives)
    load = getattr(ckpt, "load_timeline", None)
    try:
        tl = load(entry.directory) if load is not None and entry.has_timeline else None
    except ckpt.CheckpointError as e:
        raise Invalid("timeline", f"timeline: {TIMELINE_NAME} of {entry.id!r} is unreadable: "
                                        f"{str(e).split(': ', 1)[-1]}") from None
    if tl is None:
        raise NotFound("agent", f"agent: {entry.id!r} has no training timeline ({TIMELINE_NAME} in its checkpoint)")
    if tl.particles is not None:     # a particle agent's points, binned on its support as every view of them is
        probs = binned(np.asarray(tl.particles, dtype=np.float64)[:, learner], support)   # [S, A, K]
    else:
        probs = np.asarray(tl.probs, dtype=np.float64)[:, learner]             # [S, A, K]
    state = tuple(int(x) for x in np.asarray(tl.state if tl.state is not None else task.initial_state()).reshape(-1))
    acc = np.zeros(task.n_objectives) if tl.accrued is None else np.asarray(tl.accrued, dtype=np.float64)
    scale = np.asarray(task.gamma, dtype=np.float64) ** int(tl.t)
    returns = acc[None, :] + scale[None, :] * support.atoms                     # [K, d]
    own = agent.utilities[learner] if agent.utilities else agent.utility
    if utility is None or not str(utility).strip():
        scorer, scored_by = own, "learner"
    else:
        try:
            scorer = mocdqn.utility(utility, n_objectives=task.n_objectives)
        except UtilityError as e:
            raise from_library(e, "utility") from None
        scored_by = "learner" if scorer.spec == own.spec else "given"
    with torch.inference_mode():
        u = scorer(torch.as_tensor(returns)).double().numpy()  # [K]
    legal = task.legal_actions(np.asarray(task.observation(state))[None])[0]
    i, j = pair
    joints = np.round(support.marginal(probs, [i] if i == j else [i, j]), TIMELINE_DECIMALS)
    joints = joints.reshape(*joints.shape[:2], -1)                             # [S, A, cells], row-major over the axes
    snapshots = []
    for s in range(probs.shape[0]):
        eu = probs[s] @ u
        er = probs[s] @ support.atoms
        # the library's rule: the best finite E[u] of a legal action; none (null) when no legal action has one
        greedy = int(greedy_actions(torch.as_tensor(np.where(legal, eu, -np.inf))))
        snapshots.append({
            "steps": int(tl.steps[s]),
            "actions": [{"mass": sparse_cells(joints[s, a]), "expected_return": er[a].tolist(), "expected_utility": _finite(eu[a])}
                        for a in range(probs.shape[1])],
            "greedy_action": None if greedy == UNDEFINED_ACTION else greedy,
        })
    return {"state": list(state), "accrued": acc.tolist(), "t": int(tl.t),
            "steps": [int(x) for x in np.asarray(tl.steps)], "pair": list(pair),
            "axes": [support.axis(i).tolist(), support.axis(j).tolist() if i != j else [0.0]], "snapshots": snapshots,
            "learner": learner, "utility_spec": scorer.spec, "scored_by": scored_by}
