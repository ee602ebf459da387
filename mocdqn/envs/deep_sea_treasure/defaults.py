"""MO-CDQN's tuned hyper-parameters on Deep-Sea-Treasure.

Sparse: every treasure under the debt scores the penalty, and the optimum needs the one 19-step
path to 23.7. Temporally-extended exploration reaches the deep treasures, and conditioning
relabelling teaches every cell what it is worth at the early times the deadline rewards, which
exploration alone rarely visits (see mocdqn.learn.replay).
"""

#: The utility the dashboard's training form suggests (the paper's debt and deadline, Sec. 5.3.2).
UTILITY = "dst-debt:debt=20,deadline=19"

CONFIG = dict(hidden=(128, 64), learning_rate=1e-3, batch_size=64, buffer_size=100_000,
              learning_starts=1_000, train_frequency=2, tau=0.05, temperature=1.0,
              epsilon_start=1.0, epsilon_end=0.1, exploration_fraction=0.8,
              exploration_duration=2.0, relabel_fraction=0.5, eval_every=5_000, eval_episodes=5)
