"""app.routers.health: /healthz, /api/config, /api/utilities."""
from __future__ import annotations

import mocdqn
from mocdqn.utilities import UTILITY_NAMES, schema


def test_healthz(client):
    r = client.get("/healthz")
    assert r.status_code == 200
    body = r.json()
    assert (body["status"], body["version"]) == ("ok", mocdqn.__version__)
    assert body["agents"] == len(client.get("/api/agents").json()) >= 3


def test_config_names_the_viser_port(client, viser_server):
    body = client.get("/api/config").json()
    assert body["version"] == mocdqn.__version__
    assert body["viser_url"].endswith(f":{viser_server.get_port()}")


def test_config_without_viser(settings):
    from fastapi.testclient import TestClient

    from app.main import create_app

    with TestClient(create_app(settings)) as c:
        assert c.get("/api/config").json()["viser_url"] is None


def test_utilities_catalogue(client):
    rows = client.get("/api/utilities").json()
    assert [r["name"] for r in rows] == list(UTILITY_NAMES)
    debt = next(r for r in rows if r["name"] == "dst-debt")
    assert debt["params"] == schema("dst-debt")
    assert "Deep-Sea-Treasure" in debt["doc"]


def test_utilities_with_vector_defaults_for_d_objectives(client):
    rows = client.get("/api/utilities", params={"n_objectives": 3}).json()
    ideal = next(r for r in rows if r["name"] == "ideal-distance")
    by_name = {p["name"]: p for p in ideal["params"]}
    assert by_name["ideal"]["default"] == [10.0, 10.0, 10.0]
    assert by_name["w"]["default"] == schema("ideal-distance", 3)[0]["default"] and len(by_name["w"]["default"]) == 3
    r = client.get("/api/utilities", params={"n_objectives": 0})
    assert r.status_code == 422 and "n_objectives" in r.json()["detail"]
