"""The utility object: a scalarisation function with its parameters, ``u(returns[..., d]) -> [...]``.

Build one with :func:`utility` from any spec :mod:`.spec` accepts; ``utility(u.spec) == u`` and
``utility(u.to_json()) == u`` hold for every utility.

Vector parameters have one entry per objective. With ``n_objectives`` known,
their lengths are checked and their defaults filled at construction; without
it, defaults are resolved when the utility is called, from
``returns.shape[-1]``, and a length mismatch raises :class:`UtilityError` then.
Until resolved, such a default is ``None`` in :attr:`Utility.params`.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import torch

from .expr import ExprError, parse_expr
from .params import (
    ParamValue,
    Threshold,
    UtilityError,
    check_n_objectives,
    check_named_param,
    format_value,
    to_number,
    to_vector,
)
from .registry import Definition, KernelFn
from .spec import format_spec, parse_family, parse_mapping, parse_text


def _freeze(value: ParamValue) -> Any:
    return tuple(value) if isinstance(value, list) else value


class Utility:
    """A scalarisation function with its parameters: ``u(returns[..., d]) -> [...]``.

    Build one with :func:`utility`. Immutable; equal and hashed by (name, params).
    """

    __slots__ = ("_definition", "_params", "_n_objectives", "_kernel", "_kernels_by_d")

    def __init__(self, definition: Definition, params: dict[str, ParamValue], n_objectives: int | None) -> None:
        # Internal: `params` is already validated by `_build`.
        self._definition = definition
        self._params = params
        self._n_objectives = n_objectives
        self._kernels_by_d: dict[int, KernelFn] = {}
        # Without a known d, vectors are resolved and length-checked per d at call time.
        has_vectors = any(p.kind == "vector" for p in definition.params)
        eager = n_objectives is not None or not has_vectors
        self._kernel: KernelFn | None = definition.make_kernel(params, n_objectives) if eager else None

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

    def _kernel_for(self, d: int) -> KernelFn:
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
        return format_spec(self._definition, self._params)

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
                            "default_doc": format_value(value),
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
            th, value = spec.threshold, self._params.get(spec.name)
            if th is None or not isinstance(value, (int, float)) or th.objective >= len(v_min):
                continue
            sentence = th.caveat(spec.name, float(value), v_min, v_max, objective_names)
            if sentence is not None:
                out.append(sentence)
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



# --- construction ---------------------------------------------------------------------------


def _build(definition: Definition, raw: Mapping[str, Any], n_objectives: int | None) -> Utility:
    """Validate ``raw`` params for ``definition`` and make the utility."""
    where = f"utility {definition.name!r}"
    n = check_n_objectives(n_objectives)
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
            vector = to_vector(where, spec.name, value)
            if n is not None and len(vector) != n:
                raise UtilityError(
                    f"{where}: parameter {spec.name!r} must have {n} entries (one per objective), got {len(vector)}"
                )
            params[spec.name] = vector
        else:
            params[spec.name] = to_number(where, spec.name, value)
        checked = params[spec.name]
        if spec.positive and any(x <= 0 for x in (checked if isinstance(checked, list) else [checked])):
            raise UtilityError(f"{where}: parameter {spec.name!r} must be > 0, got {value!r}")

    for key, value in raw.items():
        if key in known:
            continue
        if not definition.named_params:
            allowed = ", ".join(p.name for p in definition.params) or "(none)"
            raise UtilityError(f"{where}: unknown parameter {key!r}; allowed: {allowed}")
        params[check_named_param(where, key)] = to_number(where, key, value)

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




def utility(spec: Utility | Mapping[str, Any] | str, n_objectives: int | None = None) -> Utility:
    """Make a utility from a spec: a Utility, ``{"name": ..., "params": {...}}``, that dict as JSON,
    or a compact string (the grammar: :mod:`mocdqn.utilities.spec`).

    Args:
        spec: a Utility, a dict, a JSON string or a compact string.
        n_objectives: d, if known: vector lengths are checked and defaults filled now.

    Raises:
        UtilityError: one-line message naming the offending name or parameter and what is allowed.
    """
    n = check_n_objectives(n_objectives)
    if isinstance(spec, Utility):
        if n is None or n == spec.n_objectives:
            return spec
        return _build(spec._definition, spec.to_json()["params"], n)
    if isinstance(spec, Mapping):
        return _build(*parse_mapping(spec), n)
    if not isinstance(spec, str):
        raise UtilityError(
            f"utility: spec must be a Utility, a dict, a JSON string or a compact string, got {type(spec).__name__}"
        )
    return _build(*parse_text(spec), n)


def expand_family(spec: str, n_objectives: int | None = None) -> list[Utility]:
    """The utilities of a family spec, one per member (see :func:`mocdqn.utilities.spec.parse_family`)::

        dst-debt:debt=20,deadline=15..19     -> five utilities, deadlines 15, 16, 17, 18, 19
        dst-debt:debt=10..30/10,deadline=17|19 -> six utilities

    A spec without sweeps gives one utility.
    """
    d, members = parse_family(spec)
    n = check_n_objectives(n_objectives)
    out = [_build(d, params, n) for params in members]
    if len(set(out)) != len(out):
        raise UtilityError(f"family {d.name!r}: the sweep repeats a utility; every learner needs its own")
    return out


class UtilityStack:
    """Several utilities evaluated together: ``stack(returns [..., d]) -> [M, ...]``.

    Utilities of one built-in family are evaluated in a single broadcast call of its kernel with their
    parameters stacked along a leading learner axis (a family sweep of M deadlines costs one kernel call,
    not M); only ``expr`` utilities are evaluated one by one. The stacked parameter tensors are built once
    per dtype, device and batch rank and kept, so that a training step pays for no Python-side tensor
    construction.
    """

    __slots__ = ("utilities", "_groups", "_params", "_single")

    def __init__(self, utilities: Sequence[Utility]):
        self.utilities = tuple(utilities)
        groups: dict[str, list[int]] = {}
        for m, u in enumerate(self.utilities):
            groups.setdefault(u.name if u._definition.kernel is not None else f"#{m}", []).append(m)
        self._groups = [tuple(g) for g in groups.values()]
        # one group holding every utility in order: the kernel's output is the answer, no restacking
        self._single = len(self._groups) == 1 and self._groups[0] == tuple(range(len(self.utilities)))
        self._params: dict[tuple, list[torch.Tensor]] = {}

    def __len__(self) -> int:
        return len(self.utilities)

    def _args(self, members: tuple[int, ...], returns: torch.Tensor) -> list[torch.Tensor]:
        lead, d = returns.ndim - 1, returns.shape[-1]
        key = (members, returns.dtype, returns.device, lead, d)
        args = self._params.get(key)
        if args is None:
            kernel = self.utilities[members[0]]._definition.kernel
            args = []
            for name in kernel.params:
                t = returns.new_tensor([self.utilities[m]._kernel_params(d)[name] for m in members])  # [G] or [G, d]
                args.append(t.reshape((len(members),) + (1,) * lead + ((d,) if t.ndim == 2 else ())))
            self._params[key] = args
        return args

    def __call__(self, returns: torch.Tensor) -> torch.Tensor:
        out: list[torch.Tensor | None] = [None] * len(self.utilities)
        for members in self._groups:
            kernel = self.utilities[members[0]]._definition.kernel
            if kernel is None or not kernel.params:
                value = self.utilities[members[0]](returns)
                if self._single:
                    return value.unsqueeze(0).expand(len(members), *value.shape)
                for m in members:
                    out[m] = value
                continue
            stacked = kernel.fn(returns.unsqueeze(0), *self._args(members, returns))   # [G, ...]
            if self._single:
                return stacked
            for i, m in enumerate(members):
                out[m] = stacked[i]
        return torch.stack(out)  # type: ignore[arg-type]


def evaluate_many(utilities: Sequence[Utility] | UtilityStack, returns: torch.Tensor) -> torch.Tensor:
    """``[u_m(returns) for m]`` stacked: ``returns [..., d] -> [M, ...]`` (see :class:`UtilityStack`, which
    keeps its parameter tensors between calls)."""
    stack = utilities if isinstance(utilities, UtilityStack) else UtilityStack(utilities)
    return stack(returns)
