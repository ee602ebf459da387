"""Resuming training: `mocdqn train --resume` continues a run from its last checkpoint."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.cli import main as cli_main
from mocdqn.io.checkpoint import CheckpointError, load_timeline, load_trainer_state, load_with_target, save
from mocdqn.learn.replay import PrioritizedReplayBuffer, ReplayBuffer
from mocdqn.learn.trainer import Trainer, new_agent
from mocdqn.training import ResumeError, train_run

DEADLINES = ["dst-debt:debt=20,deadline=17", "dst-debt:debt=20,deadline=19"]


@pytest.mark.parametrize("kind", [ReplayBuffer, PrioritizedReplayBuffer])
def test_replay_state_round_trips_rows_counters_and_priorities(kind):
    rng = np.random.default_rng(0)
    a = kind(50, (2,), 2, horizon=30)
    for i in range(70):  # wraps around
        a.add(rng.random(2), rng.random(2), i % 30, i % 4, rng.random(2), rng.random(2), i % 7 == 0)
    if kind is PrioritizedReplayBuffer:
        a.update_priorities(np.arange(10), rng.random(10) * 5)
    a.mark_cut()
    arrays, meta = a.state()
    b = kind(50, (2,), 2, horizon=30)
    b.load_state(arrays, json.loads(json.dumps(meta)))
    assert (b.size, b.position) == (a.size, a.position) and b.cut[a.position - 1]
    for k in ReplayBuffer._ARRAYS:
        np.testing.assert_array_equal(getattr(b, k), getattr(a, k), err_msg=k)
    if kind is PrioritizedReplayBuffer:
        np.testing.assert_allclose(b.tree, a.tree)
        ia, wa = a.draw(16, np.random.default_rng(1), 0.5)
        ib, wb = b.draw(16, np.random.default_rng(1), 0.5)
        np.testing.assert_array_equal(ia, ib)
        np.testing.assert_array_equal(wa, wb)
    with pytest.raises(ValueError, match="capacity"):
        kind(60, (2,), 2, horizon=30).load_state(arrays, meta)
    with pytest.raises(ValueError, match="replay.obs"):
        b.load_state({**arrays, "replay.obs": arrays["replay.obs"][:3]}, meta)


@pytest.mark.parametrize("prioritized", [0.0, 0.6])
def test_a_restored_trainer_updates_exactly_as_the_original(tmp_path, prioritized):
    """Optimiser moments, target network, replay and the sampling RNG all come back: the same
    next batches and bit-identical parameters after further updates."""
    task = mocdqn.make_task("dst")
    cfg = mocdqn.default_config(task.name, n_step=3, learning_starts=50, prioritized_replay=prioritized)
    a = Trainer(new_agent(task, DEADLINES, cfg, seed=0), seed=0)
    a.run(300, evaluate_at_end=False)
    a.total_steps = 300
    save(a.agent, tmp_path, target=a.target, trainer_state=a.state())

    agent, target = load_with_target(tmp_path)
    b = Trainer(agent, seed=0)
    b.target.load_state_dict(target.state_dict())
    b.load_state(*load_trainer_state(tmp_path), step=300)
    b.total_steps = 300
    # the resumed run starts a new episode: the seam is marked for the multi-step chains
    assert b.replay.cut[(b.replay.position - 1) % b.replay.capacity] and not a.replay.cut.any()
    for _ in range(4):
        ba, bb = a.sample(300), b.sample(300)
        np.testing.assert_array_equal(ba.indices, bb.indices)
        a.update(ba)
        b.update(bb)
    for pa, pb in zip(list(a.agent.network.parameters()) + list(a.target.parameters()),
                      list(b.agent.network.parameters()) + list(b.target.parameters())):
        assert torch.equal(pa, pb)
    assert b.gradient_steps == a.gradient_steps and b.episodes == a.episodes


def _eval_steps(directory) -> list[int]:
    with open(directory / "eval.csv", newline="") as f:
        return [int(r["step"]) for r in csv.DictReader(f)]


def test_resume_continues_the_run_its_schedules_and_its_logs(tmp_path):
    task = mocdqn.make_task("toy")
    cfg = mocdqn.default_config("toy")
    first = train_run(task, ["product"], steps=500, seed=3, config=cfg, out=tmp_path, resumable=True)
    assert first.agent.steps == 500 and (tmp_path / "config.json").is_file()
    # a crash after an evaluation was logged but before its checkpoint was written
    with open(tmp_path / "eval.csv", "a") as f:
        f.write("600,0,product,1,1,15,0.1,0.1,9.0,1,1\n")
    with open(tmp_path / "metrics.jsonl", "a") as f:
        f.write('{"step": 600, "wall_clock_s": 9.0}\n{"step": 7')   # and a torn last line
    calls = []
    second = train_run(task, ["product"], steps=1000, seed=3, config=cfg, out=tmp_path, resume=True,
                       on_eval=lambda step, evals: calls.append(step))
    assert second.agent.steps == 1000 and calls == [750, 1000]
    assert _eval_steps(tmp_path) == [250, 500, 750, 1000]
    records = [json.loads(x) for x in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    steps = [r["step"] for r in records]
    assert 600 not in steps and steps == sorted(steps)
    walls = [r["wall_clock_s"] for r in records]
    assert walls == sorted(walls), "the resumed logs continue the wall-clock"
    assert list(load_timeline(tmp_path).steps) == [0, 250, 500, 750, 1000]
    # the step size kept decaying over the whole budget, not over the resumed part
    trainer_lr = load_trainer_state(tmp_path)[1]["optimizer_param_groups"][0]["lr"]
    assert trainer_lr == pytest.approx(cfg.learning_rate + 1.0 * (cfg.learning_rate_end - cfg.learning_rate))
    # the resumed agent still knows the toy's optimum (15, first action a0)
    assert second.evaluations[0].greedy.esr == pytest.approx(15.0)


def test_resume_without_a_checkpoint_starts_the_run(tmp_path):
    task = mocdqn.make_task("toy")
    res = train_run(task, ["product"], steps=300, seed=0, out=tmp_path / "new", resume=True)
    assert res.agent.steps == 300
    assert load_trainer_state(tmp_path / "new")[1]["episodes"] > 0


def test_resume_refuses_another_run_or_a_spent_budget_naming_what_differs(tmp_path):
    task = mocdqn.make_task("toy")
    train_run(task, ["product"], steps=300, seed=0, out=tmp_path, resumable=True)
    with pytest.raises(ResumeError, match="another seed"):
        train_run(task, ["product"], steps=600, seed=1, out=tmp_path, resume=True)
    with pytest.raises(ResumeError, match="another utilities"):
        train_run(task, ["max"], steps=600, seed=0, out=tmp_path, resume=True)
    with pytest.raises(ResumeError, match="another config"):
        train_run(task, ["product"], steps=600, seed=0, out=tmp_path, resume=True,
                  config=mocdqn.default_config("toy", batch_size=32))
    with pytest.raises(ResumeError, match="steps: .* already at 300"):
        train_run(task, ["product"], steps=300, seed=0, out=tmp_path, resume=True)


def test_a_checkpoint_without_or_with_a_damaged_trainer_state_is_a_clear_error(tmp_path):
    task = mocdqn.make_task("toy")
    res = train_run(task, ["product"], steps=300, seed=0, out=tmp_path / "run", resumable=True)
    save(res.agent, tmp_path / "export")  # an export or a dashboard save keeps no trainer state
    with pytest.raises(CheckpointError, match="no trainer state"):
        train_run(task, ["product"], steps=600, seed=0, out=tmp_path / "export", resume=True)
    name = json.loads((tmp_path / "run" / "config.json").read_text())["trainer"]["file"]
    blob = bytearray((tmp_path / "run" / name).read_bytes())
    blob[-5] ^= 0xFF
    (tmp_path / "run" / name).write_bytes(bytes(blob))
    with pytest.raises(CheckpointError, match="SHA-256"):
        train_run(task, ["product"], steps=600, seed=0, out=tmp_path / "run", resume=True)


def test_saving_without_trainer_state_drops_the_old_one(tmp_path):
    task = mocdqn.make_task("toy")
    res = train_run(task, ["product"], steps=300, seed=0, out=tmp_path, resumable=True)
    assert list(tmp_path.glob("trainer-*.safetensors"))
    save(res.agent, tmp_path)
    assert not list(tmp_path.glob("trainer-*.safetensors"))
    assert "trainer" not in json.loads((tmp_path / "config.json").read_text())


def test_cli_train_resume(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "toy", "--utility", "product", "--seed", "0", "--out", str(out), "--no-progress"]
    assert cli_main(args + ["--steps", "300"]) == 0
    assert cli_main(args + ["--steps", "600", "--resume"]) == 0
    assert "checkpoint: " in capsys.readouterr().out and mocdqn.load(out).steps == 600
    assert cli_main(args + ["--steps", "500", "--resume"]) == 2
    assert "steps: the run" in capsys.readouterr().err
    # training again into a run's directory without saying what to do with it loses nothing
    before = (out / "config.json").read_bytes()
    assert cli_main(args + ["--steps", "300"]) == 2
    assert "already holds a checkpoint; --resume continues" in capsys.readouterr().err
    assert (out / "config.json").read_bytes() == before and mocdqn.load(out).steps == 600
    assert cli_main(args + ["--steps", "300", "--resume", "--overwrite"]) == 2
    assert cli_main(args + ["--steps", "300", "--overwrite"]) == 0
    assert mocdqn.load(out).steps == 300
    assert cli_main(["train", "toy", "--utility", "product", "--steps", "100", "--algo", "eupg", "--resume",
                     "--out", str(tmp_path / "b")]) == 2
    assert "resume: --algo eupg" in capsys.readouterr().err
