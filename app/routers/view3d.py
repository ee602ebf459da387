"""Redraw the viser scene for the selected agent, state and action."""
from __future__ import annotations

from fastapi import APIRouter

from ..deps import DistributionsDep, RegistryDep, SceneDep
from ..schemas import View3DRequest, View3DResponse
from ..services import decision
from ..services.errors import Invalid, Unavailable

router = APIRouter(prefix="/api/view3d", tags=["view3d"])


@router.post("", response_model=View3DResponse)
def view3d(body: View3DRequest, registry: RegistryDep, service: DistributionsDep, scene: SceneDep):
    entry = registry.get(body.agent)
    q = decision.validate(entry, body.state, body.accrued, body.t, body.utility, body.learner)
    n_actions = entry.agent.task.n_actions
    if body.action >= n_actions:
        raise Invalid("action", f"action: must be in 0..{n_actions - 1}, got {body.action}")
    if scene is None:
        raise Unavailable("view3d", "view3d: the 3-D view is off (the server runs without viser)")
    dist = service.learned(entry, q)
    title = f"{entry.id} state {list(q.state)} t={q.t} {entry.agent.task.action_names[body.action]} [{dist.utility.spec}]"
    return {"ok": True, "objects": scene.show(dist, body.action, title)}
