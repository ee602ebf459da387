"""The paper's ESR baselines in mocdqn's framework (Sec. 5.3): EUPG, MOCAC and NSW-Q-learning.

    from mocdqn.baselines import train_baseline
    result = train_baseline("eupg", task, u, steps=2_000, seed=0)    # a mocdqn.evaluation.TrainResult
    result.policy.act(obs, accrued, t, greedy=True)                   # int
    result.history[-1]                                                # the last Evaluation (greedy ESR vs optimum)
"""
from .common import evaluate_policy
from .eupg import EUPG, EUPGConfig
from .mocac import MOCAC, MOCACConfig
from .nsw_q import NSWQ, NSWQConfig
from .registry import BASELINES, make_learner, train_baseline

__all__ = [
           "BASELINES",
           "EUPG",
           "MOCAC",
           "NSWQ",
           "EUPGConfig",
           "MOCACConfig",
           "NSWQConfig",
           "evaluate_policy",
           "make_learner",
           "train_baseline",
]
