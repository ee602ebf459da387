"""What a sweep writes once an experiment's runs are all stored: curves, figures, Table 1, summaries,
and the Markdown views of a sweep in progress (``mocdqn reproduce --list --markdown``)."""
from __future__ import annotations

import csv
import io
import json
import math
import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter
from tabulate import tabulate

from ..algorithms import LABELS
from ..exact.oracle import fraction_of_optimum
from ..io.figures import Heatmap, action_title, figure2_figure, save_figure
from ..io.files import atomic_write_bytes
from .paper import TABLE1_UTILITIES
from .protocols import BEYOND, EXPERIMENTS, FT3_TABLE1_UTILITIES, FT6_MOCAC_ATOMS, RunSpec
from .store import load_result, stored_results


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub-flavoured Markdown table of already formatted cells, columns aligned."""
    return tabulate(rows, headers=headers, tablefmt="github", disable_numparse=True) + "\n"


def _quantiles(xs: list[float]) -> tuple[float, float, float]:
    xs = sorted(xs)
    if len(xs) == 1:
        return xs[0], xs[0], xs[0]
    q = statistics.quantiles(xs, n=4, method="inclusive")
    return q[0], statistics.median(xs), q[2]


def curve_table(results: list[dict]) -> dict[tuple[str, str], dict[int, list[float]]]:
    """``{(algo, utility): {step: [greedy ESR of every seed]}}``."""
    table: dict[tuple[str, str], dict[int, list[float]]] = {}
    for r in results:
        algo = r["spec"]["algo"]
        for row in r["curve"]:
            table.setdefault((algo, row["utility"]), {}).setdefault(int(row["steps"]), []).append(float(row["greedy_esr"]))
    return table


def _worst_by_step(result: dict) -> dict[int, float]:
    """``{evaluation step: the worst learner's fraction of its optimum}`` of one run, in step order."""
    worst: dict[int, float] = {}
    for row in result["curve"]:
        s = int(row["steps"])
        worst[s] = min(worst.get(s, math.inf), float(row["fraction"]))
    return dict(sorted(worst.items()))


def first_step_at(result: dict, fraction: float = 0.99) -> int | None:
    """The first evaluation step at which every learner of a run is at ``fraction`` of its optimum."""
    return next((s for s, f in _worst_by_step(result).items() if f >= fraction), None)


def _median_first_step(results: list[dict], fraction: float = 0.99) -> int | None:
    """The first step at which the median over seeds of the worst learner's fraction reaches ``fraction``."""
    by_step: dict[int, list[float]] = {}
    for r in results:
        for s, f in _worst_by_step(r).items():
            by_step.setdefault(s, []).append(f)
    n = len(results)
    return next((s for s in sorted(by_step) if len(by_step[s]) == n and statistics.median(by_step[s]) >= fraction), None)


def _write_csv(path: Path, results: list[dict]) -> Path:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["experiment", "algo", "tag", "seed", "steps", "learner", "utility", "greedy_esr", "optimum", "fraction"])
    for r in sorted(results, key=lambda r: (r["spec"]["algo"], r["spec"]["tag"], r["spec"]["seed"])):
        sp = r["spec"]
        for row in r["curve"]:
            w.writerow([sp["experiment"], sp["algo"], sp["tag"], sp["seed"], row["steps"], row["learner"], row["utility"],
                        repr(float(row["greedy_esr"])), repr(float(row["optimum"])), repr(float(row["fraction"]))])
    atomic_write_bytes(path, buf.getvalue().encode())
    return path


_TITLES = {"fig3a": "(a) toy MO-MDP, product", "fig3b": "(b) Deep-Sea-Treasure, debt 20 / deadline 19",
           "fig3c": "(c) Fruit-Tree, 3 objectives, product"}


def _plot_curves(ax, results: list[dict], title: str) -> None:
    table = curve_table(results)
    optimum = results[0]["curve"][-1]["optimum"] if results[0]["curve"] else None
    for algo in LABELS:
        for (a, _u), by_step in table.items():
            if a != algo:
                continue
            steps = sorted(by_step)
            q = [_quantiles(by_step[s]) for s in steps]
            line, = ax.plot(steps, [m for _, m, _ in q], label=LABELS[algo], lw=1.5)
            ax.fill_between(steps, [lo for lo, _, _ in q], [hi for _, _, hi in q], alpha=0.25, color=line.get_color(), lw=0)
    if optimum is not None:
        ax.axhline(optimum, ls="--", color="black", lw=1, label=f"exact optimum {optimum:.4g}")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("greedy ESR (median, quartiles)")
    ax.legend(fontsize=8)


def report(specs: Sequence[RunSpec], out: str | Path) -> list[Path]:
    """Write each experiment's outputs whose runs are all stored; return the paths written: the
    learning curves as CSV, the figures as PNG and SVG (median and quartile bands over seeds, the
    exact optimum as a dashed line), Table 1 as Markdown with an exact-optimum column, a
    ``summary.json`` per experiment and ``results.md`` over every complete one."""
    out = Path(out)
    written: list[Path] = []
    by_exp: dict[str, list[RunSpec]] = {}
    for s in specs:
        by_exp.setdefault(s.experiment, []).append(s)
    complete: dict[str, list[dict]] = {}
    for exp, ss in by_exp.items():
        results = [load_result(out, s) for s in ss]
        if any(r is None for r in results):
            continue
        complete[exp] = results  # type: ignore[assignment]
        d = out / exp
        d.mkdir(parents=True, exist_ok=True)
        written.append(_write_csv(d / "curves.csv", complete[exp]))
        summary = summarise(exp, complete[exp])
        atomic_write_bytes(d / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())
        written.append(d / "summary.json")
        if exp == "fig2":
            written += _figure2(complete[exp][0], d / "fig2")
        elif exp in _TITLES:
            fig = Figure(figsize=(6, 4))
            _plot_curves(fig.subplots(), complete[exp], _TITLES[exp])
            fig.tight_layout()
            written += save_figure(fig, d / exp)
        elif exp == "table1":
            atomic_write_bytes(d / "table1.md", table1_markdown(complete[exp]).encode())
            written.append(d / "table1.md")
        elif exp == "ft6":
            atomic_write_bytes(d / "ft6.md", ft6_markdown(complete[exp]).encode())
            written.append(d / "ft6.md")
            written += save_figure(ft6_figure(complete[exp]), d / "ft6")
    if complete:
        # and the experiments an earlier sweep into the same folder completed (reproduce fig2, then fig3a ...)
        earlier = {e: stored_results(out, e) for e in EXPERIMENTS + BEYOND
                   if e not in complete and (out / e / "summary.json").is_file()}
        atomic_write_bytes(out / "results.md", results_markdown({**complete, **{e: r for e, r in earlier.items() if r}}).encode())
        written.append(out / "results.md")
    if all(e in complete for e in _TITLES):
        fig = Figure(figsize=(16, 4.2))
        for ax, e in zip(fig.subplots(1, 3), _TITLES):
            _plot_curves(ax, complete[e], _TITLES[e])
        fig.tight_layout()
        written += save_figure(fig, out / "fig3")
    return written


def summarise(exp: str, results: list[dict]) -> dict:
    """Per algorithm (and utility): final greedy ESR median/quartiles, fraction of optimum,
    steps at which the median first reached 0.99, first actions, wall-clock."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in results:
        groups.setdefault((r["spec"]["algo"], r["spec"]["tag"]), []).append(r)
    rows = []
    order = list(LABELS)
    for (algo, tag), rs in sorted(groups.items(), key=lambda kv: (order.index(kv[0][0]) if kv[0][0] in order else 99, kv[0][1])):
        last = max(int(row["steps"]) for row in rs[0]["curve"])
        finals: dict[str, list[float]] = {}
        optimum: dict[str, float] = {}
        for r in rs:
            for row in r["curve"]:
                if int(row["steps"]) == last:
                    finals.setdefault(row["utility"], []).append(float(row["greedy_esr"]))
                    optimum[row["utility"]] = float(row["optimum"])
        per_u = {}
        for u, xs in finals.items():
            lo, med, hi = _quantiles(xs)
            per_u[u] = {"optimum": optimum[u], "median": med, "q1": lo, "q3": hi,
                        "median_fraction": fraction_of_optimum(med, optimum[u]), "seeds": len(xs)}
        rows.append({"algo": algo, "label": LABELS.get(algo, algo), "tag": tag, "steps": last, "utilities": per_u,
                     "first_step_median_at_099": _median_first_step(rs),
                     "first_step_at_099_per_seed": [first_step_at(r) for r in sorted(rs, key=lambda r: r["spec"]["seed"])],
                     "first_actions": [r["first_action"] for r in sorted(rs, key=lambda r: r["spec"]["seed"])],
                     "wall_s": [round(r["wall_s"], 1) for r in sorted(rs, key=lambda r: r["spec"]["seed"])]})
    return {"experiment": exp, "groups": rows}


_EXPERIMENT_NAMES = {"fig2": "Figure 2: toy MO-MDP, learned distributions at s0",
                     "fig3a": "Figure 3a: toy MO-MDP, product", "fig3b": "Figure 3b: Deep-Sea-Treasure, debt 20 / deadline 19",
                     "fig3c": "Figure 3c: Fruit-Tree, 3 objectives, product", "table1": "Table 1: Fruit-Tree, 2 objectives, u1..u5",
                     "ft6": "Beyond the paper: Fruit-Tree, 4 to 6 objectives, particles"}


def _fmt_step(s: int | None) -> str:
    return "not reached" if s is None else f"{s:,}"


def _fmt_k(s: int) -> str:
    return f"{s // 1000}k" if s % 1000 == 0 else f"{s:,}"


def run_progress(spec: RunSpec, result: dict, fraction: float = 0.99) -> dict:
    """One stored run at a glance, for a sweep still in progress: the final fraction of the
    exact optimum per learner, the first evaluation with every learner at ``fraction``
    (``reached``), the step from which no evaluation fell below it again (``settled``, None if
    the last one is below) and the wall-clock."""
    worst = _worst_by_step(result)
    last = max(worst, default=None)
    final = {row["utility"]: float(row["fraction"]) for row in result["curve"] if int(row["steps"]) == last}
    settled = None
    for s in reversed(worst):
        if worst[s] < fraction:
            break
        settled = s
    return {"run": spec.run_id, "steps": spec.steps, "shared": spec.algo == "distributed",
            "final": [(u, final[u]) for u in spec.utilities if u in final],
            "reached": next((s for s, f in worst.items() if f >= fraction), None), "settled": settled,
            "wall_s": float(result["wall_s"])}


class ProgressWords(NamedTuple):
    final: str     # "u1 only: 0.8074", or one fraction per learner
    reached: str   # "15k (and never below after)", "first at 5k, but below 0.99 at the end", "never"


def describe_progress(p: dict) -> ProgressWords:
    """``run_progress``'s final fractions and when 0.99 was reached, as words."""
    if len(p["final"]) == 1:
        u, f = p["final"][0]
        name = f"u{TABLE1_UTILITIES.index(u) + 1}" if p["run"].startswith("table1/") and u in TABLE1_UTILITIES else u
        final = f"{name} only: {f:.4f}" if p["run"].startswith("table1/") else f"{f:.4f}"
    else:
        final = ", ".join(f"{f:.4f}" for _, f in p["final"]) or "no evaluation"
    reached, settled = p["reached"], p["settled"]
    if reached is None:
        when = "never"
    elif settled == reached:
        when = f"{_fmt_k(reached)} (and never below after)"
    elif settled is not None:
        when = f"first at {_fmt_k(reached)}, for good from {_fmt_k(settled)}"
    else:
        when = f"first at {_fmt_k(reached)}, but below 0.99 at the end"
    return ProgressWords(final, when)


def progress_markdown(specs: Sequence[RunSpec], stored: dict[str, dict | None]) -> str:
    """The stored runs of a sweep in progress as a Markdown table (``mocdqn reproduce ... --list
    --markdown``): per run its budget, final fractions of the exact optimum, when every learner
    first reached 0.99 of it, and its wall-clock."""
    rows = []
    for s in specs:
        if stored.get(s.run_id) is None:
            continue
        p = run_progress(s, stored[s.run_id])
        final, when = describe_progress(p)
        rows.append([f"`{p['run']}`", f"{p['steps']:,}{' shared' if p['shared'] else ''}", final, when,
                     f"{p['wall_s']:,.0f} s"])
    return markdown_table(["run", "steps", "final fraction of the exact optimum", "every learner >= 0.99 from",
                           "wall-clock"], rows)


def results_markdown(complete: dict[str, list[dict]]) -> str:
    """One Markdown report of every complete experiment: per algorithm (and utility) the budget,
    the final greedy ESR (median and quartiles over seeds) against the exact optimum, when the
    median first reached 0.99 of it, each seed's first greedy action and wall-clock."""
    lines = ["# mocdqn reproduce: results", ""]
    for exp in EXPERIMENTS + BEYOND:
        if exp not in complete:
            continue
        lines += [f"## {_EXPERIMENT_NAMES[exp]}", ""]
        if exp == "table1":
            lines += [table1_markdown(complete[exp]), "Steps at which each run first had every learner at 0.99 "
                      "of its optimum:", ""]
        if exp == "ft6":
            lines += [ft6_markdown(complete[exp]), "Every run:", ""]
        rows = []
        for g in summarise(exp, complete[exp])["groups"]:
            for u, row in g["utilities"].items():
                seeds = ", ".join(_fmt_step(x) for x in g["first_step_at_099_per_seed"])
                actions = ", ".join("/".join(str(a) for a in fa) for fa in g["first_actions"])
                wall = ", ".join(f"{w:.0f}" for w in g["wall_s"])
                rows.append([g["label"], f"`{u}`", f"{g['steps']:,}", f"{row['median']:.4f} [{row['q1']:.4f}, "
                             f"{row['q3']:.4f}]", f"{row['optimum']:.4f}", f"{row['median_fraction']:.3f}",
                             _fmt_step(g["first_step_median_at_099"]), seeds, actions, wall])
        lines += [markdown_table(["algorithm", "utility", "steps", "final greedy ESR, median [q1, q3]", "exact optimum",
                                  "fraction", "median first at 0.99", "per seed first at 0.99", "first action per seed",
                                  "wall-clock per seed (s)"], rows)]
    return "\n".join(lines) + "\n"


def table1_markdown(results: list[dict], seeds_planned: int | None = None) -> str:
    """Table 1: one row per utility, the exact optimum, and per algorithm the median final
    greedy ESR over seeds with its fraction of the optimum (from :func:`summarise`).

    With ``seeds_planned`` (a sweep in progress), a cell over fewer seeds says how many it has."""
    cell: dict[tuple[str, str], dict] = {}
    optimum: dict[str, float] = {}
    steps: dict[str, int] = {}
    seeds: dict[str, int] = {}
    for g in summarise("table1", results)["groups"]:
        steps[g["algo"]] = g["steps"]
        for u, row in g["utilities"].items():
            cell[(g["algo"], u)] = row
            optimum[u] = row["optimum"]
            seeds[g["algo"]] = max(seeds.get(g["algo"], 0), row["seeds"])
    algos = [a for a in ("distributed", "mo-cdqn", "eupg", "mocac") if a in steps]
    head = ["utility", "exact optimum",
            *(f"{LABELS[a]} ({steps[a]:,} steps{' in all' if a == 'distributed' else ''})" for a in algos)]
    rows = []
    for i, u in enumerate(TABLE1_UTILITIES, start=1):
        cells = [f"u{i} `{u}`", f"{optimum[u]:.4f}" if u in optimum else "-"]
        for a in algos:
            row = cell.get((a, u))
            part = (f"; {row['seeds']} of {seeds_planned} seeds" if row is not None and seeds_planned
                    and row["seeds"] < seeds_planned else "")
            cells.append("-" if row is None else f"{row['median']:.4f} ({row['median_fraction']:.3f}{part})")
        rows.append(cells)
    n = f"{seeds_planned} planned per cell" if seeds_planned else ", ".join(f"{LABELS[a]} {seeds[a]}" for a in algos)
    note = (f"Median over seeds ({n}) of the final greedy ESR on Fruit-Tree depth 7, objectives 0 and 1, gamma 0.99; "
            "in brackets the fraction of the exact optimum (1 = optimal)" + ("; a dash: no seed stored yet." if seeds_planned else "."))
    lines = [markdown_table(head, rows).rstrip("\n"), "", note]
    return "\n".join(lines) + "\n"


def _ft6_label(algo: str, config: dict) -> str:
    if config.get("representation") == "particles":
        return f"{LABELS[algo]} (particles)"
    if algo == "mocac" and "atoms_per_objective" in config:
        return f"MOCAC ({config['atoms_per_objective']} atoms per objective)"
    return LABELS[algo] + (" (categorical)" if algo in ("mo-cdqn", "distributed") else "")


def _ft6_groups(results: list[dict]) -> dict[tuple[int, str], dict[str, list[dict]]]:
    """ft6's single-utility runs as ``{(objectives, utility): {label: [results]}}``."""
    out: dict[tuple[int, str], dict[str, list[dict]]] = {}
    for r in results:
        sp = r["spec"]
        if sp["algo"] == "distributed":
            continue
        key = (len(sp["task"]["objectives"]), sp["utilities"][0])
        out.setdefault(key, {}).setdefault(_ft6_label(sp["algo"], sp.get("config", {})), []).append(r)
    return dict(sorted(out.items(), key=lambda kv: (-kv[0][0], kv[0][1] != "product", kv[0][1])))


def _final_fractions(rs: list[dict]) -> dict[str, list[float]]:
    """``{utility: [final fraction of the optimum of every seed]}``."""
    out: dict[str, list[float]] = {}
    for r in rs:
        last = max(int(row["steps"]) for row in r["curve"])
        for row in r["curve"]:
            if int(row["steps"]) == last:
                out.setdefault(row["utility"], []).append(float(row["fraction"]))
    return out


def ft6_markdown(results: list[dict]) -> str:
    """ft6's tables: per number of objectives and utility, the exact optimum and each algorithm's final
    greedy ESR (median over seeds, its fraction of the optimum, when the median first reached 0.99); then the
    3-objective check, the particles against the categorical grid per utility of one Distributed run."""
    rows = []
    for (d, u), by_label in _ft6_groups(results).items():
        for label, rs in by_label.items():
            finals = [float(row["greedy_esr"]) for r in rs for row in r["curve"]
                      if int(row["steps"]) == max(int(x["steps"]) for x in r["curve"])]
            optimum = float(rs[0]["curve"][-1]["optimum"])
            med = statistics.median(finals)
            frac = _final_fractions(rs)[u]
            rows.append([str(d), f"`{u}`", f"{optimum:.4f}", label, f"{rs[0]['spec']['steps']:,}", f"{len(rs)}",
                         f"{med:.4f}", f"{fraction_of_optimum(med, optimum):.3f}",
                         f"{min(frac):.3f}..{max(frac):.3f}", _fmt_step(_median_first_step(rs)),
                         f"{statistics.median(r['wall_s'] for r in rs):,.0f}"])
    lines = [markdown_table(["objectives", "utility", "exact optimum", "algorithm", "steps", "seeds",
                             "final greedy ESR (median)", "fraction", "fraction, seeds' range", "median first at 0.99",
                             "wall-clock (s, median)"], rows).rstrip("\n"), "",
             f"Fruit-Tree depth 7, gamma 0.99, the first d of its six nutrients; MOCAC's critic on a grid of "
             f"{FT6_MOCAC_ATOMS} atoms per objective ({FT6_MOCAC_ATOMS}^6 = {FT6_MOCAC_ATOMS ** 6:,}: 11 per objective, "
             f"as at 3, would be 1,771,561), MO-CDQN with 64 particles per action.", ""]
    by_tag: dict[str, list[dict]] = {}
    for r in results:
        if r["spec"]["algo"] == "distributed":
            by_tag.setdefault(r["spec"]["tag"], []).append(r)
    if by_tag:
        cat, par = (_final_fractions(by_tag.get(t, [])) for t in ("d3-categorical", "d3-particles"))
        rows = []
        for u in FT3_TABLE1_UTILITIES:
            c = statistics.median(cat[u]) if u in cat else None
            q = statistics.median(par[u]) if u in par else None
            rows.append([f"`{u}`", "-" if c is None else f"{c:.4f}", "-" if q is None else f"{q:.4f}",
                         "-" if c is None or q is None else f"{q - c:+.4f}"])
        n = ", ".join(f"{name} {len(by_tag.get(t, []))}" for name, t in (("grid", "d3-categorical"),
                                                                        ("particles", "d3-particles")))
        lines += [f"3 objectives, Table 1's utilities generalised, one Distributed MO-CDQN run of five learners per "
                  f"representation (seeds: {n}; median final fraction of the exact optimum):", "",
                  markdown_table(["utility", "categorical grid (11^3 atoms)", "particles (64)", "particles - grid"],
                                 rows).rstrip("\n"), ""]
    return "\n".join(lines) + "\n"


def ft6_figure(results: list[dict]) -> Figure:
    """One panel per (objectives, utility): the fraction of the exact optimum over training (median and
    quartiles over seeds) of each algorithm."""
    groups = _ft6_groups(results)
    fig = Figure(figsize=(4.2 * len(groups), 3.8))
    axes = fig.subplots(1, len(groups), squeeze=False)[0]
    for ax, ((d, u), by_label) in zip(axes, groups.items()):
        for label, rs in by_label.items():
            by_step: dict[int, list[float]] = {}
            for r in rs:
                for row in r["curve"]:
                    by_step.setdefault(int(row["steps"]), []).append(float(row["fraction"]))
            steps = sorted(by_step)
            q = [_quantiles(by_step[s]) for s in steps]
            line, = ax.plot(steps, [m for _, m, _ in q], label=label, lw=1.5)
            ax.fill_between(steps, [lo for lo, _, _ in q], [hi for _, _, hi in q], alpha=0.25, color=line.get_color(), lw=0)
        ax.axhline(1.0, ls="--", color="black", lw=1, label="exact optimum")
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())     # decades only: the minor labels overlap
        ax.set_title(f"Fruit-Tree, {d} objectives, {u}", fontsize=10)
        ax.set_xlabel("environment steps")
        ax.set_ylabel("fraction of the exact optimum")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _figure2(result: dict, stem: Path) -> list[Path]:
    """The paper's Figure 2 from a stored run: one heatmap per action at the start state."""
    d = result["distributions"][0]
    ys, xs = (np.asarray(a) for a in d["axes"])
    panels = [Heatmap(action_title(d["action_names"][a], a == d["greedy_action"], d["expected_return"][a],
                                   d["expected_utility"][a]), np.asarray(d["grids"][a]), ys, xs)
              for a in range(len(d["grids"]))]
    fig = figure2_figure(panels, f"return: {d['objective_names'][1]}", f"return: {d['objective_names'][0]}",
                         f"toy MO-MDP: learned Z(s0, a), utility {d['utility']} (seed {result['spec']['seed']})")
    return save_figure(fig, stem)
