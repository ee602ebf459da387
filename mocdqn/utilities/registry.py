"""The one registry of utilities: every built-in's name, summary, parameters and kernel."""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import torch

from .expr import ALLOWED_FUNCTIONS, compile_expr
from .kernels import KERNELS, Kernel
from .params import ParamSpec, Threshold, UtilityError, format_value, ggi_weights, tens, uniform_weights

KernelFn = Callable[[torch.Tensor], torch.Tensor]  # float returns [..., d] -> [...]


@dataclass(frozen=True)
class Definition:
    """A built-in: its parameters and its kernel (``None`` for ``expr``, which compiles its own)."""

    name: str
    summary: str
    params: tuple[ParamSpec, ...]
    kernel: Kernel | None
    fixed_d: int | None = None
    named_params: bool = False  # expr: any further identifier is a numeric parameter

    def spec_of(self, key: str) -> ParamSpec | None:
        return next((p for p in self.params if p.name == key), None)

    def make_kernel(self, params: Mapping[str, Any], d: int | None) -> KernelFn:
        """``returns [..., d] -> [...]`` with ``params`` (every default resolved) bound."""
        if self.kernel is None:
            named = {k: v for k, v in params.items() if k != "expr"}
            return compile_expr(params["expr"], d, named)
        fn, names = self.kernel.fn, self.kernel.params
        values = [params[n] for n in names]
        if not names:
            return fn
        return lambda r: fn(r, *(r.new_tensor(v) if isinstance(v, list) else v for v in values))


_W_UNIFORM = ParamSpec("w", "vector", "weight of each objective", default_doc="uniform 1/d", range=(0.0, 1.0),
                       vector_default=uniform_weights)

DEFINITIONS: dict[str, Definition] = {
    d.name: d
    for d in (
        Definition("product", "prod_j r_j", (), KERNELS["product"]),
        Definition("min", "min_j r_j", (), KERNELS["min"]),
        Definition("max", "max_j r_j", (), KERNELS["max"]),
        Definition("weighted", "sum_j w_j r_j", (_W_UNIFORM,), KERNELS["weighted"]),
        Definition(
            "ggi",
            "generalised Gini: sum_j w_j sort_asc(r)_j, the worst objective weighs w_0",
            (ParamSpec("w", "vector", "weight of the j-th smallest objective",
                       default_doc="w_j ~ 2^(d-1-j), normalised to sum 1 (d=2: 2/3, 1/3)", range=(0.0, 1.0),
                       vector_default=ggi_weights),),
            KERNELS["ggi"],
        ),
        Definition(
            "ideal-distance",
            "paper's u5: -(sum_j w_j (ideal_j - r_j))^2, the square of the weighted sum of gaps",
            (_W_UNIFORM,
             ParamSpec("ideal", "vector", "ideal (target) return of each objective", default_doc="10 for every objective",
                       range=(0.0, 20.0), vector_default=tens)),
            KERNELS["ideal-distance"],
        ),
        Definition(
            "nash",
            "Nash welfare: sum_j log(max(r_j, floor))",
            (ParamSpec("floor", "scalar", "returns are clamped to at least this before log", default=1e-3,
                       range=(1e-6, 1.0), positive=True),),
            KERNELS["nash"],
        ),
        Definition(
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
            KERNELS["dst-debt"],
            fixed_d=2,
        ),
        Definition(
            "expr",
            "user expression over r0..r{d-1} and named numbers, e.g. 'expr:min(r0, 2*r1) - c; c=1'",
            (ParamSpec("expr", "expr", f"expression; functions: {', '.join(ALLOWED_FUNCTIONS)}", None, "(required)"),),
            None,
            named_params=True,
        ),
    )
}

UTILITY_NAMES: tuple[str, ...] = tuple(DEFINITIONS)
PARAMS_SCHEMA: Mapping[str, tuple[ParamSpec, ...]] = MappingProxyType({n: d.params for n, d in DEFINITIONS.items()})


def definition(raw: object) -> Definition:
    """The built-in named ``raw`` (case-insensitive, ``_`` for ``-``); UtilityError listing the names otherwise."""
    if not isinstance(raw, str):
        raise UtilityError(f"utility: 'name' must be a string, got {raw!r}")
    name = raw.strip().lower().replace("_", "-")
    if name not in DEFINITIONS:
        raise UtilityError(f"utility: unknown name {raw.strip()!r}; allowed: {', '.join(UTILITY_NAMES)}")
    return DEFINITIONS[name]


def schema(name: str, n_objectives: int | None = None) -> list[dict[str, Any]]:
    """JSON-ready parameter schema of a built-in (defaults resolved for d when given)."""
    return [p.to_dict(n_objectives) for p in definition(name).params]


def describe_utilities() -> str:
    """One line per utility: name, what it computes, parameters and defaults (for --help)."""
    lines = []
    for d in DEFINITIONS.values():
        params = ", ".join(f"{p.name}={p.default_doc or format_value(p.default)}" for p in d.params)
        if d.named_params:
            params += ", plus any named numbers"
        lines.append(f"{d.name}: {d.summary}" + (f" [{params}]" if params else ""))
    return "\n".join(lines)
