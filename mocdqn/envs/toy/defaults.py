"""MO-CDQN's tuned hyper-parameters on the toy.

2-step episodes, 1,250 episodes in the paper's protocol. The stochastic branch is learned from
samples: a warm softmax keeps visiting it, and an annealed step size lets the network settle on
the empirical branch frequencies instead of chasing the last few batches.
"""

#: The utility the dashboard's training form suggests (the paper's, Sec. 5.3.1).
UTILITY = "product"

CONFIG = dict(hidden=(64, 64), learning_rate=1e-3, learning_rate_end=1e-5, batch_size=64, buffer_size=10_000,
              learning_starts=100, gradient_steps=2, tau=0.05, temperature=10.0, epsilon_start=1.0,
              epsilon_end=0.2, exploration_fraction=0.5, eval_every=250, eval_episodes=50)
