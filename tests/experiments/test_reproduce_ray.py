"""The Ray backend: a two-run sweep on a local Ray instance gives the same result files as the local backend."""
from __future__ import annotations

import json

import ray  # the dev extra installs it: this test must run, not skip

from mocdqn.experiments.protocols import RunSpec
from mocdqn.experiments.report import report
from mocdqn.experiments.runner import run_sweep
from mocdqn.experiments.store import result_path


def _content(path):
    """A stored result without what differs between any two executions (wall-clock)."""
    data = json.loads(path.read_text())
    data.pop("wall_s")
    return data


def test_ray_sweep_matches_the_local_sweep(tmp_path):
    specs = [RunSpec("fig3a", "mo-cdqn", "toy", ("product",), 150, 0, 50, 10),
             RunSpec("fig3a", "nsw-q", "toy", ("product",), 150, 0, 50, 10)]
    local = run_sweep(specs, tmp_path / "local", jobs=2, backend="local")
    assert not ray.is_initialized()
    remote = run_sweep(specs, tmp_path / "ray", jobs=2, backend="ray")
    for out in (tmp_path / "local", tmp_path / "ray"):
        report(specs, out)
    assert not ray.is_initialized()  # the sweep started its own instance and shut it down
    assert sorted(local.executed) == sorted(remote.executed) == sorted(s.run_id for s in specs)
    assert not local.failed and not remote.failed

    def files(root):
        return sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())

    assert files(tmp_path / "local") == files(tmp_path / "ray")
    for s in specs:  # seeded runs on one torch thread: the same numbers wherever they ran
        assert _content(result_path(tmp_path / "local", s)) == _content(result_path(tmp_path / "ray", s))
    assert (tmp_path / "ray" / "fig3a" / "curves.csv").read_text() == (tmp_path / "local" / "fig3a" / "curves.csv").read_text()


def test_a_drained_ray_sweep_finishes_the_runs_in_flight_and_starts_no_more(tmp_path):
    import threading

    specs = [RunSpec("fig3a", "nsw-q", "toy", ("product",), 50, seed, 50, 5) for seed in range(5)]
    drain = threading.Event()
    rep = run_sweep(specs, tmp_path, jobs=2, backend="ray", drain=drain,
                    on_result=lambda spec, res: drain.set())          # drain once the first run is stored
    assert not ray.is_initialized()
    # the first run and the one in flight beside it; nothing after
    assert 1 <= len(rep.executed) <= 2 and not rep.failed
    assert sorted(rep.executed + rep.not_started) == sorted(s.run_id for s in specs)
    again = run_sweep(specs, tmp_path, jobs=2, backend="ray")
    assert sorted(again.executed) == sorted(rep.not_started) and again.not_started == []
