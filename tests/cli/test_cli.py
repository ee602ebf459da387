"""The command line: commands work, bad input is one line naming the parameter (exit 2), Ctrl-C is safe."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import mocdqn
from mocdqn.cli import main

MOCDQN = [sys.executable, "-m", "mocdqn.cli"]


def run_main(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["optimum", "pong", "--utility", "product"], "env"),
        (["optimum", "dst", "--map", "atlantis", "--utility", "product"], "map"),
        (["optimum", "toy", "--utility", "produkt"], "utility"),
        (["optimum", "toy", "--utility", "expr:r0 *"], "expr"),
        (["optimum", "toy", "--utility", "expr:__import__('os')"], "__import__"),
        (["optimum", "toy", "--utility", "expr:r0.real"], "attribute"),
        (["optimum", "toy", "--utility", "expr:9**9**9"], "exponent"),
        (["optimum", "fruit-tree", "--objectives", "0,9", "--utility", "product"], "objectives"),
        (["optimum", "toy", "--gamma", "1.5", "--utility", "product"], "gamma"),
        (["train", "toy", "--utility", "product", "--steps", "10", "--out", "X", "--n-atoms", "1,12"], "n_atoms"),
        (["train", "toy", "--utility", "product", "--steps", "10", "--out", "X", "--v-min", "5,0", "--v-max", "5,11"], "v_min"),
        (["train", "toy", "--utility", "product", "--steps", "0", "--out", "X"], "steps"),
        (["train", "dst", "--utility", "product", "--steps", "10", "--out", "X", "--atoms", "gold=0,1"], "atoms"),
        (["train", "dst", "--utility", "product", "--steps", "10", "--out", "X", "--atoms", "treasure"], "atoms"),
        (["train", "dst", "--utility", "product", "--steps", "10", "--out", "X", "--atoms", "0=3,1"], "strictly increasing"),
        (["train", "dst", "--utility", "product", "--steps", "10", "--out", "X", "--atoms", "0=1,2", "--atoms", "treasure=1,3"], "twice"),
        (["train", "toy", "--utility", "product", "--steps", "-5", "--out", "X"], "steps"),
        (["train", "toy", "--utility", "product", "--steps", "10", "--out", "X", "--tau", "2"], "tau"),
        (["train", "toy", "--utility", "product", "--steps", "10", "--out", "X", "--utility", "max", "--algo", "mo-cdqn"], "utility"),
        (["train", "dst", "--family", "dst-debt:deadline=19..15", "--steps", "10", "--out", "X"], "deadline"),
        (["train", "dst", "--steps", "10", "--out", "X"], "utility"),
        (["train", "toy", "--utility", "product", "--steps", "10", "--out", "X", "--time-features", "cubic"], "time_features"),
        (["train", "dst", "--condition", "dst-debt:debt=5..23.7/2", "--steps", "10", "--out", "X"], "sweep"),
        (["train", "dst", "--condition", "dst-debt:debt=20", "--steps", "10", "--out", "X"], "no parameter has a range"),
        (["train", "dst", "--condition", "dst-debt:debt=5..20", "--utility", "product", "--steps", "10", "--out", "X"], "condition"),
        (["train", "dst", "--condition", "dst-debt:debt=5..20", "--algo", "distributed", "--steps", "10", "--out", "X"], "algo"),
    ],
)
def test_bad_input_is_one_line_naming_the_parameter(capsys, tmp_path, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(capsys, *argv)
    assert code == 2
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1, err
    assert needle in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "X").exists()


def test_console_script_exit_status_and_no_traceback(tmp_path):
    proc = subprocess.run([*MOCDQN, "optimum", "dst", "--map", "nowhere", "--utility", "product"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "map" in proc.stderr and "Traceback" not in proc.stderr


def test_optimum_json_and_text(capsys):
    code, out, _ = run_main(capsys, "optimum", "dst", "--utility", "dst-debt:debt=20,deadline=17", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["value"] == pytest.approx(2.4, abs=1e-5)
    assert data["objective_names"] == ["treasure", "time"]
    assert data["final_return"] == pytest.approx([22.4, -17], abs=1e-5)
    code, out, _ = run_main(capsys, "optimum", "toy", "--utility", "product")
    assert code == 0 and "exact ESR optimum: 15" in out and "optimal first action: a0" in out


def test_train_evaluate_inspect_figure2(capsys, tmp_path):
    out_dir = tmp_path / "toy"
    code, out, _ = run_main(capsys, "train", "toy", "--utility", "product", "--steps", "300", "--seed", "1",
                            "--out", str(out_dir), "--no-progress", "--eval-every", "150", "--eval-episodes", "4")
    assert code == 0, out
    assert (out_dir / "config.json").exists() and (out_dir / "eval.csv").exists() and (out_dir / "metrics.jsonl").exists()
    rows = (out_dir / "eval.csv").read_text().splitlines()
    assert rows[0].startswith("step,learner,utility,esr_greedy") and rows[0].endswith("greedy_return_r0,greedy_return_r1")
    assert [r.split(",")[0] for r in rows[1:]] == ["150", "300"]
    assert json.loads((out_dir / "config.json").read_text())["config"]["eval_every"] == 150

    code, out, _ = run_main(capsys, "evaluate", str(out_dir), "--episodes", "5", "--json")
    data = json.loads(out)
    assert code == 0 and data["steps"] == 300 and data["evaluations"][0]["optimum"] == pytest.approx(15.0)

    code, out, _ = run_main(capsys, "inspect", str(out_dir), "--state", "0", "--json")
    data = json.loads(out)
    assert code == 0 and len(data["actions"]) == 2 and len(data["probs"][0]) == 144
    assert data["greedy_action"] in (0, 1) and data["accrued_source"] == "greedy path"

    code, out, _ = run_main(capsys, "inspect", str(out_dir), "--state", "2", "--accrued", "1,1", "--t", "1")
    assert code == 0 and "ESR-greedy" in out and "accrued (1, 1) (given)" in out

    # --truth: the toy's s0 by hand (a0 -> (5, 3); a1 -> (11, 1) or (1, 11)), and the TV of each
    code, out, _ = run_main(capsys, "inspect", str(out_dir), "--state", "0", "--truth", "--json")
    data = json.loads(out)
    assert code == 0 and data["truth"][0]["points"] == [[5.0, 3.0]] and data["truth"][0]["probs"] == [1.0]
    assert sorted(map(tuple, data["truth"][1]["points"])) == [(1.0, 11.0), (11.0, 1.0)]
    grid = [0.0] * 144
    grid[5 * 12 + 3] = 1.0
    assert data["truth"][0]["tv"] == pytest.approx(0.5 * sum(abs(p - q) for p, q in zip(data["probs"][0], grid)), abs=1e-9)
    code, out, _ = run_main(capsys, "inspect", str(out_dir), "--state", "0", "--truth")
    assert code == 0 and out.count("total variation") == 2 and "true: (5, 3): 1.000" in out

    code, _, err = run_main(capsys, "inspect", str(out_dir), "--state", "9")
    assert code == 2 and "state" in err

    png = tmp_path / "fig2.png"
    code, _, _ = run_main(capsys, "figure2", str(out_dir), "--out", str(png))
    assert code == 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ctrl_c_during_training_leaves_a_loadable_checkpoint(tmp_path):
    out_dir = tmp_path / "ft"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([*MOCDQN, "train", "fruit-tree", "--utility", "product", "--steps", "200000",
                             "--out", str(out_dir), "--no-progress", "--eval-every", "200", "--eval-episodes", "1",
                             "--hidden", "16", "--learning-starts", "50"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.time() + 120
        while not (out_dir / "config.json").exists():
            assert time.time() < deadline and proc.poll() is None, proc.stderr.read() if proc.poll() is not None else "timeout"
            time.sleep(0.2)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    agent = mocdqn.load(out_dir)
    assert 0 < agent.steps < 200000
    assert not list(Path(out_dir).glob("*.tmp"))


def test_second_ctrl_c_quits_at_once_and_keeps_the_last_checkpoint(tmp_path):
    out_dir = tmp_path / "ft2"
    proc = subprocess.Popen([*MOCDQN, "train", "fruit-tree", "--utility", "product", "--steps", "200000",
                             "--out", str(out_dir), "--no-progress", "--eval-every", "200", "--eval-episodes", "1",
                             "--hidden", "16", "--learning-starts", "50"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not (out_dir / "config.json").exists():
            assert time.time() < deadline and proc.poll() is None
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    assert mocdqn.load(out_dir).steps > 0


def test_train_a_family_as_distributed(capsys, tmp_path):
    out_dir = tmp_path / "fam"
    code, out, _ = run_main(capsys, "train", "dst", "--family", "dst-debt:debt=20,deadline=15..19", "--steps", "120",
                            "--out", str(out_dir), "--no-progress", "--hidden", "8", "--learning-starts", "50",
                            "--eval-episodes", "1")
    assert code == 0, out
    assert out.count("learner ") == 5
    agent = mocdqn.load(out_dir)
    assert agent.algorithm == "distributed"
    assert [u.params["deadline"] for u in agent.utilities] == [15, 16, 17, 18, 19]
    rows = (out_dir / "eval.csv").read_text().splitlines()[1:]
    assert [r.split(",")[1] for r in rows] == ["0", "1", "2", "3", "4"]


def test_train_evaluate_and_inspect_a_conditioned_agent(capsys, tmp_path):
    out_dir = tmp_path / "cond"
    code, out, _ = run_main(capsys, "train", "dst", "--condition", "dst-debt:debt=5..23.7,deadline=10..25", "--steps", "120",
                            "--out", str(out_dir), "--no-progress", "--hidden", "8", "--learning-starts", "50",
                            "--eval-episodes", "1")
    assert code == 0, out
    assert "conditioned on dst-debt:debt=5..23.7,deadline=10..25" in out and out.count("\nprobe ") == 9
    agent = mocdqn.load(out_dir)
    assert agent.algorithm == "conditioned" and agent.conditioning.spec == "dst-debt:debt=5..23.7,deadline=10..25"
    code, out, _ = run_main(capsys, "evaluate", str(out_dir), "--episodes", "1", "--utility", "dst-debt:debt=20,deadline=16")
    assert code == 0 and "utility 0 [dst-debt:debt=20,deadline=16," in out
    code, out, _ = run_main(capsys, "inspect", str(out_dir), "--state", "0,0", "--utility", "dst-debt:debt=20,deadline=16")
    assert code == 0 and "(conditioned)" in out
    code, out, _ = run_main(capsys, "inspect", str(out_dir), "--state", "0,0", "--utility", "dst-debt:debt=30,deadline=16")
    assert code == 0 and "(nearest-conditioned)" in out


def test_export_drops_the_target_network_and_keeps_the_agent(capsys, tmp_path):
    import numpy as np
    from safetensors.torch import load_file

    src, out = tmp_path / "run", tmp_path / "ship"
    code, _, _ = run_main(capsys, "train", "toy", "--utility", "product", "--steps", "300", "--out", str(src),
                          "--eval-every", "100")
    assert code == 0
    code, text, _ = run_main(capsys, "export", str(src), str(out))
    assert code == 0 and "1 learner(s)" in text
    weights = [f for f in out.iterdir() if f.name.startswith("weights-")]
    assert len(weights) == 1
    names = load_file(weights[0]).keys()
    assert names and all(k.startswith("online.") for k in names)
    assert (out / "timeline.safetensors").is_file() and (out / "eval.csv").is_file()
    a, b = mocdqn.load(src), mocdqn.load(out)
    obs = a.task.observation(a.task.initial_state())
    np.testing.assert_array_equal(a.return_distribution(obs).probs, b.return_distribution(obs).probs)
    assert b.steps == a.steps == 300
    # refusing to overwrite another checkpoint
    code, _, err = run_main(capsys, "export", str(src), str(out))
    assert code == 2 and "out:" in err


def test_train_a_baseline_through_the_cli(capsys, tmp_path):
    """--algo nsw-q: same environments, utilities and evaluation against the exact optimum; on the
    toy NSW-Q-learning optimises the welfare of the expected return and ends on a1 (ESR 11 of 15)."""
    code, text, _ = run_main(capsys, "train", "toy", "--utility", "product", "--algo", "nsw-q", "--steps", "2000",
                             "--eval-every", "500", "--out", str(tmp_path))
    assert code == 0
    rows = (tmp_path / "eval.csv").read_text().splitlines()
    assert rows[0] == "steps,greedy_esr,optimum,fraction,greedy_return/r0,greedy_return/r1"
    assert [r.split(",")[0] for r in rows[1:]] == ["500", "1000", "1500", "2000"]
    summary = json.loads((tmp_path / "baseline.json").read_text())
    assert summary["algorithm"] == "nsw-q" and summary["evaluations"][-1]["greedy"]["esr"] == pytest.approx(11.0)
    assert "fraction 0.7333" in text
    code, _, err = run_main(capsys, "train", "toy", "--utility", "product", "--utility", "max", "--algo", "eupg",
                            "--steps", "10", "--out", str(tmp_path / "x"))
    assert code == 2 and "algo: eupg trains one utility, got 2" in err


def test_output_into_a_closed_pipe_ends_quietly():
    """`mocdqn reproduce all --list | head -1`: the reader has gone; no traceback, exit 0."""
    read_end, write_end = os.pipe()
    os.close(read_end)                      # every write now fails with EPIPE
    proc = subprocess.Popen([sys.executable, "-m", "mocdqn.cli", "reproduce", "all", "--list"],
                            stdout=write_end, stderr=subprocess.PIPE)
    os.close(write_end)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and b"Traceback" not in err and b"BrokenPipe" not in err, err.decode()


def test_train_help_shows_every_hyper_parameters_default(capsys):
    """`mocdqn train --help` gives each hyper-parameter's default and the environments' own where they differ."""
    from mocdqn.learn.config import Config

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    import re

    out = " ".join(capsys.readouterr().out.split())          # argparse wraps lines
    options = out[out.index("hyper-parameters ("):]
    for name in Config.__pydantic_fields__:
        flag = "--" + name.replace("_", "-")
        at = re.search(re.escape(flag) + r"[ ,]", options).start()
        start = at + len(flag) + 1
        if options.startswith(", --no-", at + len(flag)):    # a boolean's two spellings
            start = options.index("--no-", at) + len(flag) + 3
        following = options[at:options.find(" --", start)]
        assert "Default: " in following, flag
    assert "Default: 0.0005 (deep-sea-treasure 0.001, toy 0.001)" in out.replace("- ", "-")


def test_train_on_given_atoms_keeps_each_treasure_on_an_atom(capsys, tmp_path):
    out_dir = tmp_path / "dst"
    treasures = "0,0.7,8.2,11.5,14,15.1,16.1,19.6,20.3,22.4,23.7"
    code, out, _ = run_main(capsys, "train", "dst", "--utility", "dst-debt:debt=19.3,deadline=25", "--steps", "200",
                            "--out", str(out_dir), "--no-progress", "--atoms", f"treasure={treasures}")
    assert code == 0, out
    agent = mocdqn.load(out_dir)
    assert agent.support.axis(0).tolist() == [float(x) for x in treasures.split(",")]
    assert agent.support.n_atoms == (11, 51) and agent.support.values[1] is None


def test_train_and_optimum_on_a_gymnasium_id(capsys, tmp_path):
    """A registered id of one of the paper's environments names its task (and map); one without an exact
    model trains without it (tests/envs/test_generic.py), and the commands that need the model say so in one line."""
    out_dir = tmp_path / "concave"
    code, out, _ = run_main(capsys, "train", "deep-sea-treasure-concave-v0", "--utility", "dst-debt:debt=20,deadline=19",
                            "--steps", "120", "--out", str(out_dir), "--no-progress", "--hidden", "8", "--learning-starts", "50",
                            "--eval-episodes", "1")
    assert code == 0, out
    agent = mocdqn.load(out_dir)
    assert (agent.task.name, agent.task.map) == ("deep-sea-treasure", "concave")
    code, out, err = run_main(capsys, "optimum", "fruit-tree-v0", "--utility", "product")
    assert code == 0 and out.strip(), err
    code, out, err = run_main(capsys, "optimum", "resource-gathering-v0", "--utility", "product")
    assert code != 0
    assert "error: transitions: resource-gathering-v0 has no exact model in mocdqn" in err and err.count("\n") == 1
