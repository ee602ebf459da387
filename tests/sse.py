"""Server-sent events as the dashboard's `GET /api/runs/{id}/events` writes them, parsed for the tests."""
from __future__ import annotations

import json


def parse_sse(text: str) -> list[tuple[str, dict]]:
    """``event: <kind>`` / ``data: <json>`` blocks -> ``[(kind, data)]`` in order."""
    events = []
    for block in text.strip().split("\n\n"):
        kind = data = None
        for line in block.splitlines():
            if line.startswith("event: "):
                kind = line[len("event: "):]
            elif line.startswith("data: "):
                data = json.loads(line[len("data: "):])
        if kind:
            events.append((kind, data))
    return events
