"""The code passes the project's linter (ruff, configured in pyproject.toml: pyflakes, pycodestyle,
import order, bugbear, pyupgrade), so an unused import or a shadowed name fails CI, not review."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _ruff() -> list[str] | None:
    exe = Path(sys.executable).with_name("ruff")
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("ruff")
    return [found] if found else None


def test_ruff_check_passes():
    ruff = _ruff()
    if ruff is None:
        pytest.skip("ruff is not installed (it comes with the dev extra: pip install -e '.[dev]')")
    r = subprocess.run([*ruff, "check", "--no-cache", "mocdqn", "app", "tests", "benchmarks"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
