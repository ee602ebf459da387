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
