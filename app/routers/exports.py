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


def filename(payload: dict, ext: str) -> str:
    spec = re.sub(r"[^A-Za-z0-9.=_-]+", "_", payload["utility_spec"]).strip("_")[:80]
    state = "-".join(str(x) for x in payload["state"])
    return f"{payload['agent']}_state-{state}_t{payload['t']}_{spec}.{ext}"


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
    return Response(content, media_type=media,
                    headers={"Content-Disposition": f'attachment; filename="{filename(payload, format)}"'})
