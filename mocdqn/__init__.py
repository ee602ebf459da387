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

The layers, bottom up: ``core`` (support, projection), ``utilities``, ``envs`` (one folder per
environment), ``learn`` (config, network, replay, targets, agent, trainer), ``exact`` (oracle,
walks through the model), ``evaluation``, ``baselines``, ``io`` (files, checkpoints, logs,
figures), ``training`` (runs), ``experiments`` (the paper's sweeps), ``cli``.
"""
from .core import Support, SupportError, project  # noqa: E402
from .envs import Task, TaskError, make_task  # noqa: E402
from .evaluation import evaluate, exact_greedy_esr, greedy_path, total_variation, true_return_distribution  # noqa: E402
from .exact.oracle import exact_optimum, fraction_of_optimum  # noqa: E402
from .io.checkpoint import CheckpointError, Timeline, load, load_timeline, save  # noqa: E402
from .learn.agent import Agent, ReturnDistribution, UndefinedGreedyAction, greedy_actions  # noqa: E402
from .learn.config import Config, ConfigError, default_config  # noqa: E402
from .training import train  # noqa: E402
from .utilities import Utility, UtilityError, utility  # noqa: E402
from .version import __version__  # noqa: F401 - the public version

__all__ = ["Agent", "CheckpointError", "Timeline", "load_timeline", "Config", "ConfigError", "ReturnDistribution",
           "Support", "SupportError", "Task", "TaskError", "Utility", "UtilityError", "default_config", "evaluate",
           "exact_greedy_esr", "exact_optimum", "fraction_of_optimum", "greedy_path", "load", "make_task", "project", "save",
           "total_variation", "train", "true_return_distribution", "UndefinedGreedyAction", "greedy_actions", "utility"]
