"""Downloads of exactly what the distribution endpoint returns for a body: CSV or JSON."""
from __future__ import annotations

import csv
import io
import json
import re
from typing import Literal

from fastapi import APIRouter, Query
from fastapi.responses import Response

from ..deps import AgentDep, DistributionsDep
from ..schemas import DistributionRequest
from .distribution import distribution_payload

router = APIRouter(prefix="/api/agents", tags=["exports"])


def _number(x: float) -> str:
    """A number as the page writes it (JavaScript's String(x)): 0 and -1, not 0.0 and -1.0."""
    x = float(x)
    return str(int(x)) if x.is_integer() else repr(x)


def filename(payload: dict, ext: str, *, n_learners: int, panel: str = "distribution") -> str:
    """The file name of an export, in the scheme of every export of the page (static/js/download.js
    `exportName`): agent, learner (where the agent has several), state, t, accrued return, utility spec,
    panel; say ``dst-deadlines_learner-2_state-0-1_t1_acc-0--1_dst-debt_debt=20,deadline=17.5_distribution.json``."""
    spec = re.sub(r"[^A-Za-z0-9.=,_-]+", "_", payload["utility_spec"]).strip("_")[:80]
    parts = [payload["agent"]]
    if n_learners > 1 and payload.get("learner") is not None:
        parts.append(f"learner-{payload['learner']}")
    parts += ["state-" + "-".join(str(x) for x in payload["state"]), f"t{payload['t']}",
              "acc-" + "-".join(_number(x) for x in payload["accrued"]), spec, panel]
    return "_".join(re.sub(r"[^A-Za-z0-9.=,_-]+", "-", str(p)) for p in parts if p) + f".{ext}"


def to_csv(payload: dict) -> str:
    """One row per action x atom of the shown pair (with the cell's utility, `utility_map`), then
    expected return/utility rows per action, the true distribution's points over the pair and its
    total variation to the learned one per action (`truth`), then one row per caveat (a utility
    threshold the support cannot resolve)."""
    names = payload["objective_names"]
    i, j = payload["pair"]
    ax_i, ax_j = payload["axes"]
    umap = payload["utility_map"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["kind", "action", "name", names[i], names[j] if i != j else "", "probability",
                "utility" if umap["kind"] == "exact" else "utility_given_cell"])
    number = lambda x: "" if x is None else repr(x)   # noqa: E731
    for a in payload["actions"]:
        grid = umap["grid"] if umap["kind"] == "exact" else umap["per_action"][a["action"]]
        for r, x in enumerate(ax_i):
            for c, y in enumerate(ax_j):
                w.writerow(["joint", a["action"], a["name"], repr(float(x)), repr(float(y)), repr(a["joint"][r][c]),
                            number(grid[r][c])])
    for a in payload["actions"]:
        for k, name in enumerate(names):
            w.writerow(["expected_return", a["action"], a["name"], name, "", repr(a["expected_return"][k]), ""])
        w.writerow(["expected_utility", a["action"], a["name"], payload["utility_spec"], "", number(a["expected_utility"]), ""])
    truth = payload.get("truth") or {"actions": []}
    for a, true in zip(payload["actions"], truth["actions"]):
        if true is None:
            continue
        merged: dict = {}     # the true points over the shown pair
        for z, p in zip(true["points"], true["probs"]):
            key = (z[i], z[j] if i != j else "")
            merged[key] = merged.get(key, 0.0) + p
        for (x, y), p in sorted(merged.items()):
            w.writerow(["truth", a["action"], a["name"], repr(float(x)), y if y == "" else repr(float(y)), repr(p), ""])
        w.writerow(["truth_tv", a["action"], a["name"], "", "", repr(true["tv"]), ""])
    for text in payload.get("caveats", []):
        w.writerow(["caveat", "", "", text, "", "", ""])
    return buf.getvalue()


@router.post("/{agent_id}/export")
def export(body: DistributionRequest, entry: AgentDep, service: DistributionsDep,
           format: Literal["csv", "json"] = Query("json", description="csv or json")):
    payload = distribution_payload(entry, body, service)
    if format == "csv":
        content, media = to_csv(payload), "text/csv"
    else:
        content, media = json.dumps(payload), "application/json"
    name = filename(payload, format, n_learners=entry.agent.n_learners)
    return Response(content, media_type=media, headers={"Content-Disposition": f'attachment; filename="{name}"'})
