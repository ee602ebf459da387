"""Utility (scalarisation) functions ``u: R^d -> R`` for the Expected Scalarized Return.

Every utility is batched and holds its own parameters::

    u = utility("ggi:w=0.7,0.3", n_objectives=2)
    u(returns)            # returns[..., d] -> [...], same float dtype and device

Built-ins (paper Sec. 5.3 and the Deep-Sea-Treasure scenario)::

    product                       prod_j r_j                                   (u3)
    min, max                      min_j r_j, max_j r_j                         (u2, u1)
    weighted(w)                   sum_j w_j r_j                 w: uniform 1/d
    ggi(w)                        sum_j w_j sort_asc(r)_j       w_j ~ 2^(d-1-j), sum 1 (u4)
    ideal-distance(w, ideal)      -(sum_j w_j (ideal_j - r_j))^2  w: 1/d, ideal: 10   (u5)
    nash(floor)                   sum_j log(max(r_j, floor))    floor: 1e-3
    dst-debt(debt, deadline, fee, penalty)   DST debt/deadline, d = 2
    expr(expr, <named numbers>)   a user expression, see :mod:`mocdqn.expr`

Specs accepted by :func:`utility`: a :class:`Utility`, a dict
``{"name": ..., "params": {...}}`` (``params`` optional), the same dict as a
JSON string, or a compact string with this grammar::

    spec   := NAME [":" ARGS]
    NAME   := one of UTILITY_NAMES; case-insensitive, "_" may replace "-"
    ARGS   := ITEM ("," ITEM)*                  (every built-in except expr)
    ITEM   := KEY "=" NUMBER                    starts parameter KEY
            | NUMBER                            appends to the previous KEY's list
    expr   := "expr:" SOURCE [";" KEY "=" NUMBER ("," KEY "=" NUMBER)*]

so commas separate both parameters and list elements, and everything after the
first ``:`` of an ``expr`` spec up to the first ``;`` is the expression::

    product
    dst-debt:debt=20,deadline=17,fee=2,penalty=-50
    ideal-distance:w=0.5,0.5,ideal=8,6
    expr:min(r0, 2*r1) - c; c=1, k=2

Whitespace around tokens is ignored. ``utility(u.spec) == u`` and
``utility(u.to_json()) == u`` hold for every utility.

Vector parameters have one entry per objective. With ``n_objectives`` known,
their lengths are checked and their defaults filled at construction; without
it, defaults are resolved when the utility is called, from
``returns.shape[-1]``, and a length mismatch raises :class:`UtilityError` then.
Until resolved, such a default is ``None`` in :attr:`Utility.params`.
"""

from __future__ import annotations

import itertools
import json
import keyword
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
import torch

from mocdqn.expr import ALLOWED_FUNCTIONS, ExprError, compile_expr, is_variable_name, parse_expr

__all__ = [
    "PARAMS_SCHEMA",
    "UTILITY_NAMES",
    "ParamSpec",
    "Threshold",
    "Utility",
    "UtilityError",
    "describe_utilities",
    "schema",
    "utility",
]


class UtilityError(ValueError):
    """A utility spec, parameter or input was rejected; the message names the culprit."""


Kernel = Callable[[torch.Tensor], torch.Tensor]  # float returns [..., d] -> [...]
ParamValue = float | list[float] | str | None


# --- the maths: pure batched functions ------------------------------------------------


def _product(returns: torch.Tensor) -> torch.Tensor:
    """[..., d] -> [...]: prod_j r_j."""
    return returns.prod(dim=-1)


def _minimum(returns: torch.Tensor) -> torch.Tensor:
    """[..., d] -> [...]: min_j r_j."""
    return returns.amin(dim=-1)


def _maximum(returns: torch.Tensor) -> torch.Tensor:
    """[..., d] -> [...]: max_j r_j."""
    return returns.amax(dim=-1)


def _weighted(returns: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """returns [..., d], w [d] -> [...]: sum_j w_j r_j."""
    return (returns * w).sum(dim=-1)


def _ggi(returns: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """returns [..., d], w [d] -> [...]: sum_j w_j sort_asc(r)_j (w_0 weighs the worst objective)."""
    return (returns.sort(dim=-1).values * w).sum(dim=-1)


def _ideal_distance(returns: torch.Tensor, w: torch.Tensor, ideal: torch.Tensor) -> torch.Tensor:
    """returns [..., d], w [d], ideal [d] -> [...]: -(sum_j w_j (ideal_j - r_j))^2.

    The paper's u5 verbatim: the square of the weighted *sum* of gaps, not a
    weighted squared distance, so gaps of opposite sign cancel.
    """
    return -((w * (ideal - returns)).sum(dim=-1) ** 2)


def _nash(returns: torch.Tensor, floor: float) -> torch.Tensor:
    """[..., d] -> [...]: sum_j log(max(r_j, floor)); the floor keeps log finite at r_j <= 0."""
    return torch.maximum(returns, torch.as_tensor(floor, dtype=returns.dtype)).log().sum(dim=-1)


# Discounted or float32 accumulations land a hair off integers (in float32 the
# spacing near 19 is 1.9e-6), so 19.000001 steps must still count as 19. The
# tolerance grows with the threshold's magnitude, like math.isclose.
_DST_TOL = 1e-6


def _dst_debt(returns: torch.Tensor, debt: float, deadline: float, fee: float, penalty: float) -> torch.Tensor:
    """[..., 2] -> [...]: Deep-Sea-Treasure debt/deadline utility.

    With treasure = r0 and time = -r1 (r1 is the negative fuel/time reward)::

        treasure - debt                                  if treasure >= debt and time <= deadline
        treasure - debt - ((time - deadline)^2 + fee)    if treasure >= debt and time > deadline
        penalty                                          if treasure < debt

    Example: (23.7, -19) -> 3.7; with deadline 17 -> 3.7 - (2^2 + 1) = -1.3.
    """
    treasure = returns[..., 0]
    time = -returns[..., 1]
    paid = treasure >= debt - _DST_TOL * (1.0 + abs(debt))
    on_time = time <= deadline + _DST_TOL * (1.0 + abs(deadline))
    kept = treasure - debt
    late = kept - ((time - deadline) ** 2 + fee)
    # zeros + penalty (not full_like) so that stacked per-learner penalties broadcast too
    return torch.where(paid, torch.where(on_time, kept, late), torch.zeros_like(kept) + penalty)


# --- parameter schema ------------------------------------------------------------------


@dataclass(frozen=True)
class Threshold:
    """A scalar parameter ``v`` that the utility compares with ``x = sign * r[objective]``.

    ``passes`` says which side passes: "at-least" (x >= v: debt against treasure) or "at-most"
    (x <= v: deadline against time = -r1).
    """

    objective: int
    sign: float
    passes: Literal["at-least", "at-most"]
    label: str = ""   # what x is, for messages ("steps taken (-time)"); default: the objective's name

    def to_dict(self) -> dict[str, Any]:
        return {"objective": self.objective, "sign": self.sign, "passes": self.passes, "label": self.label}

    def met(self, value: float, returns: np.ndarray) -> np.ndarray:
        """bool ``[...]``: whether each episode return ``returns [..., d]`` passes the threshold ``value``
        (with the utilities' tolerance for float32 returns, as `dst-debt` compares)."""
        x = self.sign * np.asarray(returns, dtype=np.float64)[..., self.objective]
        slack = _DST_TOL * (1.0 + abs(value))
        return x >= value - slack if self.passes == "at-least" else x <= value + slack

    def span(self, v_min: Sequence[float], v_max: Sequence[float]) -> tuple[float, float]:
        """The interval of x that a support [v_min, v_max] represents (clipped returns land on its ends)."""
        a, b = self.sign * v_min[self.objective], self.sign * v_max[self.objective]
        return (min(a, b), max(a, b))

    def faithful(self, value: float, v_min: Sequence[float], v_max: Sequence[float]) -> bool:
        """Whether every return clipped onto the support's ends falls on the same side of ``value``
        as the return itself.

        At least: returns below lo land on lo and fail iff value > lo; above hi land on hi and pass
        iff value <= hi. So (lo, hi] is faithful. At most, by the mirror argument, [lo, hi).
        """
        lo, hi = self.span(v_min, v_max)
        return lo < value <= hi if self.passes == "at-least" else lo <= value < hi


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a utility, as a dashboard needs it to build a control.

    Attributes:
        name: parameter name, as in specs and JSON.
        kind: "scalar" (a number), "vector" (one number per objective) or "expr" (source text).
        description: one line for humans.
        default: the scalar default; ``None`` for vectors (see ``vector_default``) and required params.
        default_doc: how the default is chosen, in words ("uniform 1/d").
        range: suggested (min, max) for a slider, ``None`` where no range is meaningful.
        vector_default: d -> default list, for vectors.
        positive: the value (every entry) must be > 0.
        threshold: for a scalar the utility compares against one objective's return (the DST
            debt and deadline), how: see :class:`Threshold`. An agent whose return support stops
            short of the value cannot tell on which side of it a clipped return falls.
    """

    name: str
    kind: Literal["scalar", "vector", "expr"]
    description: str
    default: float | str | None = None
    default_doc: str = ""
    range: tuple[float, float] | None = None
    vector_default: Callable[[int], list[float]] | None = None
    positive: bool = False
    threshold: Threshold | None = None

    def default_for(self, n_objectives: int | None) -> ParamValue:
        """The default value, resolved for d objectives (``None`` if it needs an unknown d)."""
        if self.kind == "vector":
            assert self.vector_default is not None
            return None if n_objectives is None else self.vector_default(n_objectives)
        return self.default

    def to_dict(self, n_objectives: int | None = None) -> dict[str, Any]:
        """JSON-ready description: name, kind, default, default_doc, description, range."""
        return {
            "name": self.name,
            "kind": self.kind,
            "default": self.default_for(n_objectives),
            "default_doc": self.default_doc or _format_value(self.default),
            "description": self.description,
            "range": list(self.range) if self.range is not None else None,
            "threshold": self.threshold.to_dict() if self.threshold is not None else None,
        }


def _uniform(d: int) -> list[float]:
    return [1.0 / d] * d


def _ggi_weights(d: int) -> list[float]:
    raw = [2.0 ** (d - 1 - j) for j in range(d)]
    total = sum(raw)
    return [x / total for x in raw]


def _tens(d: int) -> list[float]:
    return [10.0] * d


_W_UNIFORM = ParamSpec(
    "w", "vector", "weight of each objective", default_doc="uniform 1/d", range=(0.0, 1.0), vector_default=_uniform
)


@dataclass(frozen=True)
class _Definition:
    """A built-in: its parameters and how to turn resolved parameters into a kernel."""

    name: str
    summary: str
    params: tuple[ParamSpec, ...]
    # (params with every default resolved, d or None) -> kernel
    make_kernel: Callable[[Mapping[str, Any], int | None], Kernel]
    fixed_d: int | None = None
    named_params: bool = False  # expr: any further identifier is a numeric parameter

    def spec_of(self, key: str) -> ParamSpec | None:
        return next((p for p in self.params if p.name == key), None)


def _make_expr_kernel(params: Mapping[str, Any], d: int | None) -> Kernel:
    named = {k: v for k, v in params.items() if k != "expr"}
    return compile_expr(params["expr"], d, named)


_DEFINITIONS: dict[str, _Definition] = {
    d.name: d
    for d in (
        _Definition("product", "prod_j r_j", (), lambda p, d: _product),
        _Definition("min", "min_j r_j", (), lambda p, d: _minimum),
        _Definition("max", "max_j r_j", (), lambda p, d: _maximum),
        _Definition(
            "weighted",
            "sum_j w_j r_j",
            (_W_UNIFORM,),
            lambda p, d: lambda r: _weighted(r, r.new_tensor(p["w"])),
        ),
        _Definition(
            "ggi",
            "generalised Gini: sum_j w_j sort_asc(r)_j, the worst objective weighs w_0",
            (
                ParamSpec(
                    "w",
                    "vector",
                    "weight of the j-th smallest objective",
                    default_doc="w_j ~ 2^(d-1-j), normalised to sum 1 (d=2: 2/3, 1/3)",
                    range=(0.0, 1.0),
                    vector_default=_ggi_weights,
                ),
            ),
            lambda p, d: lambda r: _ggi(r, r.new_tensor(p["w"])),
        ),
        _Definition(
            "ideal-distance",
            "paper's u5: -(sum_j w_j (ideal_j - r_j))^2, the square of the weighted sum of gaps",
            (
                _W_UNIFORM,
                ParamSpec(
                    "ideal",
                    "vector",
                    "ideal (target) return of each objective",
                    default_doc="10 for every objective",
                    range=(0.0, 20.0),
                    vector_default=_tens,
                ),
            ),
            lambda p, d: lambda r: _ideal_distance(r, r.new_tensor(p["w"]), r.new_tensor(p["ideal"])),
        ),
        _Definition(
            "nash",
            "Nash welfare: sum_j log(max(r_j, floor))",
            (
                ParamSpec(
                    "floor",
                    "scalar",
                    "returns are clamped to at least this before log",
                    default=1e-3,
                    range=(1e-6, 1.0),
                    positive=True,
                ),
            ),
            lambda p, d: lambda r: _nash(r, p["floor"]),
        ),
        _Definition(
            "dst-debt",
            "Deep-Sea-Treasure debt/deadline (d=2, r0 treasure, time = -r1)",
            (
                ParamSpec("debt", "scalar", "treasure owed; less scores the penalty", 20.0, range=(0.0, 125.0),
                          threshold=Threshold(0, 1.0, "at-least")),
                ParamSpec("deadline", "scalar", "steps allowed before the late fee", 19.0, range=(0.0, 50.0),
                          threshold=Threshold(1, -1.0, "at-most", "steps taken (-time)")),
                ParamSpec("fee", "scalar", "fixed late fee, added to (time - deadline)^2", 1.0, range=(0.0, 10.0)),
                ParamSpec("penalty", "scalar", "utility if treasure < debt", -100.0, range=(-200.0, 0.0)),
            ),
            lambda p, d: lambda r: _dst_debt(r, p["debt"], p["deadline"], p["fee"], p["penalty"]),
            fixed_d=2,
        ),
        _Definition(
            "expr",
            "user expression over r0..r{d-1} and named numbers, e.g. 'expr:min(r0, 2*r1) - c; c=1'",
            (ParamSpec("expr", "expr", f"expression; functions: {', '.join(ALLOWED_FUNCTIONS)}", None, "(required)"),),
            _make_expr_kernel,
            named_params=True,
        ),
    )
}

UTILITY_NAMES: tuple[str, ...] = tuple(_DEFINITIONS)
PARAMS_SCHEMA: Mapping[str, tuple[ParamSpec, ...]] = MappingProxyType({n: d.params for n, d in _DEFINITIONS.items()})


# --- value coercion and formatting -------------------------------------------------------


def _to_number(where: str, key: str, value: object) -> float:
    # Numeric strings are accepted so compact specs and JSON from forms behave alike.
    number: float | None = None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        number = float(value)
    elif isinstance(value, str):
        try:
            number = float(value.strip())
        except ValueError:
            number = None
    if number is None or not math.isfinite(number):
        raise UtilityError(f"{where}: parameter {key!r} must be a finite number, got {value!r}")
    return number


def _to_vector(where: str, key: str, value: object) -> list[float]:
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        value = value.tolist()  # numpy arrays, torch tensors
    if isinstance(value, (int, float, str)) and not isinstance(value, bool):
        value = [value]  # a one-objective vector; the length check decides if that fits
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes)):
        raise UtilityError(f"{where}: parameter {key!r} must be a list of numbers, got {value!r}")
    if len(value) == 0:
        raise UtilityError(f"{where}: parameter {key!r} must have one entry per objective, got an empty list")
    return [_to_number(where, key, v) for v in value]


def _format_number(x: float) -> str:
    # Shortest text that parses back to the same float; integers without ".0".
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def _format_value(value: ParamValue) -> str:
    if value is None:
        return ""
    if isinstance(value, list):
        return ",".join(_format_number(v) for v in value)
    if isinstance(value, float):
        return _format_number(value)
    return str(value)


def _freeze(value: ParamValue) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _check_n_objectives(n_objectives: object) -> int | None:
    if n_objectives is None:
        return None
    if isinstance(n_objectives, bool) or not isinstance(n_objectives, int) or n_objectives < 1:
        raise UtilityError(f"utility: n_objectives must be a positive integer or None, got {n_objectives!r}")
    return n_objectives


# --- the utility object ----------------------------------------------------------------


class Utility:
    """A scalarisation function with its parameters: ``u(returns[..., d]) -> [...]``.

    Build one with :func:`utility`. Immutable; equal and hashed by (name, params).
    """

    __slots__ = ("_definition", "_params", "_n_objectives", "_kernel", "_kernels_by_d")

    def __init__(self, definition: _Definition, params: dict[str, ParamValue], n_objectives: int | None) -> None:
        # Internal: `params` is already validated by `_build`.
        self._definition = definition
        self._params = params
        self._n_objectives = n_objectives
        self._kernels_by_d: dict[int, Kernel] = {}
        # Without a known d, vectors are resolved and length-checked per d at call time.
        has_vectors = any(p.kind == "vector" for p in definition.params)
        eager = n_objectives is not None or not has_vectors
        self._kernel: Kernel | None = definition.make_kernel(params, n_objectives) if eager else None

    @property
    def name(self) -> str:
        return self._definition.name

    @property
    def params(self) -> dict[str, ParamValue]:
        """All parameters, defaults filled in (a d-dependent default is ``None`` until d is known)."""
        return {k: list(v) if isinstance(v, list) else v for k, v in self._params.items()}

    @property
    def n_objectives(self) -> int | None:
        """The d this utility is bound to: given to the factory, or fixed by the utility (dst-debt: 2)."""
        return self._n_objectives

    def __call__(self, returns: torch.Tensor) -> torch.Tensor:
        """returns [..., d] -> utilities [...], in the input's float dtype and on its device."""
        r = returns if isinstance(returns, torch.Tensor) else torch.as_tensor(returns)
        where = f"utility {self.name!r}"
        if r.ndim == 0:
            raise UtilityError(f"{where}: returns must have shape [..., d] (objectives last), got a 0-d tensor")
        if r.is_complex():
            raise UtilityError(f"{where}: returns must be real, got dtype {r.dtype}")
        if not r.is_floating_point():
            r = r.to(torch.get_default_dtype())
        d = r.shape[-1]
        if self._n_objectives is not None and d != self._n_objectives:
            raise UtilityError(
                f"{where}: returns have {d} objectives (last dimension of shape {tuple(r.shape)}), "
                f"but the utility is bound to n_objectives={self._n_objectives}"
            )
        kernel = self._kernel or self._kernel_for(d)
        try:
            return kernel(r)
        except ExprError as error:
            raise UtilityError(f"{where}: {error}") from error

    def _kernel_for(self, d: int) -> Kernel:
        kernel = self._kernels_by_d.get(d)
        if kernel is None:
            resolved = dict(self._params)
            for spec in self._definition.params:
                value = resolved.get(spec.name)
                if value is None:
                    resolved[spec.name] = spec.default_for(d)
                elif spec.kind == "vector" and len(value) != d:
                    raise UtilityError(
                        f"utility {self.name!r}: parameter {spec.name!r} has {len(value)} entries "
                        f"(one per objective), but returns have {d} objectives (last dimension)"
                    )
            kernel = self._kernels_by_d[d] = self._definition.make_kernel(resolved, d)
        return kernel

    def _kernel_params(self, d: int) -> dict[str, ParamValue]:
        """Parameters with every d-dependent default resolved for ``d`` objectives."""
        resolved = dict(self._params)
        for spec in self._definition.params:
            if resolved.get(spec.name) is None and spec.kind == "vector":
                resolved[spec.name] = spec.default_for(d)
        return resolved

    def to_json(self) -> dict[str, Any]:
        """``{"name": ..., "params": {...}}``, JSON-serialisable; unresolved defaults are left out."""
        return {"name": self.name, "params": {k: v for k, v in self.params.items() if v is not None}}

    @property
    def spec(self) -> str:
        """Compact spec string; ``utility(u.spec) == u``."""
        given = {k: v for k, v in self._params.items() if v is not None}
        if self.name == "expr":
            named = ", ".join(f"{k}={_format_value(v)}" for k, v in given.items() if k != "expr")
            return f"expr:{given['expr']}" + (f"; {named}" if named else "")
        if not given:
            return self.name
        return self.name + ":" + ",".join(f"{k}={_format_value(v)}" for k, v in given.items())

    def with_params(self, **changes: Any) -> Utility:
        """A new utility with some parameters changed (validated; ``None`` restores a vector default)."""
        merged: dict[str, Any] = {k: v for k, v in self._params.items() if v is not None}
        merged.update(changes)
        for key, value in changes.items():
            if value is None:
                merged.pop(key)
        return _build(self._definition, merged, self._n_objectives)

    def schema(self) -> list[dict[str, Any]]:
        """Parameters as JSON-ready dicts (see :meth:`ParamSpec.to_dict`) plus their current ``value``.

        For ``expr`` the named numbers of this instance are listed too, as scalars.
        """
        rows = []
        for spec in self._definition.params:
            row = spec.to_dict(self._n_objectives)
            row["value"] = self.params[spec.name]
            rows.append(row)
        if self._definition.named_params:
            for key, value in self._params.items():
                if key != "expr":
                    rows.append(
                        {
                            "name": key,
                            "kind": "scalar",
                            "default": value,
                            "default_doc": _format_value(value),
                            "description": "named number in the expression",
                            "range": None,
                            "threshold": None,
                            "value": value,
                        }
                    )
        return rows

    def thresholds(self) -> list[tuple[str, float, Threshold]]:
        """``(parameter, value, Threshold)`` for every threshold parameter this utility sets (the DST
        debt and deadline), in the definition's order."""
        out = []
        for spec in self._definition.params:
            value = self._params.get(spec.name)
            if spec.threshold is not None and isinstance(value, (int, float)) and not isinstance(value, bool) \
                    and (self._n_objectives is None or spec.threshold.objective < self._n_objectives):
                out.append((spec.name, float(value), spec.threshold))
        return out

    def support_caveats(self, v_min: Sequence[float], v_max: Sequence[float],
                        objective_names: Sequence[str] | None = None) -> list[str]:
        """One sentence per threshold parameter that a return support [v_min, v_max] cannot resolve.

        ``v_min`` and ``v_max`` bound the returns this utility is applied to: for an agent at
        (accrued, t), accrued + gamma^t * its support. Returns outside are clipped onto the edge
        atoms; a threshold outside the span the support represents (see :meth:`Threshold.faithful`)
        then scores some clipped returns on the wrong side, so the agent's expected utilities (and
        its greedy action) are not to be trusted.
        """
        out = []
        for spec in self._definition.params:
            th = spec.threshold
            value = self._params.get(spec.name)
            if th is None or not isinstance(value, (int, float)) or th.objective >= len(v_min):
                continue
            if th.faithful(float(value), v_min, v_max):
                continue
            lo, hi = th.span(v_min, v_max)
            name = objective_names[th.objective] if objective_names else f"r{th.objective}"
            x = th.label or (name if th.sign == 1 else f"{_format_value(th.sign)}*{name}")
            allowed = f"({_format_value(lo)}, {_format_value(hi)}]" if th.passes == "at-least" else \
                f"[{_format_value(lo)}, {_format_value(hi)})"
            out.append(f"{spec.name}={_format_value(value)} is outside {allowed}, the range of {x} that the agent's "
                       f"return support represents here: returns beyond it are clipped onto its edge, so the agent "
                       f"cannot tell on which side of {spec.name} they fall, and its expected utilities are unreliable")
        return out

    def _key(self) -> tuple[str, tuple[tuple[str, Any], ...]]:
        return self.name, tuple(sorted((k, _freeze(v)) for k, v in self._params.items()))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Utility):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        return f"Utility(name={self.name!r}, params={self.params!r}, n_objectives={self._n_objectives!r})"


# --- construction ------------------------------------------------------------------------


def _normalise_name(raw: object) -> str:
    if not isinstance(raw, str):
        raise UtilityError(f"utility: 'name' must be a string, got {raw!r}")
    name = raw.strip().lower().replace("_", "-")
    if name not in _DEFINITIONS:
        raise UtilityError(f"utility: unknown name {raw.strip()!r}; allowed: {', '.join(UTILITY_NAMES)}")
    return name


def _check_named_param(where: str, key: object) -> str:
    if not isinstance(key, str) or not key.isidentifier() or not key.isascii() or keyword.iskeyword(key):
        raise UtilityError(f"{where}: parameter name {key!r} must be a plain identifier such as 'c' or 'k2'")
    if is_variable_name(key):
        raise UtilityError(f"{where}: parameter name {key!r} is not allowed: r0, r1, ... are the objectives")
    if key in ALLOWED_FUNCTIONS:
        raise UtilityError(f"{where}: parameter name {key!r} is not allowed: it is a function name")
    return key


def _build(definition: _Definition, raw: Mapping[str, Any], n_objectives: int | None) -> Utility:
    """Validate ``raw`` params for ``definition`` and make the utility."""
    where = f"utility {definition.name!r}"
    n = _check_n_objectives(n_objectives)
    if definition.fixed_d is not None:
        if n is not None and n != definition.fixed_d:
            raise UtilityError(
                f"{where}: requires exactly {definition.fixed_d} objectives, got n_objectives={n}"
            )
        n = definition.fixed_d
    if not isinstance(raw, Mapping):
        raise UtilityError(f"{where}: 'params' must be a mapping of name -> value, got {raw!r}")

    known = {p.name for p in definition.params}
    params: dict[str, ParamValue] = {}
    for spec in definition.params:
        value = raw.get(spec.name)
        if value is None:
            if spec.kind == "expr":
                raise UtilityError(f"{where}: parameter {spec.name!r} is required, e.g. 'expr:r0 * r1'")
            params[spec.name] = spec.default_for(n)
            continue
        if spec.kind == "expr":
            if not isinstance(value, str):
                raise UtilityError(f"{where}: parameter {spec.name!r} must be a string, got {value!r}")
            params[spec.name] = value.strip()
        elif spec.kind == "vector":
            vector = _to_vector(where, spec.name, value)
            if n is not None and len(vector) != n:
                raise UtilityError(
                    f"{where}: parameter {spec.name!r} must have {n} entries (one per objective), got {len(vector)}"
                )
            params[spec.name] = vector
        else:
            params[spec.name] = _to_number(where, spec.name, value)
        checked = params[spec.name]
        if spec.positive and any(x <= 0 for x in (checked if isinstance(checked, list) else [checked])):
            raise UtilityError(f"{where}: parameter {spec.name!r} must be > 0, got {value!r}")

    for key, value in raw.items():
        if key in known:
            continue
        if not definition.named_params:
            allowed = ", ".join(p.name for p in definition.params) or "(none)"
            raise UtilityError(f"{where}: unknown parameter {key!r}; allowed: {allowed}")
        params[_check_named_param(where, key)] = _to_number(where, key, value)

    # Vectors given while d is unknown must at least agree with each other.
    lengths = {k: len(v) for k, v in params.items() if isinstance(v, list)}
    if len(set(lengths.values())) > 1:
        text = ", ".join(f"{k!r} has {n_}" for k, n_ in lengths.items())
        raise UtilityError(f"{where}: vector parameters need one entry per objective each, but {text}")

    if definition.name == "expr":
        _check_expr(where, params, n)
    try:
        return Utility(definition, params, n)
    except ExprError as error:
        raise UtilityError(f"{where}: parameter 'expr': {error}") from error


def _check_expr(where: str, params: Mapping[str, ParamValue], n: int | None) -> None:
    source = params["expr"]
    assert isinstance(source, str)
    try:
        used = parse_expr(source).param_names
    except ExprError as error:
        raise UtilityError(f"{where}: parameter 'expr': {error}") from error
    for name in used:
        if name not in params:
            raise UtilityError(
                f"{where}: parameter {name!r} is used in the expression but has no value; "
                f"give it, e.g. 'expr:{source}; {name}=1'"
            )


def _parse_compact(text: str) -> tuple[_Definition, dict[str, Any]]:
    name_part, _, rest = text.partition(":")
    definition = _DEFINITIONS[_normalise_name(name_part)]
    where = f"utility {definition.name!r}"
    if definition.name == "expr":
        source, _, named = rest.partition(";")
        params: dict[str, Any] = {"expr": source.strip()} if source.strip() else {}
        if named.strip():
            for token in named.split(","):
                key, eq, value = token.partition("=")
                if not eq or not key.strip():
                    raise UtilityError(f"{where}: expected 'name=value' after ';', got {token.strip()!r}")
                _add_once(where, params, key.strip(), value.strip())
        return definition, params

    lists: dict[str, list[str]] = {}
    if rest.strip():
        current: str | None = None
        for token in rest.split(","):
            token = token.strip()
            key, eq, value = token.partition("=")
            if eq:
                current = key.strip()
                if not current:
                    raise UtilityError(f"{where}: missing parameter name before '=' in {token!r}")
                _add_once(where, lists, current, [value.strip()])
            elif current is None:
                raise UtilityError(f"{where}: value {token!r} has no parameter name; write name=value")
            else:
                lists[current].append(token)
    params = {}
    for key, values in lists.items():
        spec = definition.spec_of(key)
        if spec is not None and spec.kind == "scalar":
            if len(values) != 1:
                got = ",".join(values)
                raise UtilityError(f"{where}: parameter {key!r} takes one number, got {len(values)}: {got}")
            params[key] = values[0]
        else:
            params[key] = values
    return definition, params


def _add_once(where: str, params: dict[str, Any], key: str, value: Any) -> None:
    if key in params:
        raise UtilityError(f"{where}: parameter {key!r} is given twice")
    params[key] = value


def _from_mapping(spec: Mapping[str, Any]) -> tuple[_Definition, Mapping[str, Any]]:
    extra = set(spec) - {"name", "params"}
    if extra:
        raise UtilityError(f"utility: unknown key {sorted(extra)[0]!r} in spec; allowed: name, params")
    if "name" not in spec:
        raise UtilityError("utility: spec needs a 'name'; allowed: " + ", ".join(UTILITY_NAMES))
    definition = _DEFINITIONS[_normalise_name(spec["name"])]
    params = spec.get("params")
    return definition, {} if params is None else params


def utility(spec: Utility | Mapping[str, Any] | str, n_objectives: int | None = None) -> Utility:
    """Make a utility from a spec (see the module docstring for the accepted forms).

    Args:
        spec: a Utility, ``{"name": ..., "params": {...}}``, that dict as JSON, or a compact string.
        n_objectives: d, if known: vector lengths are checked and defaults filled now.

    Raises:
        UtilityError: one-line message naming the offending name or parameter and what is allowed.
    """
    n = _check_n_objectives(n_objectives)
    if isinstance(spec, Utility):
        if n is None or n == spec.n_objectives:
            return spec
        return _build(spec._definition, spec.to_json()["params"], n)
    if isinstance(spec, Mapping):
        definition, params = _from_mapping(spec)
        return _build(definition, params, n)
    if not isinstance(spec, str):
        raise UtilityError(
            f"utility: spec must be a Utility, a dict, a JSON string or a compact string, got {type(spec).__name__}"
        )
    text = spec.strip()
    if not text:
        raise UtilityError(f"utility: empty spec; allowed names: {', '.join(UTILITY_NAMES)}")
    if text.startswith("{"):
        try:
            loaded = json.loads(text)
        except json.JSONDecodeError as error:
            raise UtilityError(f"utility: spec is not valid JSON: {error}") from None
        if not isinstance(loaded, dict):
            raise UtilityError("utility: a JSON spec must be an object {\"name\": ..., \"params\": {...}}")
        definition, params = _from_mapping(loaded)
        return _build(definition, params, n)
    definition, params = _parse_compact(text)
    return _build(definition, params, n)


def schema(name: str, n_objectives: int | None = None) -> list[dict[str, Any]]:
    """JSON-ready parameter schema of a built-in (defaults resolved for d when given)."""
    definition = _DEFINITIONS[_normalise_name(name)]
    return [p.to_dict(n_objectives) for p in definition.params]


def describe_utilities() -> str:
    """One line per utility: name, what it computes, parameters and defaults (for --help)."""
    lines = []
    for definition in _DEFINITIONS.values():
        params = ", ".join(f"{p.name}={p.default_doc or _format_value(p.default)}" for p in definition.params)
        if definition.named_params:
            params += ", plus any named numbers"
        lines.append(f"{definition.name}: {definition.summary}" + (f" [{params}]" if params else ""))
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------------
# Families: one spec that expands into several utilities (one learner each)
# --------------------------------------------------------------------------------------------------

#: More learners than this in one family is almost certainly a typo in a range.
MAX_FAMILY = 64


def _expand_values(where: str, key: str, text: str) -> list[str]:
    """``"15..19"`` -> 15, 16, ..., 19; ``"10..30/5"`` -> 10, 15, ..., 30; ``"1|2|5"`` -> 1, 2, 5."""
    out: list[str] = []
    for alt in text.split("|"):
        alt = alt.strip()
        if ".." not in alt:
            out.append(alt)
            continue
        lo_text, _, rest = alt.partition("..")
        hi_text, _, step_text = rest.partition("/")
        lo = _to_number(where, key, lo_text)
        hi = _to_number(where, key, hi_text)
        step = _to_number(where, key, step_text) if step_text.strip() else 1.0
        if step <= 0 or hi < lo:
            raise UtilityError(f"{where}: parameter {key!r}: range {alt!r} must be lo..hi[/step] with lo <= hi, step > 0")
        count = int(math.floor((hi - lo) / step + 1e-9)) + 1
        if count > MAX_FAMILY:
            raise UtilityError(f"{where}: parameter {key!r}: range {alt!r} has {count} values; allowed at most {MAX_FAMILY}")
        out.extend(_format_number(lo + i * step) for i in range(count))
    return out


def expand_family(spec: str, n_objectives: int | None = None) -> list[Utility]:
    """Expand a family spec into utilities, the Cartesian product of its swept parameters.

    A family spec is a compact spec in which a scalar value may be a range ``lo..hi``
    (step 1), ``lo..hi/step``, or alternatives ``a|b|c``, and a vector value may be
    alternatives ``0.7,0.3|0.5,0.5``::

        dst-debt:debt=20,deadline=15..19     -> five utilities, deadlines 15, 16, 17, 18, 19
        ggi:w=0.7,0.3|0.5,0.5                -> two utilities
        dst-debt:debt=10..30/10,deadline=17|19 -> six utilities

    A spec without sweeps gives one utility. ``expr`` families sweep their named
    parameters after the ``;``: ``expr:r0 - c * r1; c=0..2/0.5``.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise UtilityError("family: expected a compact spec such as 'dst-debt:debt=20,deadline=15..19'")
    text = spec.strip()
    name_part, _, rest = text.partition(":")
    definition = _DEFINITIONS[_normalise_name(name_part)]
    where = f"family {definition.name!r}"
    if definition.name == "expr":
        source, _, named = rest.partition(";")
        head = f"expr:{source.strip()}"
        groups = [(key.strip(), value) for key, _, value in (tok.partition("=") for tok in named.split(",")) if key.strip()]
        joiner = "; "
    else:
        head = definition.name
        groups = []
        for token in rest.split(","):
            key, eq, value = token.partition("=")
            if eq:
                groups.append((key.strip(), value.strip()))
            elif groups:
                groups[-1] = (groups[-1][0], groups[-1][1] + "," + token.strip())
            elif token.strip():
                raise UtilityError(f"{where}: value {token.strip()!r} has no parameter name; write name=value")
        joiner = ":"
    choices: list[list[str]] = []
    for key, value in groups:
        spec_of = definition.spec_of(key)
        if spec_of is not None and spec_of.kind == "vector":
            choices.append([alt.strip() for alt in value.split("|")])
        else:
            choices.append(_expand_values(where, key, value))
    combos = list(itertools.product(*choices)) if choices else [()]
    if len(combos) > MAX_FAMILY:
        raise UtilityError(f"{where}: expands to {len(combos)} utilities; allowed at most {MAX_FAMILY}")
    out = []
    for combo in combos:
        params = ",".join(f"{key}={value}" for (key, _), value in zip(groups, combo))
        out.append(utility(head + (joiner + params if params else ""), n_objectives=n_objectives))
    if len(set(out)) != len(out):
        raise UtilityError(f"{where}: the sweep repeats a utility; every learner needs its own")
    return out


# --------------------------------------------------------------------------------------------------
# Many utilities on the same returns (Distributed MO-CDQN): one broadcast call per family
# --------------------------------------------------------------------------------------------------

# name -> (raw batched kernel, its parameters in call order); every kernel broadcasts its parameters
_RAW_KERNELS: dict[str, tuple[Callable[..., torch.Tensor], tuple[str, ...]]] = {
    "product": (_product, ()),
    "min": (_minimum, ()),
    "max": (_maximum, ()),
    "weighted": (_weighted, ("w",)),
    "ggi": (_ggi, ("w",)),
    "ideal-distance": (_ideal_distance, ("w", "ideal")),
    "nash": (_nash, ("floor",)),
    "dst-debt": (_dst_debt, ("debt", "deadline", "fee", "penalty")),
}


def evaluate_many(utilities: Sequence[Utility], returns: torch.Tensor) -> torch.Tensor:
    """``[u_m(returns) for m]`` stacked: ``returns [..., d] -> [M, ...]``.

    Utilities of one built-in family are evaluated in a single broadcast call with their
    parameters stacked along a leading learner axis (a family sweep of M deadlines costs
    one kernel call, not M); only ``expr`` utilities are evaluated one by one.
    """
    M = len(utilities)
    lead = returns.ndim - 1
    d = returns.shape[-1]
    out: list[torch.Tensor | None] = [None] * M
    groups: dict[str, list[int]] = {}
    for m, u in enumerate(utilities):
        groups.setdefault(u.name if u.name in _RAW_KERNELS else f"#{m}", []).append(m)
    for key, members in groups.items():
        if key.startswith("#"):
            out[members[0]] = utilities[members[0]](returns)
            continue
        kernel, names = _RAW_KERNELS[key]
        if not names:
            value = utilities[members[0]](returns)
            for m in members:
                out[m] = value
            continue
        args = []
        for name in names:
            values = [utilities[m]._kernel_params(d)[name] for m in members]
            t = returns.new_tensor(values)                      # [G] or [G, d]
            shape = (len(members),) + (1,) * lead + ((d,) if t.ndim == 2 else ())
            args.append(t.reshape(shape))
        stacked = kernel(returns.unsqueeze(0), *args)            # [G, ...]
        for i, m in enumerate(members):
            out[m] = stacked[i]
    return torch.stack(out)  # type: ignore[arg-type]
