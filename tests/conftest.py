"""Fixtures shared by the dashboard's test suites (tests/app, tests/reliability)."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def viser_server():
    """A real viser server on a free loopback port: with a 3-D view, a valid POST /api/view3d is answered
    (without one it is 503 by design)."""
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()
