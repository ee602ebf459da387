"""The overlapped targets computed in a second process (mocdqn.learn.target_worker) are the thread's, bit for bit."""
from __future__ import annotations

import multiprocessing as mp

import pytest
import torch

import mocdqn
from mocdqn.learn import target_worker
from mocdqn.learn.trainer import Trainer, new_agent


def _weights(net):
    return torch.cat([p.detach().reshape(-1) for p in net.parameters()])


def _trainer(mode: str, env: str = "deep-sea-treasure", utilities=("dst-debt:debt=20,deadline=19",),
             conditioning=None, **config) -> Trainer:
    task = mocdqn.make_task(env)
    cfg = mocdqn.default_config(task.name, hidden=(32, 16), learning_starts=100, eval_every=10**6,
                                targets_process=mode, **config)
    return Trainer(new_agent(task, [] if conditioning else list(utilities), cfg, seed=3,
                             conditioning=conditioning), seed=3)


@pytest.mark.parametrize("case", [
    dict(),
    dict(utilities=("dst-debt:debt=20,deadline=17", "dst-debt:debt=20,deadline=19"), bootstrap_from="all"),
    dict(conditioning="dst-debt:debt=5..23.7,deadline=10..25", time_features="thermometer"),
    dict(env="fruit-tree", utilities=("product", "ggi")),
], ids=["dst", "family-gpi", "conditioned", "fruit-tree"])
def test_training_with_the_process_equals_training_with_the_thread(case):
    """The same run with its targets computed in a second process and in a second thread gives
    bit-identical online and target networks, and the process really computed them."""
    runs = {}
    for mode in ("on", "off"):
        tr = _trainer(mode, **case)
        try:
            tr.start_target_process(wait=True)
            tr.run(600, evaluate_at_end=False)
            runs[mode] = (_weights(tr.agent.network), _weights(tr.target), tr.overlap_mode, tr._worker_checked)
        finally:
            tr.close()
    assert runs["on"][2:] == ("process", True)
    assert runs["off"][2] == "thread"
    assert torch.equal(runs["on"][0], runs["off"][0])
    assert torch.equal(runs["on"][1], runs["off"][1])


def test_auto_uses_the_process_for_long_runs_only(monkeypatch):
    tr = _trainer("auto")
    try:
        tr.run(300, evaluate_at_end=False)
        assert tr.overlap_mode == "thread"           # 300 steps: not worth a process
        monkeypatch.setattr(target_worker, "AUTO_MIN_STEPS", 200)
        tr.run(300, start=300, evaluate_at_end=False)
        assert tr.overlap_mode == "process"
    finally:
        tr.close()
    assert tr.overlap_mode == "thread"


def test_a_process_that_rebuilds_another_agent_is_refused(monkeypatch):
    """The first batch is checked: a process whose agent answers differently is stopped; under "auto"
    training goes on with the thread (the same numbers as without it), under "on" it is an error."""
    real = target_worker.describe

    def wrong(agent):
        desc = real(agent)
        desc["utilities"] = [{**desc["utilities"][0], "params": {**desc["utilities"][0]["params"], "debt": 10.0}}]
        return desc

    monkeypatch.setattr(target_worker, "describe", wrong)
    monkeypatch.setattr(target_worker, "AUTO_MIN_STEPS", 0)
    auto, off = _trainer("auto"), _trainer("off")
    try:
        auto.start_target_process(10**6, wait=True)
        auto.run(400, evaluate_at_end=False)
        off.run(400, evaluate_at_end=False)
        assert auto.overlap_mode == "thread"
        assert torch.equal(_weights(auto.agent.network), _weights(off.agent.network))
    finally:
        auto.close()
        off.close()
    on = _trainer("on")
    try:
        on.start_target_process(wait=True)
        with pytest.raises(RuntimeError, match="other targets"):
            on.run(400, evaluate_at_end=False)
    finally:
        on.close()


def test_a_process_that_dies_is_replaced_by_the_thread_or_reported():
    for mode in ("auto", "on"):
        tr = _trainer(mode)
        try:
            tr.start_target_process(10**6, wait=True)
            tr.run(200, evaluate_at_end=False)
            tr._worker._proc.kill()
            tr._worker._proc.wait()
            if mode == "on":
                with pytest.raises(RuntimeError, match="exited"):
                    for _ in range(3):
                        tr.update_overlapped(200)
            else:
                for _ in range(3):
                    tr.update_overlapped(200)
                assert tr.overlap_mode == "thread"
        finally:
            tr.close()


def test_close_ends_the_process_and_leaves_no_shared_file():
    tr = _trainer("on")
    tr.run(200, evaluate_at_end=False)
    worker = tr._worker
    assert worker.ready(wait=True)
    proc, path = worker._proc, worker._path
    assert not path.exists()                         # unlinked once both processes mapped it
    tr.close()
    assert proc.poll() is not None
    # the target network is still usable (its parameters stay in the mapping, now private to us)
    tr.update(tr.sample(200))


def _train_in_daemon(queue) -> None:
    tr = _trainer("on")
    try:
        tr.run(300, evaluate_at_end=False)
        queue.put(tr.overlap_mode)
    finally:
        tr.close()


def test_the_process_starts_inside_a_daemonic_process():
    """A dashboard run trains inside a daemonic multiprocessing process, which may not have
    multiprocessing children: the targets' process is a plain subprocess, so it starts there too."""
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_train_in_daemon, args=(q,), daemon=True)
    p.start()
    try:
        assert q.get(timeout=120) == "process"
    finally:
        p.join(timeout=30)
    assert p.exitcode == 0


def test_config_refuses_an_unknown_mode():
    with pytest.raises(Exception, match="targets_process"):
        mocdqn.default_config("deep-sea-treasure", targets_process="sometimes")
