"""Issue #6.2, hostile input, through the live server's HTTP API: expression utilities, checkpoint
paths, oversized bodies and absurd training requests are refused with a clear error naming the
field, and leave nothing behind (no run, no worker, no agent). How fast they are refused is measured
in benchmarks/hostile_input.py.

The library-level proofs are beside their code: every expression construct in tests/utilities/test_expr.py,
the path rules in tests/app/routers/test_agents_api.py, the in-process 413 in tests/app/test_main.py.
"""
from __future__ import annotations

import shutil

import pytest

from mocdqn.core.support import MAX_ABS_VALUE, MAX_ATOMS
from mocdqn.utilities import MAX_FAMILY

from .helpers import LIMITS, SHIPPED, TOY, child_pids, client_error

DISTRIBUTION = "/api/agents/dst-deadlines/distribution"

HOSTILE_EXPRESSIONS = [
    ("__import__('os')", "function '__import__' is not allowed"),
    ("__import__('os').system('id')", "attribute access is not allowed"),
    ("r0.__class__.__bases__", "attribute access is not allowed"),
    ("r0[0]", "subscripts (indexing) are not allowed"),
    ("(lambda: r0)()", "lambda expressions are not allowed"),
    ("[r0 for r0 in (1, 2)]", "comprehensions are not allowed"),
    ("9**9**9", "exponents must be literal numbers with |p| <= 16"),
    ("r0+" * 33_000 + "r0", "expression is too long: 99002 characters, at most 2000 allowed"),   # ~100 kB
    ("(" * 999 + "r0" + ")" * 999, "nests brackets too deeply: more than 50 levels"),
    ("(" * 30_000 + "r0" + ")" * 30_000, "expression is too long"),
    ("-" * 1500 + "r0", "nests too deeply"),
]


def _utility(source: str, form: str):
    return f"expr:{source}" if form == "compact" else {"name": "expr", "params": {"expr": source}}


# --------------------------------------------------------------------------- expression utilities
@pytest.mark.parametrize("form", ["compact", "json"])
@pytest.mark.parametrize("source,why", HOSTILE_EXPRESSIONS, ids=[s[:24] for s, _ in HOSTILE_EXPRESSIONS])
def test_hostile_expression_is_refused_by_the_distribution_endpoint(api, source, why, form):
    response = api.post(DISTRIBUTION, json={"state": [0, 0], "utility": _utility(source, form)})
    body = client_error(response, 422, "utility.params.expr")
    assert why in body["detail"] and "\n" not in body["detail"] and len(body["detail"]) < 400, body


@pytest.mark.parametrize("source,why", HOSTILE_EXPRESSIONS, ids=[s[:24] for s, _ in HOSTILE_EXPRESSIONS])
def test_hostile_expression_is_refused_before_a_run_starts(api, source, why):
    workers = child_pids()
    response = api.post("/api/runs", json={**TOY, "steps": 300, "utility": f"expr:{source}"})
    assert why in client_error(response, 422, "utility.params.expr")["detail"]
    assert api.get("/api/runs").json() == [] and child_pids() == workers


def test_server_serves_after_the_hostile_expressions(api):
    r = api.post(DISTRIBUTION, json={"state": [0, 0], "utility": "expr:min(r0, 30 + r1)"})
    assert r.status_code == 200 and r.json()["utility"]["name"] == "expr"


# -------------------------------------------------------------------------------- checkpoint paths
@pytest.fixture(scope="module")
def hostile_layout(checkpoints, tmp_path_factory):
    """Symbolic links in the checkpoints folder, all leading to a *valid* checkpoint outside it (so that
    only confinement can refuse them), plus one link that stays inside (which must load)."""
    outside = tmp_path_factory.mktemp("outside") / "toy"
    shutil.copytree(SHIPPED / "toy-product", outside)
    weights = next(outside.glob("weights-*.safetensors")).name
    (checkpoints / "escape-dir").symlink_to(outside, target_is_directory=True)
    for name in ("config.json", weights, "timeline.safetensors"):
        linked = checkpoints / f"escape-{name.split('.')[0]}"
        shutil.copytree(outside, linked)
        (linked / name).unlink()
        (linked / name).symlink_to(outside / name)
    (checkpoints / "loop").mkdir()
    (checkpoints / "loop" / "config.json").symlink_to(checkpoints / "loop" / "config.json")
    (checkpoints / "inside-link").symlink_to(checkpoints / "toy", target_is_directory=True)
    return outside


@pytest.mark.parametrize("path,status,says", [
    ("../outside/toy", 400, "'..'"),
    ("toy/../../outside/toy", 400, "'..'"),
    ("..\\outside\\toy", 400, "'\\'"),
    ("~/toy", 400, "absolute"),
    ("escape-dir", 403, "leads outside the checkpoints folder"),
    ("escape-config", 403, "'config.json', a symbolic link leading outside"),
    ("escape-weights-000002500", 403, "'weights-000002500.safetensors', a symbolic link leading outside"),
    ("escape-timeline", 403, "'timeline.safetensors', a symbolic link leading outside"),
    ("loop", 404, "is not a checkpoint directory"),           # a config.json linking to itself: no crash
])
def test_checkpoint_paths_leaving_the_folder_are_refused(api, hostile_layout, path, status, says):
    before = {a["id"] for a in api.get("/api/agents").json()}
    body = client_error(api.post("/api/agents/load", json={"path": path}), status, "path")
    assert says in body["detail"], body
    assert {a["id"] for a in api.get("/api/agents").json()} == before


def test_absolute_path_outside_the_folder_is_refused(api, hostile_layout):
    body = client_error(api.post("/api/agents/load", json={"path": str(hostile_layout)}), 400, "path")
    assert "relative to the checkpoints folder" in body["detail"]


def test_a_link_that_stays_inside_the_folder_loads(api, hostile_layout):
    r = api.post("/api/agents/load", json={"path": "inside-link"})
    assert r.status_code == 200, r.text
    assert r.json()["env"] == "toy"


# ---------------------------------------------------------------------------------- request bodies
BODY_ENDPOINTS = [DISTRIBUTION, "/api/agents/dst-deadlines/export", "/api/agents/load", "/api/runs", "/api/view3d"]


def _oversized() -> bytes:
    """Valid JSON twice the server's limit."""
    filler = "0," * LIMITS["max_body_bytes"]
    return f'{{"state": [0, 0], "accrued": [{filler}0]}}'.encode()


@pytest.mark.parametrize("chunked", [False, True], ids=["content-length", "chunked"])
@pytest.mark.parametrize("path", BODY_ENDPOINTS)
def test_body_over_the_limit_is_413(api, path, chunked):
    data = _oversized()
    content = (data[i:i + 65536] for i in range(0, len(data), 65536)) if chunked else data
    r = api.post(path, content=content, headers={"content-type": "application/json"})
    body = client_error(r, 413, "body")
    assert f"{LIMITS['max_body_bytes']:,} bytes (max_body_bytes)" in body["detail"]
    assert api.get("/healthz").json()["status"] == "ok"


def test_body_under_the_limit_reaches_validation(api):
    """The limit is the limit: a body just under it is parsed and judged on its content."""
    n = LIMITS["max_body_bytes"] // 2 - 100
    data = f'{{"state": [0, 0], "accrued": [{"0," * n}0]}}'.encode()
    assert len(data) < LIMITS["max_body_bytes"]
    body = client_error(api.post(DISTRIBUTION, content=data, headers={"content-type": "application/json"}), 422,
                        "accrued")
    assert "needs 2 values" in body["detail"]


# ------------------------------------------------------------------------- absurd training requests
SIX = list(range(6))
ABSURD_RUNS = [
    ({**TOY, "steps": 10**9}, "steps", ["at most 100,000", "max_steps", "1,000,000,000"]),
    ({**TOY, "steps": 10**300}, "steps", ["at most 100,000", "max_steps"]),
    ({"env": "fruit-tree", "objectives": SIX, "utility": "product", "steps": 300, "n_atoms": [100] * 6}, "n_atoms",
     ["1,000,000,000,000 atoms", f"at most {MAX_ATOMS:,}"]),
    ({"env": "fruit-tree", "objectives": SIX, "family": f"expr:r0 + c * r1; c=1..{MAX_FAMILY}", "steps": 300,
      "n_atoms": [7] * 6}, "n_atoms", [f"{MAX_FAMILY} learners x 117,649 joint atoms", f"at most {MAX_ATOMS:,}"]),
    ({**TOY, "utility": None, "utilities": [f"expr:r0 + {c} * r1" for c in range(MAX_FAMILY + 1)], "steps": 300},
     "utilities", [f"at most {MAX_FAMILY} learners", f"got {MAX_FAMILY + 1}"]),
    ({**TOY, "utility": None, "utilities": ["product"] * 50_000, "steps": 300}, "utilities",    # ~0.6 MB
     [f"at most {MAX_FAMILY} learners", "got 50000"]),
    ({**TOY, "steps": 300, "v_min": [-1e308, -1e308], "v_max": [1e308, 1e308]}, "v_min",
     [f"within +-{MAX_ABS_VALUE:g}"]),
    ({**TOY, "steps": 300, "seed": 2**64}, "seed", ["less than or equal to 4294967295"]),
]


@pytest.mark.parametrize("body,field,words", ABSURD_RUNS, ids=["1e9-steps", "1e300-steps", "100^6-atoms",
                                                                "64-learners-x-7^6", "65-learners", "50000-learners",
                                                                "1e308-range",
                                                                "2^64-seed"])
def test_absurd_run_is_refused_before_anything_is_allocated(api, checkpoints, body, field, words):
    workers = child_pids()
    response = api.post("/api/runs", json=body)
    detail = client_error(response, 422, field)["detail"]
    assert all(w in detail for w in words), detail
    # refused before a run exists: no record, no worker process, no run folder
    assert api.get("/api/runs").json() == []
    assert child_pids() == workers
    assert not (checkpoints / "dashboard-runs").exists() or not any((checkpoints / "dashboard-runs").iterdir())
