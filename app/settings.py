"""One settings class for the dashboard (environment variables ``MOCDQN_<FIELD>`` override defaults)."""
from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

REPO = Path(__file__).resolve().parents[1]
#: where a wheel (``pip install .``) carries the front end and the shipped agents (setup.py's build hook)
PACKAGED = Path(__file__).resolve().parent


def _bundled(folder: str, marker: str) -> Path:
    """The repository's ``folder`` (a checkout, an editable install), else the copy a wheel carries."""
    here = REPO / folder
    packaged = PACKAGED / f"_{folder}"
    return here if (here / marker).exists() or not (packaged / marker).exists() else packaged


class Settings(BaseSettings):
    """Where the dashboard binds, what it loads and the limits it enforces."""

    model_config = SettingsConfigDict(env_prefix="MOCDQN_", frozen=True)

    host: str = Field("127.0.0.1", description="interface uvicorn binds to (loopback unless told otherwise)")
    port: int = Field(8000, ge=0, le=65535, description="HTTP port")
    viser_port: int = Field(8081, ge=0, le=65535, description="viser (3-D view) port; 0 picks a free one")
    checkpoints_dir: Path = Field(Path("runs"), description="user checkpoints; POST /api/agents/load paths are relative to it")
    agents_dir: Path = Field(_bundled("agents", "README.md"), description="shipped agents, one checkpoint directory each")
    static_dir: Path = Field(_bundled("static", "index.html"), description="the front end (index.html and ES modules)")
    max_concurrent_runs: int = Field(2, ge=1, description="training runs allowed at once; the next gets 429")
    max_body_bytes: int = Field(1_000_000, ge=1024, description="request bodies above this get 413")
    max_steps: int = Field(2_000_000, ge=1, description="largest training budget a run may ask for")
    cors_origins: list[str] = Field(default_factory=list, description="CORS allowed origins; empty: CORS off")
    warm_up: bool = Field(True, description="at start, compute the page's default view in the background (the "
                                            "first page load then finds it in the caches)")
