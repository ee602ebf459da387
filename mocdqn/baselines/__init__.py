"""The paper's ESR baselines in mocdqn's framework (Sec. 5.3): EUPG, MOCAC and NSW-Q-learning.

    from mocdqn.baselines import train_baseline
    policy, rows = train_baseline("eupg", task, u, steps=2_000, seed=0)
    policy.act(obs, accrued, t, greedy=True)     # int
    rows[-1]                                     # {"steps", "greedy_esr", "optimum", "fraction", "mean_return"}
"""
from .common import evaluate_policy
from .eupg import EUPG, EUPGConfig
from .mocac import MOCAC, MOCACConfig
from .nsw_q import NSWQ, NSWQConfig
from .registry import BASELINES, BaselineResult, make_learner, train_baseline

__all__ = [
           "BASELINES",
           "EUPG",
           "MOCAC",
           "NSWQ",
           "BaselineResult",
           "EUPGConfig",
           "MOCACConfig",
           "NSWQConfig",
           "evaluate_policy",
           "make_learner",
           "train_baseline",
]
