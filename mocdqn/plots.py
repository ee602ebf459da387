"""Static figures (matplotlib, headless): the paper's Figure 2 from a checkpoint."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def figure2(agent, path: str | Path, *, obs=None, accrued=None, t: int = 0, objectives: Sequence[int] = (0, 1),
            learner: int | None = None, dpi: int = 150) -> Path:
    """One heatmap per action of the learned joint distribution over two objectives at a state.

    As in the paper's Figure 2: Y axis the first objective of ``objectives``, X axis the
    second, one cell per atom pair (other objectives marginalised), colour = probability.
    Each panel's title gives the action, its expected return and expected utility; the
    ESR-greedy action is marked.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    task = agent.task
    if obs is None:
        obs = task.observation(task.initial_state())
    dist = agent.return_distribution(obs, accrued, t, learner=learner)
    y_obj, x_obj = objectives
    ys, xs = agent.support.axis(y_obj), agent.support.axis(x_obj)
    dy, dx = agent.support.delta[y_obj], agent.support.delta[x_obj]
    n_actions = dist.probs.shape[0]
    fig, axes = plt.subplots(1, n_actions, figsize=(4.2 * n_actions, 3.8), squeeze=False)
    for a, ax in enumerate(axes[0]):
        grid = dist.marginal(a, (y_obj, x_obj))  # [n_y, n_x]
        # cells centred on atoms: edges half a spacing either side
        mesh = ax.pcolormesh(np.append(xs - dx / 2, xs[-1] + dx / 2), np.append(ys - dy / 2, ys[-1] + dy / 2), grid,
                             cmap="viridis", vmin=0.0, vmax=max(1e-9, float(grid.max())), shading="flat")
        fig.colorbar(mesh, ax=ax, label="probability")
        er = ", ".join(f"{v:.2f}" for v in dist.expected_return[a])
        mark = " (ESR-greedy)" if a == dist.greedy_action else ""
        ax.set_title(f"{task.action_names[a]}{mark}\nE[Z]=({er}), E[u]={dist.expected_utility[a]:.2f}", fontsize=9)
        ax.set_xlabel(f"return: {task.objective_names[x_obj]}")
        ax.set_ylabel(f"return: {task.objective_names[y_obj]}")
    state = np.asarray(obs).tolist()
    fig.suptitle(f"{task.name}: learned Z(s={state}, a), utility {dist.utility.spec}", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
