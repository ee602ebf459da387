"""The fixed multivariate categorical support (paper Sec. 4.1).

Each objective j has ``n_atoms[j]`` evenly spaced atoms on ``[v_min[j], v_max[j]]``, or
atoms at given values (``values[j]``, strictly increasing: say the rewards a task can pay,
so that each of them is an atom and a threshold between two of them is resolved exactly);
the joint support is their Cartesian product, flattened in C order (the last
objective varies fastest), so a distribution is a vector of ``K = prod(n_atoms)``
probabilities.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import torch

#: Above this many joint atoms a network's output layer no longer fits a laptop.
MAX_ATOMS = 200_000
#: Largest |v_min|, |v_max|: atoms are float32, and a product of up to six objectives' returns
#: (the product utility on Fruit-Tree) stays below float32's maximum (3.4e38) from here.
MAX_ABS_VALUE = 1e6


class SupportError(ValueError):
    """A support parameter is invalid; the message names it and what is allowed."""


def _as_tuple(name: str, value, d: int | None, cast) -> tuple:
    if isinstance(value, (int, float, np.integer, np.floating)):
        if d is None:
            return (cast(value),)
        return (cast(value),) * d
    try:
        out = tuple(cast(v) for v in value)
    except (TypeError, ValueError):
        raise SupportError(f"{name}: must be a number or a list of numbers, got {value!r}") from None
    if d is not None and len(out) not in (1, d):
        allowed = "1 value" if d == 1 else f"1 or {d} values (one per objective)"
        raise SupportError(f"{name}: needs {allowed}, got {len(out)}")
    if d is not None and len(out) == 1:
        out = out * d
    return out


@dataclass(frozen=True, eq=True)
class Support:
    """Per-objective grid; ``atoms`` is ``[K, d]`` in C order (last objective fastest).

    >>> s = Support(v_min=[0, 0], v_max=[10, 10], n_atoms=[11, 11])
    >>> s.n_objectives, s.n_total, s.atoms[1].tolist()
    (2, 121, [0.0, 1.0])

    Atoms at given values on an axis (``None``: evenly spaced from ``v_min``, ``v_max``, ``n_atoms``):

    >>> s = Support(v_min=[None, -2], v_max=[None, 0], n_atoms=[None, 3], values=[[0, 0.7, 8.2], None])
    >>> s.n_atoms, s.v_max, s.axis(0).tolist()
    ((3, 3), (8.2, 0.0), [0.0, 0.7, 8.2])
    """

    v_min: tuple[float, ...]
    v_max: tuple[float, ...]
    n_atoms: tuple[int, ...]
    #: per objective, its atoms' values when they are given (not evenly spaced), else None
    values: tuple[tuple[float, ...] | None, ...]

    def __init__(self, v_min: Sequence[float] | float | None = None, v_max: Sequence[float] | float | None = None,
                 n_atoms: Sequence[int] | int | None = None, n_objectives: int | None = None,
                 values: Sequence[Sequence[float] | None] | None = None):
        # the first vector given fixes d; the others must match it
        lengths = [len(x) for x in (values, v_min, v_max, n_atoms) if x is not None and not np.isscalar(x)]
        d = n_objectives or (lengths[0] if lengths else 1)
        given = _axis_values(values, d)
        if any(v is None for v in given) and any(x is None for x in (v_min, v_max, n_atoms)):
            missing = [k for k, x in (("v_min", v_min), ("v_max", v_max), ("n_atoms", n_atoms)) if x is None]
            raise SupportError(f"{', '.join(missing)}: needed for the objectives whose atoms are not given in `values`")
        # an axis given by its values takes its bounds and count from them (or checks them when given too)
        lo = _with_values("v_min", v_min, given, d, float, lambda v: v[0])
        hi = _with_values("v_max", v_max, given, d, float, lambda v: v[-1])
        try:
            n = _with_values("n_atoms", n_atoms, given, d, _strict_int, len)
        except (SupportError, ValueError) as e:   # a lone non-integer (2.5, True) fails in _strict_int itself
            if isinstance(e, SupportError) and "given in `values`" in str(e):
                raise
            raise SupportError(f"n_atoms: must be whole numbers >= 2, got {n_atoms!r}") from None
        for j in range(d):
            if not (math.isfinite(lo[j]) and math.isfinite(hi[j])):
                raise SupportError(f"v_min/v_max: must be finite, got [{lo[j]}, {hi[j]}] for objective {j}")
            for name, value in (("v_min", lo[j]), ("v_max", hi[j])):
                if abs(value) > MAX_ABS_VALUE:
                    raise SupportError(f"{name}: must be within +-{MAX_ABS_VALUE:g} (atoms are float32), "
                                       f"got {value:g} for objective {j}")
            if lo[j] >= hi[j]:
                raise SupportError(f"v_min: must be < v_max, got v_min={lo[j]} >= v_max={hi[j]} for objective {j}")
            if n[j] < 2:
                raise SupportError(f"n_atoms: must be >= 2 per objective, got {n[j]} for objective {j}")
        total = math.prod(n)
        if total > MAX_ATOMS:
            raise SupportError(f"n_atoms: the joint grid has {total} atoms; allowed at most {MAX_ATOMS}")
        object.__setattr__(self, "v_min", lo)
        object.__setattr__(self, "v_max", hi)
        object.__setattr__(self, "n_atoms", n)
        object.__setattr__(self, "values", given)

    @property
    def n_objectives(self) -> int:
        return len(self.n_atoms)

    @property
    def n_total(self) -> int:
        """K, the number of joint atoms."""
        return math.prod(self.n_atoms)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.n_atoms

    @property
    def delta(self) -> tuple[float, ...]:
        """Atom spacing per objective, (v_max - v_min) / (n - 1) (the mean spacing on an axis of given values)."""
        return tuple((hi - lo) / (n - 1) for lo, hi, n in zip(self.v_min, self.v_max, self.n_atoms))

    @property
    def uniform(self) -> bool:
        """Every axis evenly spaced (no ``values`` given)."""
        return all(v is None for v in self.values)

    def axis(self, j: int) -> np.ndarray:
        """The atoms of objective j, float64 ``[n_j]``."""
        if self.values[j] is not None:
            return np.asarray(self.values[j], dtype=np.float64)
        return np.linspace(self.v_min[j], self.v_max[j], self.n_atoms[j])

    @cached_property
    def axes(self) -> tuple[np.ndarray, ...]:
        return tuple(self.axis(j) for j in range(self.n_objectives))

    @cached_property
    def atoms(self) -> np.ndarray:
        """Joint atoms ``[K, d]`` (float64), C order: last objective fastest."""
        grids = np.meshgrid(*self.axes, indexing="ij")
        return np.stack([g.reshape(-1) for g in grids], axis=-1)

    def atoms_tensor(self, dtype=torch.float32, device=None) -> torch.Tensor:
        return torch.as_tensor(self.atoms, dtype=dtype, device=device)

    def to_json(self) -> dict:
        """``{"v_min", "v_max", "n_atoms"}``, and ``"values"`` (per objective a list or null) when an axis has
        given values."""
        out = {"v_min": list(self.v_min), "v_max": list(self.v_max), "n_atoms": list(self.n_atoms)}
        if not self.uniform:
            out["values"] = [None if v is None else list(v) for v in self.values]
        return out

    @classmethod
    def from_json(cls, data: dict) -> Support:
        missing = {"v_min", "v_max", "n_atoms"} - set(data)
        if missing:
            raise SupportError(f"support: missing field(s) {sorted(missing)}; needs v_min, v_max, n_atoms")
        unknown = set(data) - {"v_min", "v_max", "n_atoms", "values"}
        if unknown:
            raise SupportError(f"support: unknown field(s) {sorted(unknown)}; allowed: v_min, v_max, n_atoms, values")
        return cls(v_min=data["v_min"], v_max=data["v_max"], n_atoms=data["n_atoms"], values=data.get("values"))

    def marginal(self, probs: np.ndarray, keep: Sequence[int]) -> np.ndarray:
        """Marginal of ``probs[..., K]`` over the objectives in ``keep`` -> ``[..., n_keep0, n_keep1, ...]``."""
        keep = tuple(keep)
        grid = np.asarray(probs).reshape(*np.shape(probs)[:-1], *self.n_atoms)
        lead = np.ndim(probs) - 1
        drop = tuple(lead + j for j in range(self.n_objectives) if j not in keep)
        out = grid.sum(axis=drop)
        # sum() keeps the remaining objectives in increasing order; reorder to `keep`'s order
        order = sorted(keep)
        perm = list(range(lead)) + [lead + order.index(j) for j in keep]
        return np.transpose(out, perm)


def _axis_values(values, d: int) -> tuple[tuple[float, ...] | None, ...]:
    """``values`` checked: None, or one entry per objective, each None or >= 2 strictly increasing finite numbers."""
    if values is None:
        return (None,) * d
    if isinstance(values, (str, bytes)) or np.isscalar(values) or len(values) != d:
        raise SupportError(f"values: needs one entry per objective ({d}), each a list of atoms or null; got {values!r}")
    out = []
    for j, v in enumerate(values):
        if v is None:
            out.append(None)
            continue
        try:
            axis = tuple(float(x) for x in v)
        except (TypeError, ValueError):
            raise SupportError(f"values: objective {j}'s atoms must be a list of numbers, got {v!r}") from None
        if len(axis) < 2:
            raise SupportError(f"values: objective {j} needs at least 2 atoms, got {len(axis)}")
        if not all(math.isfinite(x) and abs(x) <= MAX_ABS_VALUE for x in axis):
            raise SupportError(f"values: objective {j}'s atoms must be finite and within +-{MAX_ABS_VALUE:g}, got {list(axis)}")
        if any(b <= a for a, b in zip(axis, axis[1:])):
            raise SupportError(f"values: objective {j}'s atoms must be strictly increasing, got {list(axis)}")
        out.append(axis)
    return tuple(out)


def _with_values(name: str, value, given, d: int, cast, derive) -> tuple:
    """Per objective, ``value``'s entry (``_as_tuple``), or, on an axis whose atoms are given, the one derived
    from them: there the entry may be left out (None, or ``value`` None or a lone number for the other
    axes), and one given must agree with the atoms."""
    derived = [None if atoms is None else cast(derive(atoms)) for atoms in given]
    explicit = value is not None and not np.isscalar(value)
    if value is None:
        base = (None,) * d
    elif explicit:
        entries = list(value)
        if len(entries) == d:
            entries = [derived[j] if x is None and derived[j] is not None else x for j, x in enumerate(entries)]
        base = _as_tuple(name, entries, d, cast)
    else:
        base = _as_tuple(name, value, d, cast)
    out = []
    for j, own in enumerate(derived):
        if own is None:
            out.append(base[j])
            continue
        if explicit and base[j] != own:
            raise SupportError(f"{name}: objective {j} is {base[j]!r} but its atoms given in `values` imply {own!r}")
        out.append(own)
    return tuple(out)


def _strict_int(v) -> int:
    if isinstance(v, bool):
        raise ValueError
    f = float(v)
    if not f.is_integer():
        raise ValueError
    return int(f)
