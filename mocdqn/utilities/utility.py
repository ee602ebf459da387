"""The utility object: a scalarisation function with its parameters, ``u(returns[..., d]) -> [...]``.

Build one with :func:`utility` from any spec :mod:`.spec` accepts; ``utility(u.spec) == u`` and
``utility(u.to_json()) == u`` hold for every built-in utility (for a Python function's, given the
function: ``utility(u.spec, functions={u.spec: u.fn}) == u``).

Vector parameters have one entry per objective. With ``n_objectives`` known,
their lengths are checked and their defaults filled at construction; without
it, defaults are resolved when the utility is called, from
``returns.shape[-1]``, and a length mismatch raises :class:`UtilityError` then.
Until resolved, such a default is ``None`` in :attr:`Utility.params`.

A Python function is a utility too (:class:`PythonUtility`, Python API only)::

    u = utility(lambda r: r.prod(-1), n_objectives=2)            # spec 'python:<module>.<lambda>'
    u = utility(my_fn, n_objectives=2, name="my-product")         # spec 'python:my-product'

``fn(returns)`` gets a torch tensor ``[..., d]`` (float32 or float64, CPU, possibly a non-contiguous
view) and returns the utilities ``[...]``: a torch tensor or a numpy array (or numpy scalar) of
floats. The result is cast to the input's dtype and device. It is checked once, at construction, on
probe batches of both dtypes and batch shapes (), (5,) and a non-contiguous (2, 3): it must return
floats of the batch shape, leave its input unchanged, give the same values for the same returns
twice, and score each return on its own (not depending on the rest of the batch). Non-finite values
(NaN, +-inf) are allowed, as for ``expr``: an action whose expected utility is not finite is never
greedy (:func:`mocdqn.learn.agent.greedy_actions`), and the exact oracle refuses NaN at a reachable
return. Its ``spec`` and ``name`` are ``python:<name>``, used in logs, eval.csv and the dashboard;
``to_json()`` records that name and the function's module and qualname, and nothing ever imports or
runs code from them: :func:`utility` (and so ``mocdqn.load``) builds such a spec only when the
function is passed again (``functions={"python:<name>": fn}``). Equality is by name and function
object.
"""
from __future__ import annotations

import functools
import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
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

    #: whether this utility is a user's Python function (:class:`PythonUtility`), not a built-in
    is_python = False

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



# --- Python functions -----------------------------------------------------------------------

#: the prefix of every Python function's spec (never a built-in's name)
PYTHON_PREFIX = "python:"
_NAME_CHARS = re.compile(r"[A-Za-z0-9_.:<>-]+")
_NAME_MAX = 200
#: batch shapes of the construction-time probe; the last one is passed as a non-contiguous view
PROBE_SHAPES: tuple[tuple[int, ...], ...] = ((), (5,), (2, 3))
_NUMPY_FLOATS = (np.float16, np.float32, np.float64)


class PythonUtility(Utility):
    """A user's Python function ``fn(returns [..., d]) -> [...]`` as a utility (see the module docstring).

    Build one with :func:`utility`. ``name`` and ``spec`` are ``python:<name>``; no parameters.
    """

    __slots__ = ("_fn", "_origin")

    is_python = True

    def __init__(self, fn: Callable[[torch.Tensor], Any], label: str, n_objectives: int) -> None:
        # Internal: `fn` is already checked by `_python_utility`.
        module, qualname = _origin(fn)
        spec = PYTHON_PREFIX + label
        self._fn = fn
        self._origin = (module, qualname)
        self._definition = Definition(spec, f"Python function {module}.{qualname}", (), None)
        self._params = {}
        self._n_objectives = n_objectives
        self._kernels_by_d = {}
        where = f"utility: {spec}"
        self._kernel = lambda r: _python_output(fn(r), r, where)

    @property
    def fn(self) -> Callable[[torch.Tensor], Any]:
        """The function itself."""
        return self._fn

    @property
    def label(self) -> str:
        """The name without the ``python:`` prefix (the ``name=`` given, else ``<module>.<qualname>``)."""
        return self.name[len(PYTHON_PREFIX):]

    @property
    def spec(self) -> str:
        """``python:<name>``; :func:`utility` turns it back into this utility only given the function
        (``functions={spec: fn}``)."""
        return self.name

    def to_json(self) -> dict[str, Any]:
        """``{"name": "python:<name>", "params": {}, "python": {"module": ..., "qualname": ...}}``: what the
        function is called, for people; nothing imports or runs it from this."""
        module, qualname = self._origin
        return {"name": self.name, "params": {}, "python": {"module": module, "qualname": qualname}}

    def with_params(self, **changes: Any) -> Utility:
        if changes:
            raise UtilityError(f"utility: {self.name} is a Python function and has no parameters to change; "
                               f"allowed: (none), got {', '.join(map(repr, changes))}")
        return self

    def _key(self) -> tuple[str, tuple[tuple[str, Any], ...]]:
        return self.name, (("python", id(self._fn)),)

    def __repr__(self) -> str:
        return f"PythonUtility(name={self.name!r}, fn={self._fn!r}, n_objectives={self._n_objectives!r})"


def _origin(fn: Callable) -> tuple[str, str]:
    """``(module, qualname)`` of a function, a callable object or a ``functools.partial`` of one."""
    while isinstance(fn, functools.partial):
        fn = fn.func
    module = getattr(fn, "__module__", None) or type(fn).__module__
    qualname = getattr(fn, "__qualname__", None) or type(fn).__qualname__
    return str(module), str(qualname)


def python_spec(name: str) -> str:
    """``python:<name>`` of a name given with or without the prefix (checked: :data:`_NAME_CHARS`)."""
    label = name.strip()
    if label[:len(PYTHON_PREFIX)].lower() == PYTHON_PREFIX:
        label = label[len(PYTHON_PREFIX):]
    if not label or len(label) > _NAME_MAX or not _NAME_CHARS.fullmatch(label):
        raise UtilityError(f"utility: name must be 1 to {_NAME_MAX} characters of letters, digits and _ . : < > -, "
                           f"got {name!r}")
    return PYTHON_PREFIX + label


def _python_output(value: Any, r: torch.Tensor, where: str) -> torch.Tensor:
    """The function's result for returns ``r [..., d]``, checked (floats of the batch shape) and cast to
    ``r``'s dtype and device."""
    if isinstance(value, torch.Tensor):
        out = value
    elif isinstance(value, (np.ndarray, np.generic)):
        if value.dtype.kind != "f":
            raise UtilityError(f"{where} must return floating values (float32 or float64), got numpy dtype {value.dtype}")
        array = np.asarray(value)
        if array.dtype.type not in _NUMPY_FLOATS:
            array = array.astype(np.float64)
        if not array.flags.writeable:
            array = array.copy()
        out = torch.as_tensor(array)
    else:
        raise UtilityError(f"{where} must return a torch.Tensor or a numpy array of floats, got {type(value).__name__}")
    if not out.is_floating_point():
        raise UtilityError(f"{where} must return floating values (float32 or float64), got dtype {out.dtype}")
    if out.shape != r.shape[:-1]:
        raise UtilityError(f"{where} must map returns [..., d] to one value per return, [...] (reduce the last "
                           f"axis, the objectives): got shape {list(out.shape)} for returns of shape {list(r.shape)}")
    if out.requires_grad and not r.requires_grad:
        out = out.detach()     # the function's own parameters; a utility is differentiable in the returns only
    return out.to(device=r.device, dtype=r.dtype)


def _probe_returns(shape: tuple[int, ...], d: int, dtype: torch.dtype) -> torch.Tensor:
    """Probe returns ``[*shape, d]``: the first ``prod(shape)`` of six fixed rows of mixed sign (the same
    rows for every shape); the (2, 3) batch as a non-contiguous view, laid out as the agent passes its
    translated atoms (objective-major)."""
    rows = torch.linspace(-1.75, 3.5, 6 * d, dtype=torch.float64).reshape(d, 6).t()   # [6, d]
    rows = rows[torch.tensor([3, 0, 5, 1, 4, 2])].to(dtype)
    n = math.prod(shape)
    x = rows[:n].reshape(*shape, d)
    if len(shape) == 2:
        x = x.transpose(-1, -2).contiguous().transpose(-1, -2)
    return x


def _same(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Element-wise equality with NaN equal to NaN."""
    return (a == b) | (torch.isnan(a) & torch.isnan(b))


def _row_text(x: torch.Tensor) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in x.double().reshape(-1).tolist()) + "]"


def _python_utility(fn: Callable, n_objectives: object, name: str | None) -> PythonUtility:
    """Check ``fn`` on the probe batches (see the module docstring) and make its utility."""
    d = check_n_objectives(n_objectives)
    if d is None:
        raise UtilityError("utility: a Python function needs n_objectives, the d of its returns [..., d], to be checked; "
                           "e.g. mocdqn.utility(fn, n_objectives=2)")
    if name is not None and not isinstance(name, str):
        raise UtilityError(f"utility: name must be a string, got {type(name).__name__}")
    module, qualname = _origin(fn)
    spec = python_spec(name) if name is not None else \
        PYTHON_PREFIX + re.sub(r"[^A-Za-z0-9_.:<>-]", "_", f"{module}.{qualname}")[:_NAME_MAX]
    where = f"utility: {spec}"
    alone: dict[torch.dtype, torch.Tensor] = {}
    with torch.no_grad():
        for dtype in (torch.float32, torch.float64):
            for shape in PROBE_SHAPES:
                outs = []
                for _ in range(2):
                    x = _probe_returns(shape, d, dtype)
                    kept = x.clone()
                    try:
                        value = fn(x)
                    except Exception as error:  # noqa: BLE001 - reported, one line
                        text = (str(error).strip().splitlines() or [""])[0]
                        raise UtilityError(
                            f"{where} raised {type(error).__name__} on probe returns of dtype {dtype}, shape {list(x.shape)} "
                            f"(it is called on float32 and float64 tensors [..., {d}], possibly non-contiguous views): {text}"
                        ) from error
                    if not torch.equal(x, kept):
                        raise UtilityError(f"{where} modified its input in place (probe returns of dtype {dtype}, shape "
                                           f"{list(x.shape)}); it must leave returns unchanged: compute on a copy "
                                           f"(r = r.clone()) or with out-of-place ops")
                    outs.append(_python_output(value, x, where).reshape(-1))
                first, second = outs
                differ = ~_same(first, second)
                if bool(differ.any()):
                    k = int(torch.nonzero(differ)[0, 0])
                    raise UtilityError(f"{where} must be deterministic (a function of the returns alone), but two calls on "
                                       f"the same {dtype} returns of shape {list(x.shape)} gave {first[k].item():.6g} then "
                                       f"{second[k].item():.6g} at return {_row_text(x.reshape(-1, d)[k])}")
                # every shape holds the first rows of the same six: each return must score alike in any batch
                if dtype not in alone:
                    alone[dtype] = first
                    continue
                ref = alone[dtype]
                m = min(len(ref), len(first))
                tol = 1e-5 if dtype == torch.float32 else 1e-12
                close = torch.isclose(first[:m], ref[:m], rtol=tol, atol=tol, equal_nan=True)
                if not bool(close.all()):
                    k = int(torch.nonzero(~close)[0, 0])
                    raise UtilityError(f"{where} must score each return on its own, not depending on the rest of the "
                                       f"batch, but the {dtype} return {_row_text(x.reshape(-1, d)[k])} scored "
                                       f"{ref[k].item():.6g} in a batch of shape {[len(ref)] if len(ref) > 1 else []} and "
                                       f"{first[k].item():.6g} in one of shape {list(shape)}")
                if len(first) > len(ref):
                    alone[dtype] = first
    return PythonUtility(fn, spec[len(PYTHON_PREFIX):], d)


def _python_name(spec: object) -> str | None:
    """The ``python:<name>`` a spec (text, JSON text or mapping) names, or None for a built-in's spec."""
    name: object = None
    if isinstance(spec, Mapping):
        name = spec.get("name")
    elif isinstance(spec, str):
        text = spec.strip()
        if text.startswith("{"):
            try:
                loaded = json.loads(text)
            except json.JSONDecodeError:
                return None                       # the built-in parser says what is wrong
            name = loaded.get("name") if isinstance(loaded, dict) else None
        else:
            name = text
    if isinstance(name, str) and name.strip()[:len(PYTHON_PREFIX)].lower() == PYTHON_PREFIX:
        return python_spec(name)
    return None


def python_functions(functions: object, where: str = "functions") -> dict[str, Callable | Utility]:
    """``{"python:<name>": fn}`` from a mapping of names (with or without ``python:``) to functions (or their
    :class:`PythonUtility`); ``where`` names the argument in errors."""
    if functions is None:
        return {}
    if not isinstance(functions, Mapping):
        raise UtilityError(f"{where}: must map a Python utility's name to its function, e.g. "
                           f"{{'python:my-utility': fn}}, got {type(functions).__name__}")
    out: dict[str, Callable | Utility] = {}
    for key, fn in functions.items():
        if not isinstance(key, str):
            raise UtilityError(f"{where}: keys must be the names of Python utilities (strings), got {key!r}")
        if not callable(fn) or (isinstance(fn, Utility) and not fn.is_python):
            raise UtilityError(f"{where}: {key!r} must map to a Python function, got {type(fn).__name__}")
        out[python_spec(key)] = fn
    return out


def _from_python_spec(spec_name: str, n: int | None, functions: object) -> Utility:
    """The utility a ``python:<name>`` spec names, from the functions passed: code is never looked up by name."""
    given = python_functions(functions)
    label = spec_name[len(PYTHON_PREFIX):]
    if spec_name not in given:
        have = f" (given: {', '.join(given)})" if given else ""
        raise UtilityError(f"utility: {spec_name!r} is a Python function; it is never imported or run from its name, so "
                           f"pass the function again, e.g. mocdqn.load(path, utilities={{{spec_name!r}: fn}}) or "
                           f"mocdqn.utility(fn, n_objectives=d, name={label!r}){have}")
    fn = given[spec_name]
    if isinstance(fn, PythonUtility):
        fn = fn.fn
    return _python_utility(fn, n, label)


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




def utility(spec: Utility | Mapping[str, Any] | str | Callable[[torch.Tensor], Any], n_objectives: int | None = None,
            *, name: str | None = None, functions: Mapping[str, Callable] | None = None) -> Utility:
    """Make a utility from a spec: a Utility, ``{"name": ..., "params": {...}}``, that dict as JSON,
    a compact string (the grammar: :mod:`mocdqn.utilities.spec`), or a Python function.

    Args:
        spec: a Utility, a dict, a JSON string, a compact string, or a function
            ``fn(returns [..., d]) -> [...]`` (checked on probe batches now: see the module docstring).
        n_objectives: d, if known: vector lengths are checked and defaults filled now (a function: required).
        name: a function's name (its spec is ``python:<name>``; default ``python:<module>.<qualname>``).
        functions: ``{"python:<name>": fn}``, the functions a ``python:<name>`` spec (or its JSON) may name;
            without its function such a spec is refused (no code is ever imported from a name).

    Raises:
        UtilityError: one-line message naming the offending name or parameter and what is allowed.
    """
    n = check_n_objectives(n_objectives)
    if isinstance(spec, PythonUtility):
        if (n is None or n == spec.n_objectives) and (name is None or python_spec(name) == spec.name):
            return spec
        return _python_utility(spec.fn, n or spec.n_objectives, spec.label if name is None else name)
    if name is not None and not (callable(spec) and not isinstance(spec, Utility)):
        raise UtilityError("utility: name= names a Python function's utility; a built-in is named by its spec")
    if isinstance(spec, Utility):
        if n is None or n == spec.n_objectives:
            return spec
        return _build(spec._definition, spec.to_json()["params"], n)
    python = _python_name(spec)
    if python is not None:
        return _from_python_spec(python, n, functions)
    if isinstance(spec, Mapping):
        return _build(*parse_mapping(spec), n)
    if callable(spec) and not isinstance(spec, str):
        return _python_utility(spec, n, name)
    if not isinstance(spec, str):
        raise UtilityError(
            f"utility: spec must be a Utility, a dict, a JSON string or a compact string, or a Python function "
            f"fn(returns[..., d]) -> [...], got {type(spec).__name__}"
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
