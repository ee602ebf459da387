"""Conditioning: a utility family whose parameters range over intervals, for a utility-conditioned agent.

A conditioned agent learns ``Z(s, a | G_acc, t, theta)``, the return distribution of the
theta-greedy policy, for every parameter vector ``theta`` of a range (:mod:`mocdqn.learn.agent`). The
range is written like a family spec (:mod:`.spec`), with continuous ranges instead of sweeps::

    dst-debt:debt=5..23.7,deadline=10..25     debt and deadline anywhere in their intervals
    weighted:w=simplex                        any weight vector (entries >= 0, summing to 1)
    ggi:w=simplex
    ideal-distance:w=simplex,ideal=5..15      weights on the simplex, every ideal entry in [5, 15]
    nash:floor=0.001..1
    expr:where(r0 >= c, r0, r1) - k; c=0..5, k=1   the named number c ranges, k is fixed

``lo..hi`` is one closed interval (no ``/step`` and no ``|``: those make a family of learners).
Several families joined by ``|`` make one conditioning over all of them, ``weighted:w=simplex|ggi:w=simplex``
(:class:`ConditioningUnion`: theta also says which family, one-hot).
Parameters without a range keep one value (given, or the default). ``theta`` is the vector of the
ranged values, in the order written (a simplex or box vector contributes one entry per
objective); :meth:`Conditioning.evaluate` scores returns with one ``theta`` per sample in one
batched call, equal to the one-utility evaluation at that ``theta`` (bit for bit at float64).
"""
from __future__ import annotations

import itertools
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from .expr import compile_expr_batched
from .params import UtilityError, format_number, format_value, to_number
from .registry import Definition
from .spec import _tokens
from .utility import Utility, _build
from .utility import utility as make_utility

#: tolerance of "inside the range" and "on the simplex" (a slider's float, a JSON round trip)
RANGE_TOL = 1e-9
SIMPLEX_TOL = 1e-6


@dataclass(frozen=True)
class ParamRange:
    """One conditioned parameter: ``kind`` "scalar" (a number in [lo, hi]), "simplex" (a vector of
    ``size`` entries >= 0 summing to 1) or "box" (a vector, every entry in [lo, hi])."""

    name: str
    kind: str
    lo: float
    hi: float
    size: int

    def text(self) -> str:
        if self.kind == "simplex":
            return "simplex"
        return f"{format_number(self.lo)}..{format_number(self.hi)}"

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "lo": self.lo, "hi": self.hi, "size": self.size}


class _Ranges:
    """What a conditioning is compared and looked up by: its spec and number of objectives."""

    spec: str
    n_objectives: int

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and (self.spec, self.n_objectives) == (other.spec, other.n_objectives)

    def __hash__(self) -> int:
        return hash((self.spec, self.n_objectives))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.spec!r}, n_objectives={self.n_objectives})"

    def theta_of(self, u) -> np.ndarray:
        """``theta [dim]`` of a utility inside the ranges; UtilityError saying why otherwise."""
        reason = self.outside(u)
        if reason is not None:
            raise UtilityError(f"utility: {reason}")
        return self.nearest(u)


class Conditioning(_Ranges):
    """A utility family over ranges of its parameters; build one with :func:`condition`."""

    def __init__(self, definition: Definition, fixed: dict[str, Any], ranges: tuple[ParamRange, ...],
                 n_objectives: int, source: str | None, given: Sequence[str] = ()):
        self.definition = definition
        self.fixed = dict(fixed)            # every parameter without a range (defaults resolved)
        self._given = tuple(k for k in given if k in self.fixed and k != "expr")   # written in the spec
        self.ranges = ranges
        self.n_objectives = n_objectives
        self.source = source                # expr's expression, else None
        self.dim = sum(r.size for r in ranges)
        self._offsets = list(itertools.accumulate([0] + [r.size for r in ranges]))
        self.families = (definition.name,)
        self.home = self.utility_of(self.center())
        self._fixed_params = self.home._kernel_params(n_objectives)      # the unranged parameters, resolved once
        self._expr = None
        if source is not None:
            named = {k: v for k, v in self._fixed_params.items() if k != "expr"}
            self._expr = compile_expr_batched(source, n_objectives, named, tuple(r.name for r in ranges))

    # ------------------------------------------------------------------ text
    @property
    def name(self) -> str:
        return self.definition.name

    @property
    def spec(self) -> str:
        """The compact text; ``condition(c.spec) == c``."""
        parts = [f"{r.name}={r.text()}" for r in self.ranges]
        parts += [f"{k}={format_value(self.fixed[k])}" for k in self._given]
        if self.source is not None:
            return f"expr:{self.source}; " + ", ".join(parts)
        return f"{self.name}:" + ",".join(parts)

    def to_json(self) -> dict[str, Any]:
        return {"spec": self.spec, "name": self.name, "families": [self.name], "ranges": [r.to_json() for r in self.ranges],
                "fixed": {k: v for k, v in self.fixed.items() if k != "expr"}, "dim": self.dim,
                "home": self.home.to_json()}

    # ---------------------------------------------------------------- thetas
    def center(self) -> np.ndarray:
        """The middle of every range (the simplex's centre): ``[dim]``."""
        out = []
        for r in self.ranges:
            out.extend([1.0 / r.size] * r.size if r.kind == "simplex" else [(r.lo + r.hi) / 2.0] * r.size)
        return np.asarray(out, dtype=np.float64)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` thetas drawn uniformly from the ranges (the simplex: Dirichlet(1, ..., 1)): ``[n, dim]``."""
        cols = []
        for r in self.ranges:
            if r.kind == "simplex":
                cols.append(rng.dirichlet(np.ones(r.size), size=n))
            else:
                cols.append(rng.uniform(r.lo, r.hi, size=(n, r.size)))
        return np.concatenate(cols, axis=1)

    def inputs(self, theta: np.ndarray) -> np.ndarray:
        """The network's view of ``theta [n, dim]``: every entry scaled to [-1, 1] by its range, float32."""
        theta = np.asarray(theta, dtype=np.float64).reshape(-1, self.dim)
        out = np.empty_like(theta)
        for r, a, b in zip(self.ranges, self._offsets[:-1], self._offsets[1:]):
            lo, hi = (0.0, 1.0) if r.kind == "simplex" else (r.lo, r.hi)
            out[:, a:b] = (theta[:, a:b] - lo) / (hi - lo) * 2.0 - 1.0
        return out.astype(np.float32)

    def values(self, theta: Sequence[float]) -> dict[str, Any]:
        """The ranged parameters' values at one ``theta``."""
        theta = np.asarray(theta, dtype=np.float64).reshape(self.dim)
        out: dict[str, Any] = {}
        for r, a, b in zip(self.ranges, self._offsets[:-1], self._offsets[1:]):
            out[r.name] = float(theta[a]) if r.kind == "scalar" else [float(x) for x in theta[a:b]]
        return out

    def utility_of(self, theta: Sequence[float]) -> Utility:
        """The utility at one ``theta``."""
        return _build(self.definition, {**self.fixed, **self.values(theta)}, self.n_objectives)

    def outside(self, u) -> str | None:
        """Why ``u`` is not answered by this conditioning (another family, another fixed parameter, a value
        outside its range), or None when it is."""
        u = make_utility(u, n_objectives=self.n_objectives)
        if u.name != self.name:
            return f"{u.name!r} is not of the conditioned family {self.name!r}"
        params = u.params
        ranged = {r.name for r in self.ranges}
        for key, value in self.fixed.items():
            if key != "expr" and params.get(key) != value:
                return f"{key}={format_value(params.get(key))} differs from the conditioned {key}={format_value(value)}"
        if self.source is not None and params.get("expr") != self.source:
            return "its expression differs from the conditioned one"
        extra = set(params) - ranged - set(self.fixed) - {"expr"}
        if extra:
            return f"parameter {sorted(extra)[0]!r} is not one of the conditioned family's"
        for r in self.ranges:
            value = params.get(r.name)
            if r.kind == "scalar":
                if value is None or not (r.lo - RANGE_TOL <= value <= r.hi + RANGE_TOL):
                    return f"{r.name}={format_value(value)} is outside the trained range {r.text()}"
            elif r.kind == "simplex":
                w = np.asarray(value, dtype=np.float64)
                if w.min() < -SIMPLEX_TOL or abs(w.sum() - 1.0) > SIMPLEX_TOL:
                    return f"{r.name}={format_value(value)} is not on the simplex (entries >= 0, sum 1) it was trained on"
            else:
                w = np.asarray(value, dtype=np.float64)
                if w.min() < r.lo - RANGE_TOL or w.max() > r.hi + RANGE_TOL:
                    return f"{r.name}={format_value(value)} has entries outside the trained range {r.text()}"
        return None

    def nearest(self, u) -> np.ndarray:
        """The theta nearest to ``u``'s parameters (each clipped into its range; a vector off the simplex
        clipped at 0 and renormalised); the centre for a utility of another family."""
        u = make_utility(u, n_objectives=self.n_objectives)
        if u.name != self.name:
            return self.center()
        params, out = u.params, []
        for r, mid in zip(self.ranges, np.split(self.center(), self._offsets[1:-1])):
            value = params.get(r.name)
            if value is None:
                out.extend(mid.tolist())
            elif r.kind == "scalar":
                out.append(float(np.clip(value, r.lo, r.hi)))
            elif r.kind == "simplex":
                w = np.clip(np.asarray(value, dtype=np.float64), 0.0, None)
                out.extend((w / w.sum() if w.sum() > 0 else np.full(r.size, 1.0 / r.size)).tolist())
            else:
                out.extend(np.clip(np.asarray(value, dtype=np.float64), r.lo, r.hi).tolist())
        return np.asarray(out, dtype=np.float64)

    def probes(self, per_axis: int = 3, limit: int = 9) -> list[Utility]:
        """A small fixed grid of utilities across the ranges (what training evaluates against the exact
        optimum): per scalar or box range 5 %, 50 % and 95 % of the way, per simplex its centre and
        near each vertex; at most ``limit``, spread over the grid's product."""
        axes = []
        for r in self.ranges:
            if r.kind == "simplex":
                d = r.size
                near = [[0.8 if i == j else 0.2 / (d - 1) for i in range(d)] for j in range(d)] if d > 1 else []
                axes.append([[1.0 / d] * d] + near)
            else:
                fr = np.linspace(0.05, 0.95, per_axis)
                axes.append([[round(float(r.lo + f * (r.hi - r.lo)), 4)] * r.size for f in fr])
        grid = [sum(combo, []) for combo in itertools.product(*axes)]
        if len(grid) > limit:
            picks = np.linspace(0, len(grid) - 1, limit).round().astype(int)
            grid = [grid[i] for i in picks]
        return [self.utility_of(theta) for theta in grid]

    # ------------------------------------------------------------ evaluation
    def evaluate(self, returns: torch.Tensor, theta) -> torch.Tensor:
        """``u_theta_b(returns_b)`` for every sample b: ``returns [B, ..., d], theta [B, dim] -> [B, ...]``."""
        B, lead = returns.shape[0], returns.ndim - 2
        theta = torch.as_tensor(theta, dtype=returns.dtype, device=returns.device).reshape(B, self.dim)
        ranged = {}
        for r, a, b in zip(self.ranges, self._offsets[:-1], self._offsets[1:]):
            col = theta[:, a:b]
            ranged[r.name] = col.reshape((B,) + (1,) * lead) if r.kind == "scalar" else col.reshape((B,) + (1,) * lead + (r.size,))
        if self._expr is not None:
            return self._expr(returns, **ranged)
        kernel = self.definition.kernel
        fixed = self._fixed_params
        args = [ranged[n] if n in ranged else (returns.new_tensor(fixed[n]) if isinstance(fixed[n], list) else fixed[n])
                for n in kernel.params]
        return kernel.fn(returns, *args)


class ConditioningUnion(_Ranges):
    """Several conditioned families in one agent (``weighted:w=simplex|ggi:w=simplex``), with the interface of
    :class:`Conditioning`. ``theta = [one-hot family | each family's theta]``: a sample's utility is the
    family its one-hot picks, at that family's part of theta (the other parts are inputs the network learns
    to ignore; they stay at their centres where a utility sets them)."""

    def __init__(self, parts: Sequence[Conditioning]):
        self.parts = tuple(parts)
        self.n_objectives = self.parts[0].n_objectives
        self.families = tuple(p.name for p in self.parts)
        if len(set(self.families)) != len(self.families):
            raise UtilityError(f"condition: family {sorted(self.families)[0]!r} is given twice; join different families with |")
        self.n_families = len(self.parts)
        self.dim = self.n_families + sum(p.dim for p in self.parts)
        self._offsets = list(itertools.accumulate([self.n_families] + [p.dim for p in self.parts]))
        self.ranges = tuple(r for p in self.parts for r in p.ranges)
        self.home = self.parts[0].home
        self.source = None

    @property
    def name(self) -> str:
        return "|".join(self.families)

    @property
    def spec(self) -> str:
        return "|".join(p.spec for p in self.parts)

    def to_json(self) -> dict[str, Any]:
        return {"spec": self.spec, "name": self.name, "families": list(self.families),
                "ranges": [r.to_json() for r in self.ranges], "fixed": {}, "dim": self.dim, "home": self.home.to_json(),
                "parts": [p.to_json() for p in self.parts]}

    def _part(self, u) -> int | None:
        name = make_utility(u, n_objectives=self.n_objectives).name
        return self.families.index(name) if name in self.families else None

    def _compose(self, family: int, thetas: Sequence[np.ndarray]) -> np.ndarray:
        onehot = np.zeros(self.n_families)
        onehot[family] = 1.0
        return np.concatenate([onehot, *thetas])

    def center(self) -> np.ndarray:
        return self._compose(0, [p.center() for p in self.parts])

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        family = rng.integers(self.n_families, size=n)
        onehot = np.eye(self.n_families)[family]
        return np.concatenate([onehot, *(p.sample(rng, n) for p in self.parts)], axis=1)

    def inputs(self, theta: np.ndarray) -> np.ndarray:
        theta = np.asarray(theta, dtype=np.float64).reshape(-1, self.dim)
        cols = [(theta[:, :self.n_families] * 2.0 - 1.0).astype(np.float32)]
        for p, a, b in zip(self.parts, self._offsets[:-1], self._offsets[1:]):
            cols.append(p.inputs(theta[:, a:b]))
        return np.concatenate(cols, axis=1)

    def _split(self, theta) -> tuple[int, np.ndarray]:
        theta = np.asarray(theta, dtype=np.float64).reshape(self.dim)
        k = int(np.argmax(theta[:self.n_families]))
        return k, theta[self._offsets[k]:self._offsets[k + 1]]

    def utility_of(self, theta: Sequence[float]) -> Utility:
        k, own = self._split(theta)
        return self.parts[k].utility_of(own)

    def outside(self, u) -> str | None:
        k = self._part(u)
        if k is None:
            return f"{make_utility(u, n_objectives=self.n_objectives).name!r} is not of the conditioned families {', '.join(self.families)}"
        return self.parts[k].outside(u)

    def nearest(self, u) -> np.ndarray:
        k = self._part(u)
        if k is None:
            return self.center()
        return self._compose(k, [p.nearest(u) if i == k else p.center() for i, p in enumerate(self.parts)])

    def probes(self, per_axis: int = 3, limit: int = 9) -> list[Utility]:
        each = max(1, limit // self.n_families)
        return [u for p in self.parts for u in p.probes(per_axis, each)]

    def evaluate(self, returns: torch.Tensor, theta) -> torch.Tensor:
        B = returns.shape[0]
        theta = torch.as_tensor(theta, dtype=torch.float64, device=returns.device).reshape(B, self.dim)
        family = theta[:, :self.n_families].argmax(1)
        out = returns.new_empty(returns.shape[:-1])
        for k, (p, a, b) in enumerate(zip(self.parts, self._offsets[:-1], self._offsets[1:])):
            rows = torch.nonzero(family == k).flatten()
            if len(rows):
                out[rows] = p.evaluate(returns[rows], theta[rows, a:b])
        return out


#: a ``|`` that starts another family's spec (a utility name and ":"), not a sweep's alternative
_NEXT_FAMILY = re.compile(r"\s*\|\s*(?=[A-Za-z][\w-]*\s*:)")


def condition(spec: Conditioning | ConditioningUnion | str | dict, n_objectives: int) -> Conditioning | ConditioningUnion:
    """A :class:`Conditioning` from its text (see the module docstring) or its :meth:`~Conditioning.to_json`;
    several families joined by ``|`` give a :class:`ConditioningUnion`.

    Raises:
        UtilityError: naming the parameter and what is allowed.
    """
    if isinstance(spec, (Conditioning, ConditioningUnion)):
        if spec.n_objectives != n_objectives:
            raise UtilityError(f"condition: has {spec.n_objectives} objectives, the task {n_objectives}")
        return spec
    if isinstance(spec, dict):
        spec = spec.get("spec")
    if not isinstance(spec, str) or not spec.strip():
        raise UtilityError("condition: expected a spec such as 'dst-debt:debt=5..23.7,deadline=10..25' or 'weighted:w=simplex'")
    parts = _NEXT_FAMILY.split(spec.strip())
    if len(parts) > 1:
        return ConditioningUnion([_condition_one(part, n_objectives) for part in parts])
    return _condition_one(spec, n_objectives)


def _condition_one(spec: str, n_objectives: int) -> Conditioning:
    d, where, source, items = _tokens("condition", spec.strip())
    where = f"condition {d.name!r}"
    if d.fixed_d is not None and n_objectives != d.fixed_d:
        raise UtilityError(f"{where}: requires exactly {d.fixed_d} objectives, the task has {n_objectives}")
    fixed: dict[str, Any] = {"expr": source} if source is not None else {}
    ranges: list[ParamRange] = []
    seen: set[str] = set()
    for key, values in items:
        if key in seen:
            raise UtilityError(f"{where}: parameter {key!r} is given twice")
        seen.add(key)
        spec_of = d.spec_of(key)
        if source is None and spec_of is None:
            allowed = ", ".join(p.name for p in d.params) or "(none)"
            raise UtilityError(f"{where}: unknown parameter {key!r}; allowed: {allowed}")
        vector = spec_of is not None and spec_of.kind == "vector"
        joined = ",".join(values).strip()
        if "|" in joined or "/" in joined:
            raise UtilityError(f"{where}: parameter {key!r}: {joined!r} is a sweep; a conditioning range is one "
                               f"interval lo..hi (or 'simplex' for weights); sweeps make a family (--family)")
        if vector and joined.lower() == "simplex":
            ranges.append(ParamRange(key, "simplex", 0.0, 1.0, n_objectives))
        elif ".." in joined:
            if len(values) != 1:
                raise UtilityError(f"{where}: parameter {key!r}: write one range lo..hi, got {joined!r}")
            lo_text, _, hi_text = joined.partition("..")
            lo, hi = to_number(where, key, lo_text), to_number(where, key, hi_text)
            if not lo < hi:
                raise UtilityError(f"{where}: parameter {key!r}: range {joined!r} needs lo < hi")
            ranges.append(ParamRange(key, "box" if vector else "scalar", lo, hi, n_objectives if vector else 1))
        elif joined.lower() == "simplex":
            raise UtilityError(f"{where}: parameter {key!r}: 'simplex' is for weight vectors only")
        else:
            fixed[key] = values if vector else (values[0] if len(values) == 1 else joined)
    if not ranges:
        raise UtilityError(f"{where}: no parameter has a range; write e.g. 'debt=5..23.7' or 'w=simplex' "
                           f"(without a range, train for the utility itself)")
    # validated as utilities at both ends of every range (types, lengths, positivity)
    try:
        built = _build(d, {**fixed, **{r.name: (r.lo if r.kind == "scalar" else [r.lo] * r.size) for r in ranges
                                       if r.kind != "simplex"}}, n_objectives)
        _build(d, {**fixed, **{r.name: (r.hi if r.kind == "scalar" else [r.hi] * r.size) for r in ranges
                               if r.kind != "simplex"}}, n_objectives)
    except UtilityError as e:
        raise UtilityError(str(e).replace("utility", "condition", 1)) from None
    names = {r.name for r in ranges}
    kept = {k: v for k, v in built.params.items() if k not in names}
    return Conditioning(d, kept, tuple(ranges), n_objectives, source, given=[k for k, _ in items if k not in names])
