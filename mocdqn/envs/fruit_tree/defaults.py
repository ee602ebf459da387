"""MO-CDQN's tuned hyper-parameters on Fruit-Tree (depth 7)."""

#: The utility the dashboard's training form suggests (the paper's u3).
UTILITY = "product"

CONFIG = dict(hidden=(128, 64), learning_rate=5e-4, batch_size=64, buffer_size=100_000,
              learning_starts=1_000, train_frequency=4, tau=0.01, temperature=1.0, epsilon_start=1.0,
              epsilon_end=0.05, exploration_fraction=0.3, eval_every=5_000, eval_episodes=10)
