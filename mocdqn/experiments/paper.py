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

#: Its support. Treasure axis: 19.9 to 23.7 in steps of 0.1 (the map's precision), so the
#: treasures worth the debt (20.3, 22.4, 23.7) sit exactly on atoms instead of being split
#: between two (a learned 0.45/0.55 split where the projection gives 0.6/0.4 moves the
#: expected utility by 0.15, more than deadline 16's margin of 0.1); every treasure under
#: the debt clips to 19.9, which every utility of this family scores as the penalty (so
#: this support is for debt 20: a debt under 19.9 would need the full 0..24 axis). Time
#: axis: -25..0, one atom per step, past every deadline of the family.
DST_FAMILY_SUPPORT = dict(v_min=(19.9, -25.0), v_max=(23.7, 0.0), n_atoms=(39, 26))

#: Its hyper-parameters beyond the Deep-Sea-Treasure defaults. The optimal continuation
#: switches sharply with time (at cell (6, 8) three steps down to 22.4 when on time for
#: deadline 17, left to 20.3 when late), which a single t / horizon input blends across
#: neighbouring times; thermometer-coded time keeps the switch representable and lets the
#: rare early visits of a cell share what the later ones teach. Margins are small, so the
#: step size anneals to 1e-4 over the budget to let the categorical fits settle. Exploration
#: decays over the first 30% of the budget (the single-learner default is 80%): the learners'
#: own paths, 15 to 19 precise steps long, are then replayed often enough for their
#: distributions to become exact (with epsilon still at 0.7 at 50k steps they were not).
#: docs/dst-family.md has the experiments behind these choices, and what still fails.
DST_FAMILY_CONFIG = dict(time_features="thermometer", learning_rate_end=1e-4, exploration_fraction=0.3)
