"""`pip install .` (a wheel, not an editable install) serves the dashboard with its front end and the
shipped agents: the wheel is built from this checkout, installed into a folder of its own and run from
elsewhere, with nothing of the checkout on the path."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.timeout(600)

SERVE = r"""
import json, sys
from pathlib import Path
import app, mocdqn
from fastapi.testclient import TestClient
from app.main import create_app
from app.settings import Settings

site = Path(sys.argv[1]).resolve()
settings = Settings(checkpoints_dir=Path(sys.argv[2]), warm_up=False)
out = {"app": app.__file__, "mocdqn": mocdqn.__file__, "static": str(settings.static_dir), "agents_dir": str(settings.agents_dir)}
with TestClient(create_app(settings)) as client:
    page = client.get("/")
    out["index"] = [page.status_code, "views/svgfigure.js" in page.text]
    out["module"] = client.get("/static/js/views/svgfigure.js").status_code
    out["plotly"] = client.get("/vendor/plotly.min.js").status_code
    out["agents"] = sorted(a["id"] for a in client.get("/api/agents").json())
    r = client.post("/api/agents/dst-deadlines/distribution", json={"state": [0, 0], "utility": "dst-debt:debt=20,deadline=17"})
    out["distribution"] = [r.status_code, r.json().get("answered_by")]
print(json.dumps(out))
"""


def test_a_built_wheel_serves_the_dashboard_with_its_front_end_and_shipped_agents(tmp_path):
    # built from a copy: pip builds a local folder in place (build/, *.egg-info), and the other tests run meanwhile
    source = tmp_path / "source"
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(".git", ".venv", "runs", "build", "dist", "*.egg-info", "__pycache__",
                                                               "test-artifacts", ".pytest_cache"))
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", str(source), "--no-deps", "--no-build-isolation",
                            "-w", str(wheels)], capture_output=True, text=True, cwd=tmp_path)
    assert build.returncode == 0, build.stderr
    (wheel,) = wheels.glob("mocdqn-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    shipped = sorted(p.name for p in (REPO / "agents").iterdir() if (p / "config.json").is_file())
    for agent in shipped:
        assert f"app/_agents/{agent}/config.json" in names, agent
    for path in (REPO / "static").rglob("*"):
        if path.is_file():
            assert "app/_static/" + path.relative_to(REPO / "static").as_posix() in names, path
    requires = [line for line in zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("/METADATA"))).decode().splitlines()
                if line.startswith("Requires-Dist: torch")]
    assert requires == ["Requires-Dist: torch>=2.2"], "torch a lower bound; the CPU pin is setup.sh's"

    site = tmp_path / "site"
    install = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)],
                             capture_output=True, text=True, cwd=tmp_path)
    assert install.returncode == 0, install.stderr
    env = {**os.environ, "PYTHONPATH": str(site)}
    env.pop("MOCDQN_AGENTS_DIR", None)
    env.pop("MOCDQN_STATIC_DIR", None)
    run = subprocess.run([sys.executable, "-c", SERVE, str(site), str(tmp_path / "checkpoints")], capture_output=True, text=True,
                         cwd=tmp_path, env=env, timeout=500)
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["app"].startswith(str(site)) and out["mocdqn"].startswith(str(site)), out
    assert out["static"] == str(site / "app" / "_static") and out["agents_dir"] == str(site / "app" / "_agents")
    assert out["index"] == [200, True] and out["module"] == 200 and out["plotly"] == 200
    assert out["agents"] == shipped
    assert out["distribution"] == [200, "learner"]
