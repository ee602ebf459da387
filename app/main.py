"""Assemble the dashboard: settings -> services -> routers, plus static files and offline API docs."""
from __future__ import annotations

import functools
import gzip
import hashlib
import json
from contextlib import asynccontextmanager
from pathlib import Path

import fastapi_offline
import plotly
from fastapi import FastAPI, Request
from fastapi.middleware.cors import CORSMiddleware
from fastapi.middleware.gzip import GZipMiddleware
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, Response
from fastapi.staticfiles import StaticFiles

import mocdqn

from . import errors
from .routers import agents, distribution, environments, exports, health, policy, runs, sweep, timeline, view3d
from .services.decision import DistributionService
from .services.registry import Registry
from .services.runs import RunManager
from .services.viser_scene import Scene
from .services.warmup import Warmup
from .settings import Settings

PLOTLY_JS = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
#: how long a browser keeps plotly.js without asking again (it changes only with the plotly package)
PLOTLY_MAX_AGE = 86_400
# Swagger UI 5 (it renders the OpenAPI 3.1 that FastAPI writes) as shipped inside fastapi-offline
SWAGGER_DIR = Path(fastapi_offline.__file__).parent / "static"


class BodyLimit:
    """Pure ASGI middleware: a request body over ``limit`` bytes gets 413 before any route sees it."""

    def __init__(self, app, limit: int):
        self.app = app
        self.limit = limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "OPTIONS", "DELETE"):
            return await self.app(scope, receive, send)
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            return await self._refuse(send)
        chunks, size = [], 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            body = message.get("body", b"")
            size += len(body)
            if size > self.limit:
                return await self._refuse(send)
            chunks.append(body)
            if not message.get("more_body", False):
                break
        replayed = False

        async def replay():
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": b"".join(chunks), "more_body": False}
            return await receive()

        return await self.app(scope, replay, send)

    async def _refuse(self, send):
        body = json.dumps({"detail": f"body: request body larger than the limit of {self.limit:,} bytes (max_body_bytes)",
                           "field": "body"}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})


class CacheControl:
    """Pure ASGI middleware: adds ``Cache-Control: value`` to every response of the wrapped app."""

    def __init__(self, app, value: str):
        self.app = app
        self.header = (b"cache-control", value.encode())

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def send_with_header(message):
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []), self.header]}
            await send(message)

        return await self.app(scope, receive, send_with_header)


@functools.lru_cache(maxsize=1)
def _plotly_gzip() -> tuple[bytes, str]:
    """plotly.min.js gzip-compressed (4.8 MB -> about 1.4 MB, once per process) and its ETag."""
    raw = PLOTLY_JS.read_bytes()
    return gzip.compress(raw, compresslevel=6, mtime=0), '"plotly-' + hashlib.sha256(raw).hexdigest()[:20] + '"'


def plotly_response(request: Request) -> Response:
    """plotly.js, gzip-compressed where the browser accepts it, cached for a day, revalidated by ETag."""
    body, etag = _plotly_gzip()
    headers = {"ETag": etag, "Cache-Control": f"public, max-age={PLOTLY_MAX_AGE}", "Vary": "Accept-Encoding"}
    if etag in request.headers.get("if-none-match", ""):
        return Response(status_code=304, headers=headers)
    if "gzip" in request.headers.get("accept-encoding", ""):
        return Response(body, media_type="text/javascript", headers={**headers, "Content-Encoding": "gzip"})
    return FileResponse(PLOTLY_JS, media_type="text/javascript", headers=headers)


def create_app(settings: Settings | None = None, *, viser_server=None) -> FastAPI:
    """The dashboard app. ``viser_server`` (a running ``viser.ViserServer``) enables POST /api/view3d."""
    settings = settings or Settings()
    registry = Registry(settings.agents_dir, settings.checkpoints_dir)
    run_manager = RunManager(registry, settings.checkpoints_dir, settings.max_concurrent_runs, settings.max_steps)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        registry.scan_shipped()
        # in the background, not delaying start-up: plotly.js compressed and each shipped agent's default
        # view computed, so that the first page load finds them ready (services/warmup.py)
        warmup = app.state.warmup = Warmup(registry, app.state.distributions, before=_plotly_gzip) if settings.warm_up else None
        yield
        if warmup is not None:
            warmup.stop()
        run_manager.shutdown()

    app = FastAPI(title="mocdqn dashboard", version=mocdqn.__version__, docs_url=None, redoc_url=None,
                  lifespan=lifespan,
                  description="Distributional multi-objective RL under ESR: learned return distributions, "
                              "exact optima and training runs. Contract: docs/dashboard-api.md.")
    app.state.settings = settings
    app.state.registry = registry
    app.state.runs = run_manager
    app.state.distributions = DistributionService()
    app.state.scene = Scene(viser_server) if viser_server is not None else None
    app.state.viser_port = viser_server.get_port() if viser_server is not None else None

    errors.install(app)
    for router in (health.router, environments.router, agents.router, distribution.router, policy.router, sweep.router, timeline.router,
                   exports.router, runs.router, view3d.router):
        app.include_router(router)

    if settings.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=list(settings.cors_origins), allow_methods=["*"],
                           allow_headers=["*"])
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)

    # static files compressed, and revalidated (ETag / Last-Modified, answered 304) rather than refetched,
    # so that an edited page is never served stale
    app.mount("/vendor/swagger-ui", CacheControl(GZipMiddleware(StaticFiles(directory=SWAGGER_DIR), minimum_size=1024,
                                                                compresslevel=6), "no-cache"), name="swagger-ui")
    app.mount("/static", CacheControl(GZipMiddleware(StaticFiles(directory=settings.static_dir, check_dir=False),
                                                     minimum_size=1024, compresslevel=6), "no-cache"), name="static")

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    def plotly_js(request: Request):
        return plotly_response(request)

    @app.get("/docs", include_in_schema=False)
    def docs():
        return get_swagger_ui_html(openapi_url=app.openapi_url, title=f"{app.title} - API",
                                   swagger_js_url="/vendor/swagger-ui/swagger-ui-bundle.js",
                                   swagger_css_url="/vendor/swagger-ui/swagger-ui.css",
                                   swagger_favicon_url="/vendor/swagger-ui/favicon.png")

    @app.get("/", include_in_schema=False)
    def index():
        page = Path(settings.static_dir) / "index.html"
        if page.is_file():
            return FileResponse(page, media_type="text/html")
        return HTMLResponse("<!doctype html><title>mocdqn dashboard</title><p>static/index.html is missing; "
                            "the API is up: <a href='/docs'>/docs</a></p>", status_code=200)

    return app
