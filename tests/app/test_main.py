"""app.main: assembly, offline docs, static files, body limit, error shape, CORS."""
from __future__ import annotations

import re

from fastapi.testclient import TestClient


def test_docs_are_self_hosted(client):
    html = client.get("/docs").text
    assert "swagger-ui-bundle.js" in html
    urls = re.findall(r"""(?:src|href|url)\s*[:=]\s*['"]([^'"]+)['"]""", html)
    assert urls, html
    assert not [u for u in urls if re.match(r"(?i)(https?:)?//", u)], urls
    assert not re.search(r"https?://", html)
    for u in urls:                      # every asset it references is served here
        assert client.get(u).status_code == 200, u


def test_swagger_ui_renders_openapi_3_1(client):
    """FastAPI writes OpenAPI 3.1, which Swagger UI renders from version 5 on."""
    assert client.get("/openapi.json").json()["openapi"].startswith("3.1")
    js = client.get("/vendor/swagger-ui/swagger-ui-bundle.js").text
    version = re.search(r'PACKAGE_VERSION:"(\d+)\.', js)
    assert version and int(version.group(1)) >= 5


def test_openapi_lists_every_endpoint(client):
    paths = client.get("/openapi.json").json()["paths"]
    for p in ("/healthz", "/api/config", "/api/utilities", "/api/agents", "/api/agents/load",
              "/api/agents/{agent_id}/states", "/api/agents/{agent_id}/distribution", "/api/agents/{agent_id}/export",
              "/api/agents/{agent_id}/timeline", "/api/view3d", "/api/runs", "/api/runs/{run_id}",
              "/api/runs/{run_id}/events", "/api/runs/{run_id}/resume"):
        assert p in paths, p


def test_plotly_served_locally(client):
    r = client.get("/vendor/plotly.min.js")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/javascript")
    assert len(r.content) > 1_000_000 and b"plotly" in r.content[:2000].lower()


def test_plotly_is_compressed_cached_and_revalidated(client):
    from app.main import PLOTLY_JS

    r = client.get("/vendor/plotly.min.js", headers={"Accept-Encoding": "gzip"})
    assert r.status_code == 200 and r.headers["content-encoding"] == "gzip"
    assert int(r.headers["content-length"]) < PLOTLY_JS.stat().st_size / 2       # sent compressed
    assert r.content == PLOTLY_JS.read_bytes()                                   # (httpx decompresses it)
    assert "max-age=" in r.headers["cache-control"] and r.headers["vary"] == "Accept-Encoding"
    again = client.get("/vendor/plotly.min.js", headers={"If-None-Match": r.headers["etag"]})
    assert again.status_code == 304 and not again.content
    plain = client.get("/vendor/plotly.min.js", headers={"Accept-Encoding": "identity"})
    assert "content-encoding" not in plain.headers and plain.content == PLOTLY_JS.read_bytes()


def test_static_files_are_compressed_and_revalidated(client, settings):
    r = client.get("/static/js/main.js", headers={"Accept-Encoding": "gzip"})
    assert r.status_code == 200 and r.headers["content-encoding"] == "gzip"
    assert r.content == (settings.static_dir / "js" / "main.js").read_bytes()
    assert r.headers["cache-control"] == "no-cache"                              # always revalidated
    again = client.get("/static/js/main.js", headers={"If-None-Match": r.headers["etag"]})
    assert again.status_code == 304


def test_index_and_static(client, settings):
    r = client.get("/")
    assert r.status_code == 200 and "text/html" in r.headers["content-type"]
    page = settings.static_dir / "index.html"
    if page.is_file():
        assert r.content == page.read_bytes()
    assert client.get("/static/does-not-exist.js").status_code == 404


def test_body_over_limit_is_413(client, settings, client_error):
    big = {"state": [0, 0], "accrued": [0.0] * (settings.max_body_bytes // 4)}
    r = client.post("/api/agents/dst-deadlines/distribution", json=big)
    body = client_error(r, "body", 413)
    assert f"{settings.max_body_bytes:,}" in body["detail"]


def test_malformed_json_is_422_naming_body(client, client_error):
    r = client.post("/api/agents/dst-deadlines/distribution", content=b"{not json",
                    headers={"content-type": "application/json"})
    client_error(r, "body", 422)


def test_unknown_route_is_json_404(client, client_error):
    client_error(client.get("/api/nothing-here"), "path", 404)


def test_cors_off_by_default(client):
    r = client.get("/healthz", headers={"Origin": "http://evil.example"})
    assert "access-control-allow-origin" not in r.headers


def test_cors_when_configured(settings):
    from app.main import create_app

    app = create_app(settings.model_copy(update={"cors_origins": ["http://localhost:5173"]}))
    with TestClient(app) as c:
        r = c.get("/healthz", headers={"Origin": "http://localhost:5173"})
        assert r.headers.get("access-control-allow-origin") == "http://localhost:5173"
        r = c.get("/healthz", headers={"Origin": "http://evil.example"})
        assert "access-control-allow-origin" not in r.headers


def test_warm_up_computes_the_pages_default_view_in_the_background_and_changes_no_answer(tmp_path):
    from app.main import create_app
    from app.settings import REPO, Settings

    body = {"state": [0, 0]}
    answers = []
    for warm_up in (True, False):
        settings = Settings(agents_dir=REPO / "agents", checkpoints_dir=tmp_path / f"ckpt-{warm_up}", warm_up=warm_up)
        with TestClient(create_app(settings)) as c:
            service = c.app.state.distributions
            if warm_up:
                c.app.state.warmup.thread.join(120)
                assert not c.app.state.warmup.thread.is_alive()
                # the default agent's states listing and its default view's rollout are in the caches
                assert len(service.listings) == 1 and len(service.rollouts) >= 1
            else:
                assert c.app.state.warmup is None and len(service.listings) == 0
            r = c.post("/api/agents/dst-deadlines/distribution", json=body)
            assert r.status_code == 200
            answers.append(r.json())
    keys = ("greedy_action", "actions", "rollout", "optimum")
    assert [answers[0][k] for k in keys] == [answers[1][k] for k in keys]
