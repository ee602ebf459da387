"""mocdqn: distributional multi-objective RL under the Expected Scalarized Return.

Public API (stable)::

    import mocdqn
    s = mocdqn.Support(v_min=[0, 0], v_max=[10, 10], n_atoms=[11, 11]); s.atoms  # [K, d]
    mocdqn.project(probs, rewards, discounts, s)        # torch in, torch out, [B, K]
    u = mocdqn.utility("dst-debt:debt=20,deadline=19")   # or utility({"name":..., "params":...})
    task = mocdqn.make_task("deep-sea-treasure")
    mocdqn.exact_optimum(task, u).value                  # 3.7
    agent = mocdqn.train(task, u, steps=100_000, seed=0, out="runs/dst")
    agent = mocdqn.load("runs/dst")
    dist = agent.return_distribution(obs, accrued, t)   # .probs numpy [A, K], .atoms numpy [K, d]
    agent.act(obs, accrued, t, greedy=True)             # int
"""
__version__ = "0.1.0"

from .agent import Agent, ReturnDistribution  # noqa: E402
from .checkpoint import CheckpointError, Timeline, load, load_timeline, save  # noqa: E402
from .config import Config, ConfigError, default_config  # noqa: E402
from .envs import Task, TaskError, make_task  # noqa: E402
from .evaluation import evaluate, exact_greedy_esr, greedy_path, total_variation, true_return_distribution  # noqa: E402
from .oracle import exact_optimum, fraction_of_optimum  # noqa: E402
from .projection import project  # noqa: E402
from .support import Support, SupportError  # noqa: E402
from .utilities import Utility, UtilityError, utility  # noqa: E402


def train(task, utility=None, *, utilities=None, steps: int, seed: int = 0, config: Config | None = None,
          support: Support | None = None, out=None, progress: bool = False, **task_kwargs) -> Agent:
    """Train MO-CDQN (one utility) or Distributed MO-CDQN (``utilities=[...]``); returns the agent.

    ``task`` is a :class:`Task` or an environment name (then ``objectives=``, ``map=``,
    ``gamma=``, ``horizon=`` may be given). With ``out``, logs and checkpoints go there.
    """
    from .training import train_run

    if isinstance(task, str):
        task = make_task(task, **task_kwargs)
    if (utility is None) == (utilities is None):
        raise ValueError("utility: give exactly one of utility= or utilities=[...]")
    us = [utility] if utility is not None else list(utilities)
    return train_run(task, us, steps=steps, seed=seed, config=config, support=support, out=out,
                     progress=progress).agent


__all__ = ["Agent", "CheckpointError", "Timeline", "load_timeline", "Config", "ConfigError", "ReturnDistribution",
           "Support", "SupportError", "Task", "TaskError", "Utility", "UtilityError", "default_config", "evaluate",
           "exact_greedy_esr", "exact_optimum", "fraction_of_optimum", "greedy_path", "load", "make_task", "project", "save",
           "total_variation", "train", "true_return_distribution", "utility"]
