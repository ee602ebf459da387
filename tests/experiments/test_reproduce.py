"""`mocdqn reproduce`: the paper's protocols, resumable sweeps, figures and Table 1, local and Ray backends."""
from __future__ import annotations

import csv
import json
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import mocdqn
from mocdqn.cli import main as cli_main
from mocdqn.exact.oracle import exact_optimum, fraction_of_optimum
from mocdqn.experiments.paper import TABLE1_UTILITIES
from mocdqn.experiments.protocols import (
    EXPERIMENTS,
    FT3_TABLE1_UTILITIES,
    FT6_UTILITIES,
    PARTICLES,
    PROTOCOLS,
    ReproduceError,
    RunSpec,
    plan,
)
from mocdqn.experiments.report import report
from mocdqn.experiments.runner import run_sweep
from mocdqn.experiments.store import load_result, result_path


def _by(specs, **match):
    return [s for s in specs if all(getattr(s, k) == v for k, v in match.items())]


# ---------------------------------------------------------------------------------------- protocols
def test_full_protocols_follow_the_paper():
    fig3c = plan("fig3c")
    assert {s.seed for s in fig3c} == set(range(11))
    assert {(s.algo, s.steps) for s in fig3c} == {("mo-cdqn", 500_000), ("eupg", 1_000_000), ("mocac", 1_000_000)}
    assert all(s.eval_every == 5_000 and s.eval_episodes == 100 and s.task == {"objectives": [0, 1, 2]}
               and s.utilities == ("product",) for s in fig3c)

    fig3b = plan("fig3b")
    assert {(s.algo, s.steps) for s in fig3b} == {("mo-cdqn", 100_000), ("eupg", 200_000), ("mocac", 200_000)}
    assert all(s.env == "deep-sea-treasure" and s.eval_every == 1_000 for s in fig3b)
    assert mocdqn.utility(fig3b[0].utilities[0]).params["debt"] == 20.0
    assert mocdqn.utility(fig3b[0].utilities[0]).params["deadline"] == 19.0

    fig3a = plan("fig3a")
    assert {s.algo for s in fig3a} == {"mo-cdqn", "mocac", "eupg", "nsw-q"}
    assert all(s.env == "toy" and s.steps == 2_500 and s.eval_every == 2 for s in fig3a)  # 1,250 episodes

    table1 = plan("table1")
    dist = _by(table1, algo="distributed")
    assert len(dist) == 5 and all(s.utilities == TABLE1_UTILITIES and s.steps == 500_000 for s in dist)
    for i, u in enumerate(TABLE1_UTILITIES, start=1):
        assert {(s.algo, s.steps) for s in table1 if s.tag == f"u{i}"} == {
            ("mo-cdqn", 500_000), ("eupg", 1_000_000), ("mocac", 1_000_000)}
        assert all(s.utilities == (u,) for s in table1 if s.tag == f"u{i}")
    assert len(table1) == 5 * (1 + 3 * 5)
    assert {s.run_id for s in plan("all")} == {s.run_id for e in EXPERIMENTS for s in plan(e)}
    assert len({s.run_id for s in plan("all")}) == len(plan("all"))


def test_ft6_plans_particles_on_four_to_six_objectives_against_the_baselines_and_the_grid_at_three():
    ft6 = plan("ft6")
    assert {s.seed for s in ft6} == set(range(5)) and not {s.run_id for s in ft6} & {s.run_id for s in plan("all")}
    six = [s for s in ft6 if s.task == {"objectives": [0, 1, 2, 3, 4, 5]}]
    assert {(s.algo, s.utilities, s.steps) for s in six} == {
        (a, (u,), n) for u in FT6_UTILITIES.values() for a, n in (("mo-cdqn", 50_000), ("eupg", 1_000_000), ("mocac", 1_000_000))}
    assert all(s.config == PARTICLES for s in six if s.algo == "mo-cdqn")
    assert all(s.config == {"atoms_per_objective": 4} for s in six if s.algo == "mocac")
    assert mocdqn.utility(FT6_UTILITIES["ggi"], 6).params["w"] == [6.0, 5.0, 4.0, 3.0, 2.0, 1.0]   # decreasing
    for d in (4, 5):
        assert {(s.algo, s.utilities, s.tag) for s in ft6 if len(s.task["objectives"]) == d} == {
            ("mo-cdqn", ("product",), f"product-d{d}")}
    three = [s for s in ft6 if s.task == {"objectives": [0, 1, 2]}]
    assert {(s.algo, s.tag, s.config.get("representation", "categorical")) for s in three} == {
        ("distributed", "d3-categorical", "categorical"), ("distributed", "d3-particles", "particles")}
    assert all(s.utilities == FT3_TABLE1_UTILITIES for s in three)


def test_the_config_field_leaves_the_keys_of_the_paper_runs_unchanged():
    spec = plan("fig3c")[0]
    held = spec.to_json()
    assert "config" not in held and RunSpec.from_json(held) == spec
    import hashlib
    assert spec.key() == hashlib.sha256(json.dumps(held, sort_keys=True).encode()).hexdigest()[:16]
    with_config = RunSpec.from_json({**held, "config": {"representation": "particles"}})
    assert with_config.to_json()["config"] == {"representation": "particles"} and with_config.key() != spec.key()


def test_quick_protocols_are_smaller_and_keep_every_algorithm():
    for e in PROTOCOLS:
        full, quick = plan(e), plan(e, quick=True)
        assert {s.algo for s in quick} == {s.algo for s in full}
        assert sum(s.steps for s in quick) < sum(s.steps for s in full) or e == "fig2"
    assert {s.seed for s in plan("fig3c", seeds=3)} == {0, 1, 2}


@pytest.mark.parametrize("kwargs, message", [
    (dict(experiment="fig9"), "experiment: unknown 'fig9'; allowed: fig2, fig3a, fig3b, fig3c, table1, all"),
    (dict(experiment="fig3a", seeds=0), "seeds: must be a whole number in [1, 100]"),
    (dict(experiment="fig3a", seeds=True), "seeds: must be a whole number"),
])
def test_bad_plan_arguments_name_the_parameter(kwargs, message):
    with pytest.raises(ReproduceError, match=message.replace("[", r"\[").replace("]", r"\]")):
        plan(**kwargs)


def test_bad_sweep_arguments_name_the_parameter(tmp_path):
    with pytest.raises(ReproduceError, match="backend: unknown 'slurm'; allowed: local, ray"):
        run_sweep([], tmp_path, backend="slurm")
    with pytest.raises(ReproduceError, match="jobs: must be a whole number in"):
        run_sweep([], tmp_path, jobs=0)
    with pytest.raises(ReproduceError, match="address: only the ray backend"):
        run_sweep([], tmp_path, address="auto")


def test_cli_rejects_an_unknown_experiment(capsys):
    assert cli_main(["reproduce", "fig9"]) == 2
    assert "experiment: unknown 'fig9'" in capsys.readouterr().err


def test_cli_list_shows_the_plan_and_what_is_stored(tmp_path, capsys):
    assert cli_main(["reproduce", "fig3b", "--quick", "--list", "--out", str(tmp_path)]) == 0
    *lines, footer = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == len(plan("fig3b", quick=True))
    assert all(line.endswith("to run") for line in lines)
    assert any(line.startswith("fig3b/mo-cdqn/seed-0") and "40,000 steps" in line for line in lines)
    assert footer == f"0 stored, {len(lines)} to run; no stored run to estimate their cost by"


def test_list_estimates_the_rest_from_the_stored_runs_of_the_same_kind():
    from mocdqn.cli.reproduce import remaining

    specs = plan("fig3b", quick=True)
    stored = {s.run_id: None for s in specs}
    first = next(s for s in specs if s.algo == "mo-cdqn")
    stored[first.run_id] = {"wall_s": 3600.0}
    same = sum(s.algo == "mo-cdqn" for s in specs) - 1
    assert remaining(specs, stored) == (f"1 stored, {len(specs) - 1} to run; about {same:.1f} core-hours for {same} of them at "
                                         f"the stored runs' median wall-clock, {len(specs) - 1 - same} with no stored run to go by")


def _stored(spec, fractions_by_step, wall=700.0):
    """A result as a sweep stores it: one curve row per evaluation and learner."""
    curve = [{"steps": step, "learner": i, "utility": u, "greedy_esr": f, "optimum": 1.0, "fraction": f}
             for step, fs in fractions_by_step for i, (u, f) in enumerate(zip(spec.utilities, fs))]
    return {"version": 1, "spec": spec.to_json(), "key": spec.key(), "curve": curve, "wall_s": wall,
            "first_action": [0] * len(spec.utilities), "distributions": []}


def test_progress_of_a_stored_run_names_when_it_reached_and_kept_the_optimum():
    from mocdqn.experiments.report import describe_progress, run_progress

    specs = plan("table1")
    one = _by(specs, algo="eupg", tag="u2")[0]
    dist = _by(specs, algo="distributed")[0]

    def words(spec, curve):
        return describe_progress(run_progress(spec, _stored(spec, curve)))

    assert words(one, [(5000, [0.5]), (10000, [0.995]), (15000, [1.0])]) == ("u2 only: 1.0000", "10k (and never below after)")
    assert words(one, [(5000, [0.995]), (10000, [0.9]), (15000, [1.0])]) == ("u2 only: 1.0000", "first at 5k, for good from 15k")
    assert words(one, [(5000, [0.995]), (10000, [0.9])]) == ("u2 only: 0.9000", "first at 5k, but below 0.99 at the end")
    assert words(one, [(5000, [0.5]), (10000, [0.9768])]) == ("u2 only: 0.9768", "never")
    # the shared run: every learner must be at 0.99; the final fractions in utility order
    five = [(5000, [1.0, 1.0, 0.98, 1.0, 1.0]), (10000, [1.0, 0.99, 1.0, 1.0, 0.995])]
    assert words(dist, five) == ("1.0000, 0.9900, 1.0000, 1.0000, 0.9950", "10k (and never below after)")
    assert words(one, []) == ("no evaluation", "never")        # a budget below the evaluation interval
    fig3c = plan("fig3c")[0]
    assert words(fig3c, [(2500, [0.991]), (5000, [0.999])]) == ("0.9990", "2,500 (and never below after)")


def cells(line: str) -> list[str]:
    """The cells of one Markdown table row, stripped (the tables pad their columns to align them)."""
    return [c.strip() for c in line.strip().strip("|").split("|")]


def test_cli_list_markdown_tables_the_stored_runs(tmp_path, capsys):
    from mocdqn.experiments.store import write_result

    specs = plan("table1")
    dist, eupg = _by(specs, algo="distributed", seed=1)[0], _by(specs, algo="eupg", tag="u1", seed=0)[0]
    write_result(tmp_path, dist, _stored(dist, [(5000, [0.9] * 5), (10000, [1.0] * 5)], wall=1327.4))
    write_result(tmp_path, eupg, _stored(eupg, [(5000, [0.8074])], wall=342.0))
    assert cli_main(["reproduce", "table1", "--list", "--markdown", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert cells(out[0]) == ["run", "steps", "final fraction of the exact optimum", "every learner >= 0.99 from",
                             "wall-clock"]
    assert set(out[1]) == {"|", "-"} and len(out[1]) == len(out[0])
    assert [cells(x) for x in out[2:4]] == [
        ["`table1/distributed/seed-1`", "500,000 shared", "1.0000, 1.0000, 1.0000, 1.0000, 1.0000",
         "10k (and never below after)", "1,327 s"],
        ["`table1/eupg-u1/seed-0`", "1,000,000", "u1 only: 0.8074", "never", "342 s"]]
    assert out[5].startswith(f"(2 stored, {len(specs) - 2} to run; about ")
    # and Table 1 as far as it goes: each cell says over how many of the planned seeds it is
    table = out[out.index("Table 1 so far:") + 2:]
    assert cells(table[2]) == ["u1 `max`", "1.0000", "1.0000 (1.000; 1 of 5 seeds)", "0.8074 (0.807; 1 of 5 seeds)"]
    assert cells(table[3])[:4] == ["u2 `min`", "1.0000", "1.0000 (1.000; 1 of 5 seeds)", "-"]
    assert "(5 planned per cell)" in table[-1]
    # the plain listing carries the same words
    assert cli_main(["reproduce", "table1", "--list", "--out", str(tmp_path)]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("table1/eupg-u1/seed-0 "))
    assert line.endswith("stored  u1 only: 0.8074; 0.99: never; 342 s")
    assert cli_main(["reproduce", "table1", "--markdown", "--out", str(tmp_path)]) == 2
    assert "markdown: only with --list" in capsys.readouterr().err


def test_cli_list_markdown_names_a_complete_table1_so(tmp_path, capsys):
    from mocdqn.experiments.store import write_result

    specs = plan("table1", seeds=1)
    for s in specs:
        write_result(tmp_path, s, _stored(s, [(5000, [1.0] * len(s.utilities))]))
    assert cli_main(["reproduce", "table1", "--seeds", "1", "--list", "--markdown", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert f"({len(specs)} stored, 0 to run)" in out and "Table 1 so far:" not in out
    table = out[out.index("Table 1:") + 2:]
    assert cells(table[2]) == ["u1 `max`", "1.0000", "1.0000 (1.000)", "1.0000 (1.000)", "1.0000 (1.000)", "1.0000 (1.000)"]


# ------------------------------------------------------------------------------------ small sweeps
def _toy_specs(steps=200):
    return [RunSpec("fig3a", algo, "toy", ("product",), steps, seed, 50, 20)
            for algo in ("mo-cdqn", "nsw-q") for seed in (0, 1)]


def test_toy_sweep_writes_curves_figures_and_summary(tmp_path):
    specs = _toy_specs() + [RunSpec("fig2", "mo-cdqn", "toy", ("product",), 200, 0, 200, 20)]
    rep = run_sweep(specs, tmp_path)
    assert sorted(rep.executed) == sorted(s.run_id for s in specs) and not rep.skipped and not rep.failed
    report(specs, tmp_path)
    # every learning curve in one CSV: 4 runs x 4 evaluations (steps 50..200)
    rows = list(csv.DictReader((tmp_path / "fig3a" / "curves.csv").open()))
    assert len(rows) == 16
    assert {(r["algo"], r["seed"]) for r in rows} == {("mo-cdqn", "0"), ("mo-cdqn", "1"), ("nsw-q", "0"), ("nsw-q", "1")}
    assert {int(r["steps"]) for r in rows} == {50, 100, 150, 200}
    optimum = exact_optimum(mocdqn.make_task("toy"), mocdqn.utility("product")).value
    assert all(float(r["optimum"]) == pytest.approx(optimum) for r in rows)
    # figures: a real PNG and a well-formed SVG, for Fig. 3a and Fig. 2
    for stem in ("fig3a/fig3a", "fig2/fig2"):
        assert (tmp_path / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert ET.parse(tmp_path / f"{stem}.svg").getroot().tag.endswith("svg")
    summary = json.loads((tmp_path / "fig3a" / "summary.json").read_text())
    nsw = next(g for g in summary["groups"] if g["algo"] == "nsw-q")
    assert nsw["utilities"]["product"]["seeds"] == 2 and len(nsw["first_actions"]) == 2
    fig2 = json.loads(result_path(tmp_path, specs[-1]).read_text())
    # where it ran: one torch thread per run, this torch and this package
    import torch
    assert fig2["machine"]["torch_threads"] == 1 and fig2["machine"]["torch"] == torch.__version__
    assert fig2["machine"]["mocdqn"] == mocdqn.__version__ and fig2["machine"]["cpu"] and fig2["machine"]["cores"] >= 1
    dist = fig2["distributions"][0]
    assert len(dist["grids"]) == 2 and sum(map(sum, dist["grids"][0])) == pytest.approx(1.0, abs=1e-5)


def test_an_ft6_sweep_writes_its_tables_and_figure_from_particle_and_grid_runs(tmp_path):
    """A small ft6-shaped sweep (4 objectives instead of 6, short budgets): every kind of run it plans trains
    (particles, EUPG, MOCAC on a coarse grid, a Distributed run per representation at 3 objectives) and the
    report tables each against the exact optimum."""
    four, three = {"objectives": [0, 1, 2, 3]}, {"objectives": [0, 1, 2]}
    specs = [RunSpec("ft6", "mo-cdqn", "fruit-tree", ("product",), 400, 0, 200, 2, four, "product", dict(PARTICLES)),
             RunSpec("ft6", "mocac", "fruit-tree", ("product",), 400, 0, 200, 2, four, "product", {"atoms_per_objective": 3}),
             RunSpec("ft6", "eupg", "fruit-tree", ("product",), 400, 0, 200, 2, four, "product"),
             RunSpec("ft6", "distributed", "fruit-tree", FT3_TABLE1_UTILITIES, 400, 0, 200, 2, three, "d3-categorical"),
             RunSpec("ft6", "distributed", "fruit-tree", FT3_TABLE1_UTILITIES, 400, 0, 200, 2, three, "d3-particles",
                     dict(PARTICLES))]
    rep = run_sweep(specs, tmp_path, jobs=2)
    assert not rep.failed, rep.failed
    report(specs, tmp_path)
    table = (tmp_path / "ft6" / "ft6.md").read_text()
    optimum = exact_optimum(mocdqn.make_task("fruit-tree", objectives="0,1,2,3"), mocdqn.utility("product", 4)).value
    for label in ("MO-CDQN (particles)", "EUPG", "MOCAC (3 atoms per objective)"):
        row = next(line for line in table.splitlines() if label in line)
        assert f"{optimum:.4f}" in row and "| 4 " in row, row
    for u in FT3_TABLE1_UTILITIES:
        assert f"`{u}`" in table
    assert (tmp_path / "ft6" / "ft6.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Beyond the paper: Fruit-Tree" in (tmp_path / "results.md").read_text()
    particles_run = load_result(tmp_path, specs[0])
    assert particles_run["spec"]["config"] == PARTICLES and particles_run["machine"]["mocdqn"] == mocdqn.__version__


def test_an_interrupted_sweep_restarts_only_the_unfinished_runs(tmp_path):
    specs = _toy_specs()
    seen = []

    def stop_after_two(spec, result):
        seen.append(spec.run_id)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(specs, tmp_path, on_result=stop_after_two)
    assert [s.run_id for s in specs if load_result(tmp_path, s) is not None] == seen
    stored = {s.run_id: result_path(tmp_path, s).read_bytes() for s in specs if s.run_id in seen}

    rep = run_sweep(specs, tmp_path)
    assert sorted(rep.skipped) == sorted(seen)
    assert sorted(rep.executed) == sorted(s.run_id for s in specs if s.run_id not in seen)
    for run_id, data in stored.items():  # finished runs are not redone
        assert (tmp_path / "runs" / f"{run_id}.json").read_bytes() == data

    # a corrupted result, or one stored for another spec, is run again
    result_path(tmp_path, specs[0]).write_text('{"truncated": ')
    changed = [RunSpec(**{**specs[1].__dict__, "steps": 100})] + specs[2:]
    rep = run_sweep([specs[0]] + changed, tmp_path)
    assert sorted(rep.executed) == sorted([specs[0].run_id, specs[1].run_id])


def test_a_failing_run_is_reported_and_the_others_are_kept(tmp_path):
    good = _toy_specs()[0]
    bad = RunSpec("fig3a", "eupg", "toy", ("not-a-utility",), 100, 0, 50, 5)
    rep = run_sweep([good, bad], tmp_path)
    assert rep.executed == [good.run_id]
    assert "not-a-utility" in rep.failed[bad.run_id]
    assert not (tmp_path / "fig3a" / "curves.csv").exists()  # the experiment is incomplete: no report yet


def test_table1_markdown_has_the_exact_optimum_and_fractions(tmp_path):
    task = {"objectives": [0, 1]}
    specs = [RunSpec("table1", "distributed", "fruit-tree", TABLE1_UTILITIES, 300, 0, 300, 2, task)]
    for i, u in enumerate(TABLE1_UTILITIES, start=1):
        specs += [RunSpec("table1", a, "fruit-tree", (u,), 100, 0, 100, 2, task, f"u{i}") for a in ("mo-cdqn", "eupg", "mocac")]
    run_sweep(specs, tmp_path, jobs=2)
    report(specs, tmp_path)
    table = (tmp_path / "table1" / "table1.md").read_text().splitlines()
    assert cells(table[0])[:4] == ["utility", "exact optimum", "Distributed MO-CDQN (300 steps in all)", "MO-CDQN (100 steps)"]
    ft2 = mocdqn.make_task("fruit-tree", objectives=(0, 1))
    for i, u in enumerate(TABLE1_UTILITIES, start=1):
        row = next(line for line in table if line.startswith(f"| u{i} "))
        row_cells = cells(row)
        optimum = exact_optimum(ft2, mocdqn.utility(u, n_objectives=2)).value
        assert float(row_cells[1]) == pytest.approx(optimum, abs=5e-5)
        for cell in row_cells[2:]:
            value, fraction = cell.split(" (")
            assert float(fraction.rstrip(")")) == pytest.approx(fraction_of_optimum(float(value), optimum),
                                                                abs=2e-3)


def test_results_markdown_reports_every_complete_experiment(tmp_path):
    specs = _toy_specs()
    run_sweep(specs, tmp_path)
    report(specs, tmp_path)
    text = (tmp_path / "results.md").read_text()
    assert "## Figure 3a: toy MO-MDP, product" in text and "Table 1" not in text
    rows = [line for line in text.splitlines() if line.startswith("| MO-CDQN") or line.startswith("| NSW-Q")]
    assert [cells(r)[0] for r in rows] == ["MO-CDQN", "NSW-Q-learning"]   # the legend's order
    for r in rows:
        c = cells(r)
        assert c[2] == "200" and float(c[4]) == pytest.approx(15.0)
        assert len(c[8].split(", ")) == 2                                   # one first action per seed


def test_results_markdown_keeps_experiments_of_earlier_sweeps_into_the_same_folder(tmp_path):
    for specs in ([RunSpec("fig2", "mo-cdqn", "toy", ("product",), 200, 0, 200, 20)], _toy_specs()[:1]):
        run_sweep(specs, tmp_path)
        report(specs, tmp_path)
    text = (tmp_path / "results.md").read_text()
    assert text.index("## Figure 2") < text.index("## Figure 3a")


# ------------------------------------------------------------------------------ stopping a sweep
_DRIVER = """
import sys
from mocdqn.experiments.protocols import RunSpec
from mocdqn.experiments.runner import run_sweep
quick = RunSpec("fig3a", "nsw-q", "toy", ("product",), 50, 0, 50, 5)
long = [RunSpec("fig3a", "mo-cdqn", "toy", ("product",), 10**7, s, 10**6, 5) for s in (0, 1)]
run_sweep([quick] + long, sys.argv[1], jobs=2)
"""


def _pool_workers(parent: int) -> list[int]:
    """Pids of the spawn-pool workers whose parent is ``parent`` (from /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmd = (d / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == parent and b"spawn_main" in cmd:
            out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_a_killed_sweep_leaves_no_run_behind_and_keeps_the_finished_ones(tmp_path, how):
    import signal
    import subprocess
    import sys
    import time

    driver = subprocess.Popen([sys.executable, "-c", _DRIVER, str(tmp_path)])
    quick = RunSpec("fig3a", "nsw-q", "toy", ("product",), 50, 0, 50, 5)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # the quick run is stored and both long runs are training
            workers = _pool_workers(driver.pid)
            if load_result(tmp_path, quick) is not None and len(workers) == 2:
                break
            assert driver.poll() is None, "the sweep ended before it could be stopped"
            time.sleep(0.2)
        else:
            pytest.fail(f"no stored quick run and two workers within 120 s (workers {workers})")
        time.sleep(2.0)  # the long runs are in their training loops
        driver.send_signal(getattr(signal, how))
        code = driver.wait(timeout=30)
        assert code == (-signal.SIGKILL if how == "SIGKILL" else 128 + signal.SIGTERM)
        end = time.monotonic() + 15
        while any(_alive(w) for w in workers) and time.monotonic() < end:
            time.sleep(0.2)
        assert not [w for w in workers if _alive(w)], f"pool workers outlived the sweep after {how}"
    finally:
        if driver.poll() is None:
            driver.kill()
        for w in workers + _pool_workers(driver.pid):  # orphans, if the test failed
            if _alive(w):
                os.kill(w, 9)
    # the finished run is kept, the stopped ones are not stored, and a restart would redo only them
    assert load_result(tmp_path, quick) is not None
    assert sorted(p.name for p in (tmp_path / "runs" / "fig3a").iterdir()) == ["nsw-q"]


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_drained_sweep_finishes_the_runs_in_flight_and_starts_no_more(tmp_path, jobs):
    import threading

    specs = [RunSpec("fig3a", "nsw-q", "toy", ("product",), 50, seed, 50, 5) for seed in range(5)]
    drain = threading.Event()
    rep = run_sweep(specs, tmp_path, jobs=jobs, drain=drain,
                    on_result=lambda spec, res: drain.set())          # drain once the first run is stored
    # the first run, and with two workers the one beside it; nothing after
    assert 1 <= len(rep.executed) <= jobs and not rep.failed
    assert sorted(rep.executed + rep.not_started) == sorted(s.run_id for s in specs)
    assert all(load_result(tmp_path, s) is None for s in specs if s.run_id in rep.not_started)
    # the next sweep runs exactly the rest
    again = run_sweep(specs, tmp_path, jobs=jobs)
    assert sorted(again.executed) == sorted(rep.not_started) and sorted(again.skipped) == sorted(rep.executed)
    assert again.not_started == []


def test_sigusr1_drains_the_reproduce_command(tmp_path):
    """`kill -USR1` on `mocdqn reproduce`: the runs in flight finish and are stored, the rest are left."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    exe = Path(sys.executable).with_name("mocdqn")
    proc = subprocess.Popen([str(exe), "reproduce", "fig3a", "--quick", "--seeds", "1", "--jobs", "2", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    lines = []
    try:
        deadline = time.monotonic() + 180
        for line in proc.stdout:          # the first stored run, then the signal
            lines.append(line)
            if line.strip().startswith("done "):
                proc.send_signal(signal.SIGUSR1)
                break
            assert time.monotonic() < deadline, "".join(lines)
        rest, _ = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = "".join(lines) + rest
    assert proc.returncode == 0, text
    assert "drain requested" in text
    done = [ln for ln in text.splitlines() if ln.strip().startswith("done ")]
    # the first run, and the (at most two) runs in flight when the signal arrived
    assert 1 <= len(done) <= 3, text
    stored = list((out / "runs" / "fig3a").rglob("*.json"))
    assert len(stored) == len(done)
    planned = len(plan("fig3a", quick=True, seeds=1))
    assert f"drained: {planned - len(done)} run(s) not started" in text


def test_a_second_sweep_into_the_same_folder_is_refused_and_a_killed_one_leaves_no_lock(tmp_path, capsys):
    """Two `mocdqn reproduce` into one folder would run the same runs twice: the second is refused,
    naming the first; the lock dies with its process, so `kill -9` leaves nothing stale."""
    import signal
    import subprocess
    import sys
    import time

    from mocdqn.experiments.runner import STATUS_NAME, sweep_status
    from mocdqn.experiments.store import write_result

    out = tmp_path / "out"
    first = plan("fig3a", quick=True)[0]
    write_result(out, first, _fake_result(first, 3600.0))   # the next run of its kind "takes an hour"
    exe = Path(sys.executable).with_name("mocdqn")
    proc = subprocess.Popen([str(exe), "reproduce", "fig3a", "--quick", "--jobs", "1", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={**os.environ, "OMP_NUM_THREADS": "1"})
    try:
        deadline = time.monotonic() + 120
        while f'"pid": {proc.pid}' not in ((out / STATUS_NAME).read_text() if (out / STATUS_NAME).exists() else ""):
            assert proc.poll() is None and time.monotonic() < deadline, "the first sweep never took the lock"
            time.sleep(0.2)
        assert cli_main(["reproduce", "fig3a", "--quick", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"out: another `mocdqn reproduce` (pid {proc.pid} on " in err and f"is running into {out}" in err
        with pytest.raises(ReproduceError, match=f"pid {proc.pid}"):
            run_sweep([], out)
        # --list names the sweep and the run it has in flight (one job: one run)
        while not (sweep_status(out) or {}).get("running"):
            assert proc.poll() is None and time.monotonic() < deadline, "the first sweep never started a run"
            time.sleep(0.2)
        (in_flight,) = sweep_status(out)["running"]
        assert cli_main(["reproduce", "fig3a", "--quick", "--list", "--out", str(out)]) == 0
        listing = capsys.readouterr().out.splitlines()
        assert listing[0].startswith(f"a sweep is running into {out}: pid {proc.pid} on ")
        assert listing[0].endswith("; 1 run(s) in flight")
        since = sweep_status(out)["running"][in_flight]
        assert in_flight == plan("fig3a", quick=True)[1].run_id
        expected = (f"running since {time.strftime('%H:%M', time.localtime(since))}, expected to end about "
                    f"{time.strftime('%H:%M', time.localtime(since + 3600))}")
        assert any(ln.startswith(in_flight + " ") and ln.endswith(expected) for ln in listing), listing
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    assert sweep_status(out) is None   # the lock and status files are still there, but nobody holds the lock
    rep = run_sweep([], out)           # the killed sweep's lock went with it
    assert rep.executed == [] and rep.failed == {}
    assert json.loads((out / STATUS_NAME).read_text())["pid"] == os.getpid()


# --------------------------------------------------------------------------------------- --budget
def test_durations_parse_and_bad_ones_name_the_parameter():
    from mocdqn.experiments.runner import parse_duration

    assert parse_duration("2h30m") == 9000 and parse_duration("90m") == 5400 and parse_duration("600s") == 600
    assert parse_duration("1.5h") == 5400 and parse_duration("1h0m5s") == 3605
    for bad in ("90", "", "2x", "m", "-5m", "1m2h"):
        with pytest.raises(ReproduceError, match="budget: a duration like 2h30m, 90m or 600s"):
            parse_duration(bad)
    with pytest.raises(ReproduceError, match="budget: must be more than zero"):
        parse_duration("0m")


def test_the_wall_clock_estimate_is_the_median_of_the_same_algorithm_and_budget_on_any_utility():
    from mocdqn.experiments.runner import WallEstimator

    specs = plan("table1")
    stored = {s.run_id: None for s in specs}
    for s, wall in zip(_by(specs, algo="eupg", tag="u1"), (300.0, 340.0, 900.0)):
        stored[s.run_id] = {"wall_s": wall}
    est = WallEstimator(specs, stored)
    assert est(_by(specs, algo="eupg", tag="u1", seed=4)[0]) == 340.0     # the median: one slowed run does not count
    assert est(_by(specs, algo="eupg", tag="u3", seed=0)[0]) == 340.0     # another utility: the same
    assert est(_by(specs, algo="mocac", tag="u1", seed=0)[0]) is None     # nothing to go by
    assert est(_by(specs, algo="distributed")[0]) is None                 # another algorithm and budget
    est.add(_by(specs, algo="eupg", tag="u3", seed=0)[0], 100.0)
    assert est(_by(specs, algo="eupg", tag="u3", seed=1)[0]) == 320.0     # counted at once


def _fake_result(spec, wall_s):
    return {"version": 1, "spec": spec.to_json(), "key": spec.key(), "first_action": [0], "wall_s": wall_s,
            "curve": [{"steps": spec.steps, "learner": 0, "utility": spec.utilities[0], "greedy_esr": 0.0,
                       "optimum": 1.0, "fraction": 0.0}]}


def test_a_budget_leaves_the_runs_that_would_not_fit_and_starts_the_ones_that_do(tmp_path):
    from mocdqn.experiments.store import write_result

    specs = _toy_specs()
    slow = _by(specs, algo="mo-cdqn", seed=0)[0]
    write_result(tmp_path, slow, _fake_result(slow, 1e6))   # MO-CDQN here "takes" 11 days a run
    rep = run_sweep(specs, tmp_path, budget_s=600)
    # MO-CDQN's other seed cannot fit; NSW-Q was never measured, so its first run starts, and
    # once stored its own wall-clock says the second fits too
    assert rep.over_budget == ["fig3a/mo-cdqn/seed-1"] and rep.not_started == rep.over_budget
    assert sorted(rep.executed) == ["fig3a/nsw-q/seed-0", "fig3a/nsw-q/seed-1"] and rep.skipped == [slow.run_id]
    again = run_sweep(specs, tmp_path)   # no budget: the rest runs
    assert again.executed == ["fig3a/mo-cdqn/seed-1"] and again.over_budget == []
    with pytest.raises(ReproduceError, match="budget: must be more than zero seconds"):
        run_sweep(specs, tmp_path, budget_s=0)


def test_past_the_deadline_no_run_starts_not_even_one_never_measured():
    import time

    from mocdqn.experiments.runner import WallEstimator, _within

    specs = _toy_specs()
    est = WallEstimator(specs, {s.run_id: None for s in specs})     # nothing measured
    left: list[str] = []
    assert [s.run_id for s in _within(specs, time.monotonic() + 3600, est, left)] == [s.run_id for s in specs]
    assert left == []
    assert list(_within(specs, time.monotonic() - 1, est, left)) == []
    assert left == [s.run_id for s in specs]


def test_cli_budget_reports_what_it_left(tmp_path, capsys):
    from mocdqn.experiments.store import write_result

    specs = plan("fig3a", quick=True)
    for s in _by(specs, seed=0):
        write_result(tmp_path, s, _fake_result(s, 1e6))
    assert cli_main(["reproduce", "fig3a", "--quick", "--budget", "10m", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    left = len(_by(specs, seed=1))
    assert f"budget: {left} run(s) would not have finished within 10m; the same command runs them" in out
    assert "drained:" not in out and f"0 run(s) executed, {len(specs) - left} reused, 0 failed" in out
    assert cli_main(["reproduce", "fig3a", "--quick", "--budget", "soon", "--out", str(tmp_path)]) == 2
    assert "budget: a duration like 2h30m, 90m or 600s, got 'soon'" in capsys.readouterr().err
