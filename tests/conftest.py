"""Fixtures shared by the dashboard's test suites (tests/app, tests/reliability)."""
from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session")
def viser_server():
    """A real viser server on a free loopback port: with a 3-D view, a valid POST /api/view3d is answered
    (without one it is 503 by design)."""
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


#: Test files that keep both cores busy on their own (process pools, Ray, long training runs). They run
#: one after the other on one xdist worker while the other workers take the rest, file by file: run
#: beside each other they would only slow each other down (Ray, starved, is the first to crawl).
CPU_BOUND = ("tests/test_learning.py", "tests/experiments/test_reproduce_ray.py", "tests/experiments/test_reproduce.py",
             "tests/baselines/test_baselines.py")


def pytest_xdist_auto_num_workers(config):
    """``--numprocesses=auto``: one worker more than the cores (at most 4, ``--maxprocesses``). Many tests
    wait (on a subprocess, a server, a browser) while another one computes, and the extra worker fills
    that time."""
    return (os.cpu_count() or 1) + 1


def pytest_collection_modifyitems(config, items):
    """``--dist loadgroup``: a test file is a group (its module fixtures are built once), the CPU-bound
    files one group together."""
    for item in items:
        path = item.nodeid.split("::")[0]
        item.add_marker(pytest.mark.xdist_group("cpu-bound" if path in CPU_BOUND else path))
