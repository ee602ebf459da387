"""The paper's experiments as plans of independent runs (Sec. 5.3): one :class:`RunSpec` per training run."""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from typing import Any

from ..algorithms import ALGORITHMS, LABELS
from .paper import TABLE1_UTILITIES

#: The paper's experiments (``reproduce all``).
EXPERIMENTS = ("fig2", "fig3a", "fig3b", "fig3c", "table1")
#: Beyond the paper: Fruit-Tree with all six objectives, the particle representation against the baselines.
BEYOND = ("ft6",)
BACKENDS = ("local", "ray")

TOY_UTILITY = "product"                          # Sec. 5.3.1
DST_UTILITY = "dst-debt:debt=20,deadline=19"     # Sec. 5.3.2 (READING-NOTES items 9-10)
FT3_UTILITY = "product"                          # Sec. 5.3.2, objectives 0, 1, 2


class ReproduceError(ValueError):
    """A bad argument of ``reproduce``; the message names it and what is allowed."""


@dataclass(frozen=True)
class RunSpec:
    """One training run of a sweep: everything :func:`execute` needs, JSON-serialisable."""

    experiment: str
    algo: str
    env: str
    utilities: tuple[str, ...]
    steps: int
    seed: int
    eval_every: int
    eval_episodes: int
    task: dict = field(default_factory=dict)
    #: which learner's / utility's tag names the run (table1's single-policy runs: u1..u5)
    tag: str = ""
    #: hyper-parameters beyond the algorithm's defaults (MO-CDQN: Config fields; MOCAC: its critic's grid as
    #: ``{"atoms_per_objective": n}``); empty for the paper's experiments, whose keys it leaves unchanged
    config: dict = field(default_factory=dict)

    @property
    def run_id(self) -> str:
        tag = f"-{self.tag}" if self.tag else ""
        return f"{self.experiment}/{self.algo}{tag}/seed-{self.seed}"

    def to_json(self) -> dict:
        out = asdict(self)
        out["utilities"] = list(self.utilities)
        if not out["config"]:
            del out["config"]          # the keys of the runs stored before the field existed stay theirs
        return out

    @classmethod
    def from_json(cls, data: dict) -> RunSpec:
        data = dict(data)
        data["utilities"] = tuple(data["utilities"])
        return cls(**data)

    def key(self) -> str:
        """A digest of the spec: a stored result is reused only for exactly this spec."""
        return hashlib.sha256(json.dumps(self.to_json(), sort_keys=True).encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------------------ protocols
#: Budgets per experiment: (full, quick). Steps are environment steps.
PROTOCOLS: dict[str, dict[str, Any]] = {
    # Sec. 5.3.1: 1,250 two-step episodes, the average scalarised return recorded after every episode
    "fig2": {"full": dict(seeds=1, steps=2_500), "quick": dict(seeds=1, steps=2_500)},
    "fig3a": {"full": dict(seeds=5, steps=2_500, eval_every=2, eval_episodes=50),
              "quick": dict(seeds=2, steps=2_500, eval_every=50, eval_episodes=50)},
    # Sec. 5.3.2 DST: MO-CDQN 100k, baselines 200k, evaluation every 1k
    "fig3b": {"full": dict(seeds=5, steps=100_000, baseline_steps=200_000, eval_every=1_000, eval_episodes=5),
              "quick": dict(seeds=2, steps=40_000, baseline_steps=50_000, eval_every=2_500, eval_episodes=5)},
    # Sec. 5.3.2 Fruit-Tree: MO-CDQN 500k, baselines 1M, evaluation every 5k over 100 episodes, 11 seeds
    "fig3c": {"full": dict(seeds=11, steps=500_000, baseline_steps=1_000_000, eval_every=5_000, eval_episodes=100),
              "quick": dict(seeds=2, steps=40_000, baseline_steps=40_000, eval_every=2_500, eval_episodes=20)},
    # Sec. 5.3.3: single-policy 500k per utility, distributed 500k in all, on-policy baselines 1M, 5 repeats
    "table1": {"full": dict(seeds=5, steps=500_000, baseline_steps=1_000_000, eval_every=5_000, eval_episodes=10),
               "quick": dict(seeds=1, steps=25_000, baseline_steps=25_000, eval_every=5_000, eval_episodes=10)},
    # beyond the paper: MO-CDQN with particles 50k (the target: 0.99 of the optimum within 200k), baselines 1M
    "ft6": {"full": dict(seeds=5, steps=50_000, baseline_steps=1_000_000, eval_every=2_500, eval_episodes=10),
            "quick": dict(seeds=1, steps=15_000, baseline_steps=15_000, eval_every=2_500, eval_episodes=10)},
}

#: ft6's utilities: ``product`` and a generalised Gini welfare with weights decreasing over the six sorted
#: returns (the poorest nutrient weighs most), on all six objectives; ``product`` on the first 4 and 5.
FT6_UTILITIES = {"product": "product", "ggi": "ggi:w=6,5,4,3,2,1"}
#: ft6's 3-objective check: Table 1's utilities generalised to three objectives, one Distributed MO-CDQN run
#: per representation (the particles within 0.01 of the categorical grid).
FT3_TABLE1_UTILITIES = ("max", "min", "product", "ggi:w=0.5,0.3,0.2", "ideal-distance:w=1,1,1,ideal=10,10,10")
#: MOCAC's critic is a categorical grid too: 11 atoms per objective would be 1,771,561 at six; 4 per objective
#: (4,096 atoms) keeps its cost near the 3-objective grid's.
FT6_MOCAC_ATOMS = 4
PARTICLES = {"representation": "particles", "n_particles": 64}


def plan(experiment: str, *, seeds: int | None = None, quick: bool = False) -> list[RunSpec]:
    """The runs of one experiment (or of ``"all"``) under the paper's protocol, or scaled down."""
    if experiment == "all":
        return [r for e in EXPERIMENTS for r in plan(e, seeds=seeds, quick=quick)]
    if experiment not in PROTOCOLS:
        raise ReproduceError(f"experiment: unknown {experiment!r}; allowed: {', '.join(EXPERIMENTS)}, all (the paper's), "
                             f"{', '.join(BEYOND)} (beyond it)")
    if seeds is not None and (isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= 100):
        raise ReproduceError(f"seeds: must be a whole number in [1, 100], got {seeds!r}")
    p = PROTOCOLS[experiment]["quick" if quick else "full"]
    n = seeds or p["seeds"]
    runs: list[RunSpec] = []

    def add(algo, env, utilities, steps, task=None, tag="", eval_every=None, eval_episodes=None, config=None):
        for s in range(n):
            runs.append(RunSpec(experiment, algo, env, tuple(utilities), steps, s,
                                eval_every or p.get("eval_every", steps), eval_episodes or p.get("eval_episodes", 50),
                                dict(task or {}), tag, dict(config or {})))

    if experiment == "fig2":
        add("mo-cdqn", "toy", [TOY_UTILITY], p["steps"], eval_every=p["steps"], eval_episodes=50)
    elif experiment == "fig3a":
        for algo in ("mo-cdqn", "mocac", "eupg", "nsw-q"):
            add(algo, "toy", [TOY_UTILITY], p["steps"])
    elif experiment == "fig3b":
        add("mo-cdqn", "deep-sea-treasure", [DST_UTILITY], p["steps"])
        for algo in ("mocac", "eupg"):
            add(algo, "deep-sea-treasure", [DST_UTILITY], p["baseline_steps"])
    elif experiment == "fig3c":
        task = {"objectives": [0, 1, 2]}
        add("mo-cdqn", "fruit-tree", [FT3_UTILITY], p["steps"], task)
        for algo in ("mocac", "eupg"):
            add(algo, "fruit-tree", [FT3_UTILITY], p["baseline_steps"], task)
    elif experiment == "table1":
        task = {"objectives": [0, 1]}
        add("distributed", "fruit-tree", TABLE1_UTILITIES, p["steps"], task)
        for i, u in enumerate(TABLE1_UTILITIES, start=1):
            add("mo-cdqn", "fruit-tree", [u], p["steps"], task, tag=f"u{i}")
            for algo in ("eupg", "mocac"):
                add(algo, "fruit-tree", [u], p["baseline_steps"], task, tag=f"u{i}")
    elif experiment == "ft6":
        six = {"objectives": list(range(6))}
        for tag, u in FT6_UTILITIES.items():
            add("mo-cdqn", "fruit-tree", [u], p["steps"], six, tag=tag, config=PARTICLES)
            add("eupg", "fruit-tree", [u], p["baseline_steps"], six, tag=tag)
            add("mocac", "fruit-tree", [u], p["baseline_steps"], six, tag=tag,
                config={"atoms_per_objective": FT6_MOCAC_ATOMS})
        for d in (4, 5):
            add("mo-cdqn", "fruit-tree", ["product"], p["steps"], {"objectives": list(range(d))}, tag=f"product-d{d}",
                config=PARTICLES)
        three = {"objectives": [0, 1, 2]}
        add("distributed", "fruit-tree", FT3_TABLE1_UTILITIES, p["steps"], three, tag="d3-categorical")
        add("distributed", "fruit-tree", FT3_TABLE1_UTILITIES, p["steps"], three, tag="d3-particles", config=PARTICLES)
    return runs


__all__ = ["ALGORITHMS", "BACKENDS", "BEYOND", "EXPERIMENTS", "FT3_TABLE1_UTILITIES", "FT6_MOCAC_ATOMS", "FT6_UTILITIES",
           "LABELS", "PARTICLES", "PROTOCOLS", "ReproduceError", "RunSpec", "plan"]
