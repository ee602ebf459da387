"""Static figures with matplotlib's object API (no pyplot state, no backend to choose): the paper's
Figure 2 and learning curves, written as PNG and SVG."""
from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .files import atomic_write_bytes


@dataclass(frozen=True)
class Heatmap:
    """One panel of Figure 2: an action's joint distribution over two objectives' atoms."""

    title: str
    grid: np.ndarray        # [n_y, n_x] probabilities
    ys: np.ndarray          # [n_y] atoms of the Y objective
    xs: np.ndarray          # [n_x] atoms of the X objective


def _edges(atoms: np.ndarray) -> np.ndarray:
    """Cell edges centred on the atoms: half a spacing either side (an atom is a point of the grid)."""
    step = atoms[1] - atoms[0] if len(atoms) > 1 else 1.0
    return np.append(atoms - step / 2, atoms[-1] + step / 2)


def figure2_figure(panels: Sequence[Heatmap], x_label: str, y_label: str, title: str) -> Figure:
    """The paper's Figure 2: one heatmap per action, colour = probability, cells centred on atoms."""
    fig = Figure(figsize=(4.2 * len(panels), 3.8))
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for panel, ax in zip(panels, axes):
        mesh = ax.pcolormesh(_edges(panel.xs), _edges(panel.ys), panel.grid, cmap="viridis", vmin=0.0,
                             vmax=max(1e-9, float(np.max(panel.grid))), shading="flat")
        fig.colorbar(mesh, ax=ax, label="probability")
        ax.set_title(panel.title, fontsize=9)
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def action_title(name: str, greedy: bool, expected_return: Sequence[float], expected_utility: float) -> str:
    er = ", ".join(f"{v:.2f}" for v in expected_return)
    return f"{name}{' (ESR-greedy)' if greedy else ''}\nE[Z]=({er}), E[u]={expected_utility:.2f}"


def figure2(agent, path: str | Path, *, obs=None, accrued=None, t: int = 0, objectives: Sequence[int] = (0, 1),
            learner: int | None = None, dpi: int = 150) -> Path:
    """One heatmap per action of the learned joint distribution over two objectives at a state.

    As in the paper's Figure 2: Y axis the first objective of ``objectives``, X axis the
    second, one cell per atom pair (other objectives marginalised), colour = probability.
    Each panel's title gives the action, its expected return and expected utility; the
    ESR-greedy action is marked.
    """
    task = agent.task
    if obs is None:
        obs = task.observation(task.initial_state())
    dist = agent.return_distribution(obs, accrued, t, learner=learner)
    y_obj, x_obj = objectives
    panels = [Heatmap(action_title(task.action_names[a], a == dist.greedy_action, dist.expected_return[a],
                                   dist.expected_utility[a]),
                      dist.marginal(a, (y_obj, x_obj)), agent.support.axis(y_obj), agent.support.axis(x_obj))
              for a in range(dist.probs.shape[0])]
    state = np.asarray(obs).tolist()
    fig = figure2_figure(panels, f"return: {task.objective_names[x_obj]}", f"return: {task.objective_names[y_obj]}",
                         f"{task.name}: learned Z(s={state}, a), utility {dist.utility.spec}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "png", dpi=dpi)
    atomic_write_bytes(path, buf.getvalue())
    return path


def save_figure(fig: Figure, stem: Path, dpi: int = 150) -> list[Path]:
    """``stem.png`` and ``stem.svg``, each written atomically."""
    paths = []
    for ext in ("png", "svg"):
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, dpi=dpi)
        atomic_write_bytes(stem.with_suffix(f".{ext}"), buf.getvalue())
        paths.append(stem.with_suffix(f".{ext}"))
    return paths
