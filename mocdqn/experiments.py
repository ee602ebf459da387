"""The paper's experimental settings, named once (benchmarks, shipped agents and `reproduce` use these).

Table 1 (paper Section 5.3.4): Fruit-Tree depth 7 restricted to its first two objectives,
gamma 0.99, five utilities. The paper does not give u4's weights nor u5's weights and
ideal point (READING-NOTES item 11); ours are:

- u4 = ``ggi:w=0.7,0.3``: 0.7 x the smaller return + 0.3 x the larger (a fairness-leaning
  generalised Gini welfare);
- u5 = ``ideal-distance:w=0.5,0.5,ideal=10,10``: -(0.5 (10 - r0) + 0.5 (10 - r1))^2, the
  paper's formula verbatim, with the ideal point just above the best single nutrient value.
"""
from __future__ import annotations

TABLE1_UTILITIES: tuple[str, ...] = (
    "max",
    "min",
    "product",
    "ggi:w=0.7,0.3",
    "ideal-distance:w=0.5,0.5,ideal=10,10",
)

#: Deep-Sea-Treasure family of the dashboard and of issue #3: debt 20, deadlines 15 to 19.
DST_DEADLINE_FAMILY = "dst-debt:debt=20,deadline=15..19"

#: Its support: treasures 0..24 and a time axis of 26 atoms, -25..0 (one atom per step, past
#: every deadline of the family; the default -50..0 doubles the cost of an update for
#: nothing these utilities can tell apart).
DST_FAMILY_SUPPORT = dict(v_min=(0.0, -25.0), v_max=(24.0, 0.0), n_atoms=(25, 26))

#: Its hyper-parameters beyond the Deep-Sea-Treasure defaults. The optimal continuation
#: switches sharply with time (at cell (6, 8) three steps down to 22.4 when on time for
#: deadline 17, left to 20.3 when late), which a single t / horizon input blends across
#: neighbouring times: one input per time step keeps them apart. Margins are small (deadline
#: 16: 22.4 one step late is worth 0.4 against 20.3 on time, 0.3), so the step size anneals
#: to 1e-4 over the budget to let the categorical fits settle.
DST_FAMILY_CONFIG = dict(time_features="onehot", learning_rate_end=1e-4)
