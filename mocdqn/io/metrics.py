"""Training logs as plain local files (no account, no service), TensorBoard on request.

- ``metrics.jsonl``: one JSON object a line, CleanRL-style namespaced keys
  (``losses/cross_entropy``, ``charts/epsilon``, ``eval/esr_greedy`` ...).
- ``eval.csv``: one row per evaluation and learner: step, learner, utility, ESR of the
  greedy and the softmax policy, the exact optimum, fractions of it, and the greedy
  policy's mean return per objective under the objective's name.
"""
from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..evaluation import Evaluation
from .files import atomic_write_bytes


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def truncate_logs(directory: str | Path, step: int) -> float:
    """Drop the rows of ``metrics.jsonl`` and ``eval.csv`` logged after ``step`` (a resumed run
    redoes them); returns the last kept wall-clock, which the resumed logs continue from."""
    directory = Path(directory)
    wall = 0.0
    path = directory / "metrics.jsonl"
    if path.is_file():
        kept = []
        for line in path.read_text().splitlines():
            try:
                record = json.loads(line)
                if int(record["step"]) > step:
                    continue
                wall = max(wall, float(record.get("wall_clock_s") or 0.0))
            except (ValueError, KeyError, TypeError):
                continue  # a line torn by a crash
            kept.append(line)
        atomic_write_bytes(path, "".join(f"{x}\n" for x in kept).encode())
    path = directory / "eval.csv"
    if path.is_file():
        lines = path.read_text().splitlines()
        kept = lines[:1]
        for line in lines[1:]:
            try:
                if int(line.split(",", 1)[0]) <= step:
                    kept.append(line)
            except ValueError:
                continue
        atomic_write_bytes(path, "".join(f"{x}\n" for x in kept).encode())
    return wall


class MetricsLogger:
    def __init__(self, directory: str | Path, objective_names: Sequence[str], tensorboard: bool = False,
                 append: bool = False, wall_clock_offset: float = 0.0):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.objective_names = list(objective_names)
        mode = "a" if append else "w"
        self._jsonl = open(self.directory / "metrics.jsonl", mode, buffering=1)
        eval_path = self.directory / "eval.csv"
        new_csv = not (append and eval_path.exists())
        self._csv_file = open(eval_path, mode, newline="", buffering=1)
        self._csv = csv.writer(self._csv_file)
        if new_csv:
            self._csv.writerow(["step", "learner", "utility", "esr_greedy", "esr_softmax", "optimum",
                                "fraction_greedy", "fraction_softmax", "wall_clock_s", "ci95_greedy", "ci95_softmax",
                                *[f"greedy_return_{n}" for n in self.objective_names]])
        self._start = time.perf_counter() - wall_clock_offset
        self._tb = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:  # pragma: no cover - depends on the optional extra
                raise RuntimeError("tensorboard: not installed; install the extra with `pip install mocdqn[tensorboard]`") from None
            self._tb = SummaryWriter(str(self.directory / "tensorboard"))

    def log(self, step: int, values: dict[str, Any]) -> None:
        record = {"step": step, "wall_clock_s": round(time.perf_counter() - self._start, 3)}
        record.update({k: _clean(v) for k, v in values.items()})
        self._jsonl.write(json.dumps(record) + "\n")
        if self._tb is not None:
            for k, v in values.items():
                if isinstance(v, (int, float)) and math.isfinite(v):
                    self._tb.add_scalar(k, v, step)

    def log_eval(self, step: int, evaluations: Sequence[Evaluation]) -> None:
        wall = round(time.perf_counter() - self._start, 3)
        for ev in evaluations:
            self._csv.writerow([step, ev.learner, ev.utility, ev.greedy.esr, ev.softmax.esr, ev.optimum,
                                ev.fraction_greedy, ev.fraction_softmax, wall, ev.greedy.ci95, ev.softmax.ci95,
                                *ev.greedy.mean_return])
            prefix = "eval" if len(evaluations) == 1 else f"eval/learner{ev.learner}"
            self.log(step, {f"{prefix}/esr_greedy": ev.greedy.esr, f"{prefix}/esr_softmax": ev.softmax.esr,
                            f"{prefix}/optimum": ev.optimum, f"{prefix}/fraction_greedy": ev.fraction_greedy,
                            f"{prefix}/fraction_softmax": ev.fraction_softmax, f"{prefix}/utility": ev.utility,
                            f"{prefix}/ci95_greedy": ev.greedy.ci95,
                            **{f"{prefix}/greedy_return/{n}": x for n, x in zip(self.objective_names, ev.greedy.mean_return)}})

    def close(self) -> None:
        self._jsonl.close()
        self._csv_file.close()
        if self._tb is not None:
            self._tb.close()


def read_eval_csv(path: str | Path) -> list[dict[str, Any]]:
    """Rows of ``eval.csv`` with numbers parsed."""
    rows = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            parsed: dict[str, Any] = {}
            for k, v in row.items():
                if k == "utility":
                    parsed[k] = v
                    continue
                try:
                    parsed[k] = int(v) if k in ("step", "learner") else float(v)
                except (TypeError, ValueError):
                    parsed[k] = v
            rows.append(parsed)
    return rows


def write_baseline_logs(directory: str | Path, algorithm: str, task, utility, steps: int, seed: int,
                        history: Sequence[Evaluation]) -> None:
    """A baseline run's logs (it has no checkpoint): ``eval.csv``, one row per evaluation of its greedy
    policy (steps, greedy ESR, optimum, fraction, mean return per objective), and ``baseline.json``."""
    directory = Path(directory)
    names = list(task.objective_names)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["steps", "greedy_esr", "optimum", "fraction", *[f"greedy_return/{n}" for n in names]])
    w.writerows([e.steps, e.greedy.esr, e.optimum, e.fraction_greedy, *e.greedy.mean_return] for e in history)
    atomic_write_bytes(directory / "eval.csv", buf.getvalue().encode())
    summary = {"algorithm": algorithm, "task": task.to_json(), "utility": utility.to_json(), "steps": steps,
               "seed": seed, "evaluations": [e.to_json() for e in history]}
    atomic_write_bytes(directory / "baseline.json", (json.dumps(summary, indent=2) + "\n").encode())
