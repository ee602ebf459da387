"""Training logs as plain files: metrics.jsonl and eval.csv, truncated on resume; a baseline's logs."""
from __future__ import annotations

import json

import pytest

import mocdqn
from mocdqn.evaluation import Evaluation, PolicyScore
from mocdqn.io.metrics import MetricsLogger, read_eval_csv, truncate_logs, write_baseline_logs


def _evaluation(step: int, esr: float, learner: int = 0) -> Evaluation:
    return Evaluation(learner, "product", 15.0, PolicyScore("greedy", esr, (5.0, 3.0), 1),
                      PolicyScore("softmax", esr - 1, (4.0, 4.0), 10), steps=step)


def test_metrics_and_evaluations_land_in_jsonl_and_csv(tmp_path):
    log = MetricsLogger(tmp_path, ["r0", "r1"])
    log.log(100, {"losses/cross_entropy": 0.5, "charts/epsilon": float("nan")})
    log.log_eval(200, [_evaluation(200, 15.0), _evaluation(200, 11.0, learner=1)])
    log.close()
    records = [json.loads(x) for x in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert records[0]["step"] == 100 and records[0]["losses/cross_entropy"] == 0.5
    assert records[0]["charts/epsilon"] is None                       # JSON has no NaN
    assert records[1]["eval/learner0/esr_greedy"] == 15.0 and records[1]["eval/learner0/greedy_return/r1"] == 3.0
    rows = read_eval_csv(tmp_path / "eval.csv")
    assert [(r["step"], r["learner"], r["esr_greedy"], r["fraction_greedy"]) for r in rows] == [
        (200, 0, 15.0, 1.0), (200, 1, 11.0, pytest.approx(11 / 15))]
    assert rows[0]["greedy_return_r0"] == 5.0 and rows[0]["utility"] == "product"


def test_truncation_keeps_what_was_logged_up_to_a_step(tmp_path):
    log = MetricsLogger(tmp_path, ["r0", "r1"])
    for step in (100, 200, 300):
        log.log(step, {"x": step})
        log.log_eval(step, [_evaluation(step, 1.0)])
    log.close()
    (tmp_path / "metrics.jsonl").open("a").write('{"step": 4')         # a line torn by a crash
    wall = truncate_logs(tmp_path, 200)
    assert [json.loads(x)["step"] for x in (tmp_path / "metrics.jsonl").read_text().splitlines()] == [100, 100, 200, 200]
    assert [r["step"] for r in read_eval_csv(tmp_path / "eval.csv")] == [100, 200]
    assert wall >= 0.0
    resumed = MetricsLogger(tmp_path, ["r0", "r1"], append=True, wall_clock_offset=wall)
    resumed.log_eval(300, [_evaluation(300, 2.0)])
    resumed.close()
    assert [r["step"] for r in read_eval_csv(tmp_path / "eval.csv")] == [100, 200, 300]   # one header


def test_a_baseline_run_writes_its_evaluations(tmp_path):
    task = mocdqn.make_task("toy")
    history = [Evaluation(0, "product", 15.0, PolicyScore("greedy", e, (5.0, 3.0), 1), steps=s)
               for s, e in ((500, 11.0), (1000, 15.0))]
    write_baseline_logs(tmp_path, "eupg", task, mocdqn.utility("product"), 1000, 3, history)
    lines = (tmp_path / "eval.csv").read_text().splitlines()
    assert lines[0] == "steps,greedy_esr,optimum,fraction,greedy_return/r0,greedy_return/r1"
    assert lines[2] == "1000,15.0,15.0,1.0,5.0,3.0"
    summary = json.loads((tmp_path / "baseline.json").read_text())
    assert (summary["algorithm"], summary["seed"], summary["steps"]) == ("eupg", 3, 1000)
    assert [e["steps"] for e in summary["evaluations"]] == [500, 1000] and summary["evaluations"][0]["softmax"] is None
