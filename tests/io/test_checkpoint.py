"""Checkpoints: JSON + safetensors round trip, atomic writes, clear errors on damaged files."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.io import checkpoint, files
from mocdqn.io.checkpoint import CheckpointError, load, save
from mocdqn.learn.config import default_config
from mocdqn.learn.trainer import Trainer, new_agent


@pytest.fixture()
def trained(tmp_path):
    task = mocdqn.make_task("fruit-tree", objectives=[0, 1])
    cfg = default_config(task.name, hidden=(16,), learning_starts=20, eval_every=10**6)
    agent = new_agent(task, [mocdqn.utility("ggi:w=0.7,0.3")], cfg, seed=1)
    tr = Trainer(agent, 1)
    tr.run(60, evaluate_at_end=False)
    save(agent, tmp_path / "ck", target=tr.target)
    return agent, tmp_path / "ck"


def test_round_trip_restores_everything(trained):
    agent, path = trained
    files = sorted(p.name for p in path.iterdir())
    assert files == ["config.json", "weights-000000060.safetensors"]
    cfg = json.loads((path / "config.json").read_text())
    assert cfg["format"] == "mocdqn-checkpoint" and cfg["version"] == 1
    assert cfg["objective_names"] == ["protein", "carbs"]
    assert cfg["utilities"] == [{"name": "ggi", "params": {"w": [0.7, 0.3]}}]
    assert cfg["steps"] == 60 and cfg["task"]["objectives"] == [0, 1]
    loaded = load(path)
    assert loaded.utility == agent.utility and loaded.support == agent.support
    assert loaded.config == agent.config and loaded.task == agent.task and loaded.steps == 60
    obs = np.array([2, 1])
    a = agent.return_distribution(obs, [0.1, 0.2], 2)
    b = loaded.return_distribution(obs, [0.1, 0.2], 2)
    np.testing.assert_array_equal(a.probs, b.probs)
    assert a.greedy_action == b.greedy_action
    _, target = checkpoint.load_with_target(path)
    assert target is not None


def test_no_pickle_anywhere(trained):
    _, path = trained
    for f in path.iterdir():
        head = f.read_bytes()[:2]
        assert head != b"\x80\x04" and head != b"PK"  # neither a pickle nor a torch zip


def test_newer_save_replaces_the_old_weights_file(trained):
    agent, path = trained
    agent.steps = 61
    save(agent, path)
    assert sorted(p.name for p in path.iterdir()) == ["config.json", "weights-000000061.safetensors"]
    assert load(path).steps == 61


def test_interrupted_save_leaves_the_previous_checkpoint_loadable(trained, monkeypatch):
    agent, path = trained
    before = load(path).return_distribution(np.array([0, 0]), None, 0).probs
    real_replace = os.replace

    def crash_on_config(src, dst):
        if str(dst).endswith("config.json"):
            raise KeyboardInterrupt  # killed between writing the weights and the config
        return real_replace(src, dst)

    agent.steps = 99
    with torch.no_grad():
        for p in agent.network.parameters():
            p.add_(1.0)
    monkeypatch.setattr(files.os, "replace", crash_on_config)
    with pytest.raises(KeyboardInterrupt):
        save(agent, path)
    monkeypatch.undo()
    old = load(path)
    assert old.steps == 60
    np.testing.assert_array_equal(old.return_distribution(np.array([0, 0]), None, 0).probs, before)
    assert not list(path.glob("*.tmp"))
    # the interrupted save's weights are an orphan until the next save, which removes it
    assert (path / "weights-000000099.safetensors").is_file()
    (path / "weights-notes.safetensors").write_bytes(b"a user's file: not save()'s to delete")
    agent.steps = 120
    save(agent, path)
    assert sorted(p.name for p in path.iterdir()) == ["config.json", "weights-000000120.safetensors",
                                                      "weights-notes.safetensors"]
    assert load(path).steps == 120


def test_truncated_weights_name_the_file(trained):
    _, path = trained
    w = next(path.glob("weights-*.safetensors"))
    w.write_bytes(w.read_bytes()[:100])
    with pytest.raises(CheckpointError, match=w.name):
        load(path)


def test_corrupted_weights_without_hash_name_the_file(trained):
    _, path = trained
    cfg = json.loads((path / "config.json").read_text())
    del cfg["weights_sha256"]
    (path / "config.json").write_text(json.dumps(cfg))
    w = next(path.glob("weights-*.safetensors"))
    w.write_bytes(b"garbage" * 10)
    with pytest.raises(CheckpointError, match=w.name):
        load(path)


def test_config_that_does_not_match_the_weights(trained):
    _, path = trained
    cfg = json.loads((path / "config.json").read_text())
    cfg["config"]["hidden"] = [32]
    cfg["network"]["hidden"] = [32]
    (path / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(CheckpointError, match="shape"):
        load(path)


def test_config_claiming_a_larger_network_is_refused_before_it_is_built(trained):
    """Shapes are compared on the meta device: 100 layers of 4096 (6.7 GB) are never allocated."""
    import resource

    _, path = trained
    cfg = json.loads((path / "config.json").read_text())
    cfg["config"]["hidden"] = cfg["network"]["hidden"] = [4096] * 100
    (path / "config.json").write_text(json.dumps(cfg))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(CheckpointError, match="tensors do not match config.json"):
        load(path)
    assert (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak) / 1024 < 500   # MB


def test_newer_format_version_is_refused(trained):
    _, path = trained
    cfg = json.loads((path / "config.json").read_text())
    cfg["version"] = 99
    (path / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(CheckpointError, match="newer"):
        load(path)


@pytest.mark.parametrize("content, match", [("{not json", "not valid JSON"), ('{"format": "other"}', "not a mocdqn"),
                                            ('{"format": "mocdqn-checkpoint", "version": 1}', "missing field")])
def test_bad_config_json(tmp_path, content, match):
    (tmp_path / "config.json").write_text(content)
    with pytest.raises(CheckpointError, match=match):
        load(tmp_path)


def test_missing_directory(tmp_path):
    with pytest.raises(CheckpointError, match="not a checkpoint directory"):
        load(tmp_path / "nope")


def test_weights_name_cannot_escape_the_directory(trained, tmp_path):
    _, path = trained
    cfg = json.loads((path / "config.json").read_text())
    cfg["weights"] = "../../etc/passwd"
    (path / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(CheckpointError, match="missing"):
        load(path)


def test_training_writes_a_timeline_of_start_state_distributions(tmp_path):
    from mocdqn.training import train_run

    task = mocdqn.make_task("toy")
    cfg = default_config("toy", eval_every=200, eval_episodes=1)
    result = train_run(task, ["product"], steps=600, seed=0, config=cfg, out=tmp_path)
    tl = checkpoint.load_timeline(tmp_path)
    assert tl is not None
    assert tl.steps.tolist() == [0, 200, 400, 600]
    assert tl.probs.shape == (4, 1, task.n_actions, result.agent.support.n_total)
    assert tl.state == tuple(task.initial_state()) and tl.t == 0
    np.testing.assert_allclose(tl.probs.sum(-1), 1.0, atol=2e-3)  # float16 storage
    # the last snapshot is the final agent's distribution at the start state
    final = result.agent.return_distribution(task.observation(task.initial_state()), None, 0).probs
    np.testing.assert_allclose(tl.probs[-1, 0], final, atol=1e-3)
    # training changed the distribution: the first and last snapshots differ
    assert np.abs(tl.probs[0] - tl.probs[-1]).sum() > 0.1


def test_timeline_absent_or_corrupt(tmp_path):
    assert checkpoint.load_timeline(tmp_path) is None
    (tmp_path / checkpoint.TIMELINE_NAME).write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json")
    with pytest.raises(CheckpointError, match="timeline.safetensors"):
        checkpoint.load_timeline(tmp_path)
