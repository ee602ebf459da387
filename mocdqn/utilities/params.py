"""Utility parameters: how each is described (:class:`ParamSpec`, :class:`Threshold`), coerced and
written back as text, and the one error type of the utilities (:class:`UtilityError`)."""
from __future__ import annotations

import keyword
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .expr import ALLOWED_FUNCTIONS, is_variable_name
from .kernels import DST_TOL

ParamValue = float | list[float] | str | None


class UtilityError(ValueError):
    """A utility spec, parameter or input was rejected; the message names the culprit."""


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
        slack = DST_TOL * (1.0 + abs(value))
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

    def caveat(self, name: str, value: float, v_min: Sequence[float], v_max: Sequence[float],
               objective_names: Sequence[str] | None = None) -> str | None:
        """The sentence saying that parameter ``name = value`` is beyond what the support [v_min, v_max]
        resolves, or None when it is faithful."""
        if self.faithful(value, v_min, v_max):
            return None
        lo, hi = self.span(v_min, v_max)
        objective = objective_names[self.objective] if objective_names else f"r{self.objective}"
        x = self.label or (objective if self.sign == 1 else f"{format_value(self.sign)}*{objective}")
        allowed = f"({format_value(lo)}, {format_value(hi)}]" if self.passes == "at-least" else \
            f"[{format_value(lo)}, {format_value(hi)})"
        return (f"{name}={format_value(value)} is outside {allowed}, the range of {x} that the agent's "
                f"return support represents here: returns beyond it are clipped onto its edge, so the agent "
                f"cannot tell on which side of {name} they fall, and its expected utilities are unreliable")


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
            "default_doc": self.default_doc or format_value(self.default),
            "description": self.description,
            "range": list(self.range) if self.range is not None else None,
            "threshold": self.threshold.to_dict() if self.threshold is not None else None,
        }


def uniform_weights(d: int) -> list[float]:
    return [1.0 / d] * d


def ggi_weights(d: int) -> list[float]:
    raw = [2.0 ** (d - 1 - j) for j in range(d)]
    total = sum(raw)
    return [x / total for x in raw]


def tens(d: int) -> list[float]:
    return [10.0] * d


# --- value coercion and formatting -------------------------------------------------------


def to_number(where: str, key: str, value: object) -> float:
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


def to_vector(where: str, key: str, value: object) -> list[float]:
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        value = value.tolist()  # numpy arrays, torch tensors
    if isinstance(value, (int, float, str)) and not isinstance(value, bool):
        value = [value]  # a one-objective vector; the length check decides if that fits
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes)):
        raise UtilityError(f"{where}: parameter {key!r} must be a list of numbers, got {value!r}")
    if len(value) == 0:
        raise UtilityError(f"{where}: parameter {key!r} must have one entry per objective, got an empty list")
    return [to_number(where, key, v) for v in value]


def format_number(x: float) -> str:
    # Shortest text that parses back to the same float; integers without ".0".
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def format_value(value: ParamValue) -> str:
    if value is None:
        return ""
    if isinstance(value, list):
        return ",".join(format_number(v) for v in value)
    if isinstance(value, float):
        return format_number(value)
    return str(value)


def check_named_param(where: str, key: object) -> str:
    """An ``expr`` utility's named number: a plain identifier that is neither an objective nor a function."""
    if not isinstance(key, str) or not key.isidentifier() or not key.isascii() or keyword.iskeyword(key):
        raise UtilityError(f"{where}: parameter name {key!r} must be a plain identifier such as 'c' or 'k2'")
    if is_variable_name(key):
        raise UtilityError(f"{where}: parameter name {key!r} is not allowed: r0, r1, ... are the objectives")
    if key in ALLOWED_FUNCTIONS:
        raise UtilityError(f"{where}: parameter name {key!r} is not allowed: it is a function name")
    return key


def check_n_objectives(n_objectives: object) -> int | None:
    if n_objectives is None:
        return None
    if isinstance(n_objectives, bool) or not isinstance(n_objectives, int) or n_objectives < 1:
        raise UtilityError(f"utility: n_objectives must be a positive integer or None, got {n_objectives!r}")
    return n_objectives
