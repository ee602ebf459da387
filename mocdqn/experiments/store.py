"""Where a sweep keeps its results: one JSON file per run, ``OUT/runs/<run id>.json``, written
atomically, reused only for exactly the spec that made it."""
from __future__ import annotations

import json
from pathlib import Path

from ..io.files import atomic_write_bytes
from .protocols import RunSpec

#: The format of a stored result; a stored result of another version is run again.
RESULT_VERSION = 1


def result_path(out: Path, spec: RunSpec) -> Path:
    return out / "runs" / f"{spec.run_id}.json"


def load_result(out: Path, spec: RunSpec) -> dict | None:
    """The stored result of ``spec``, or None if missing, unreadable or for another spec."""
    path = result_path(out, spec)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("key") != spec.key() or data.get("version") != RESULT_VERSION:
        return None
    return data


def write_result(out: Path, spec: RunSpec, result: dict) -> None:
    """Store ``result`` of ``spec`` atomically (a crash leaves the previous file or none)."""
    path = result_path(out, spec)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, (json.dumps(result) + "\n").encode())


def stored_results(out: Path, experiment: str) -> list[dict]:
    """Every readable result stored under ``OUT/runs/<experiment>``."""
    found = []
    for path in sorted((out / "runs" / experiment).rglob("*.json")):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and data.get("version") == RESULT_VERSION:
            found.append(data)
    return found
