"""The maths of the built-in utilities: pure batched functions ``returns [..., d] -> [...]``.

Every kernel takes the returns first and then its parameters, in the order :data:`KERNELS`
lists them. A scalar parameter may be a Python number or a tensor that broadcasts against
``returns[..., 0]``; a vector parameter is a tensor whose last axis has one entry per
objective. So one call evaluates one utility (``w [d]``) or a whole family of them stacked
along a leading axis (``w [M, 1, ..., d]`` against ``returns [1, ..., d]``).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

# Discounted or float32 accumulations land a hair off integers (in float32 the
# spacing near 19 is 1.9e-6), so 19.000001 steps must still count as 19. The
# tolerance grows with the threshold's magnitude, like math.isclose.
DST_TOL = 1e-6


def product(returns: torch.Tensor) -> torch.Tensor:
    """[..., d] -> [...]: prod_j r_j."""
    return returns.prod(dim=-1)


def minimum(returns: torch.Tensor) -> torch.Tensor:
    """[..., d] -> [...]: min_j r_j."""
    return returns.amin(dim=-1)


def maximum(returns: torch.Tensor) -> torch.Tensor:
    """[..., d] -> [...]: max_j r_j."""
    return returns.amax(dim=-1)


def weighted(returns: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """returns [..., d], w [d] -> [...]: sum_j w_j r_j."""
    return (returns * w).sum(dim=-1)


def sorted_objectives(returns: torch.Tensor) -> list[torch.Tensor]:
    """The objectives of ``returns [..., d]`` in ascending order, as d tensors ``[...]``.

    Up to 8 objectives by an odd-even transposition network of element-wise minima and maxima over
    the objectives' slices (``torch.sort`` along a short last axis is many times slower); beyond
    that, ``torch.sort``.
    """
    d = returns.shape[-1]
    if d > 8:
        return list(returns.sort(dim=-1).values.unbind(-1))
    cols = list(returns.unbind(-1))
    for rnd in range(d):
        for j in range(rnd % 2, d - 1, 2):
            cols[j], cols[j + 1] = torch.minimum(cols[j], cols[j + 1]), torch.maximum(cols[j], cols[j + 1])
    return cols


def ggi(returns: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """returns [..., d], w [d] -> [...]: sum_j w_j sort_asc(r)_j (w_0 weighs the worst objective)."""
    w = torch.as_tensor(w, dtype=returns.dtype, device=returns.device)
    total = None
    for j, col in enumerate(sorted_objectives(returns)):
        term = w[..., j] * col
        total = term if total is None else total + term
    return total


def ideal_distance(returns: torch.Tensor, w: torch.Tensor, ideal: torch.Tensor) -> torch.Tensor:
    """returns [..., d], w [d], ideal [d] -> [...]: -(sum_j w_j (ideal_j - r_j))^2.

    The paper's u5 verbatim: the square of the weighted *sum* of gaps, not a
    weighted squared distance, so gaps of opposite sign cancel.
    """
    return -((w * (ideal - returns)).sum(dim=-1) ** 2)


def nash(returns: torch.Tensor, floor: float | torch.Tensor) -> torch.Tensor:
    """[..., d] -> [...]: sum_j log(max(r_j, floor)); the floor keeps log finite at r_j <= 0."""
    floor = torch.as_tensor(floor, dtype=returns.dtype)
    if floor.ndim:                                     # one floor per sample or learner: [..., 1] against [..., d]
        floor = floor.unsqueeze(-1)
    return torch.maximum(returns, floor).log().sum(dim=-1)


def dst_debt(returns: torch.Tensor, debt, deadline, fee, penalty) -> torch.Tensor:
    """[..., 2] -> [...]: Deep-Sea-Treasure debt/deadline utility.

    With treasure = r0 and time = -r1 (r1 is the negative fuel/time reward)::

        treasure - debt                                  if treasure >= debt and time <= deadline
        treasure - debt - ((time - deadline)^2 + fee)    if treasure >= debt and time > deadline
        penalty                                          if treasure < debt

    Example: (23.7, -19) -> 3.7; with deadline 17 -> 3.7 - (2^2 + 1) = -1.3.
    """
    treasure = returns[..., 0]
    negative_time = returns[..., 1]                     # time = -r1: compared and squared as r1 + deadline
    paid = treasure >= debt - DST_TOL * (1.0 + abs(debt))
    on_time = negative_time >= -(deadline + DST_TOL * (1.0 + abs(deadline)))
    kept = treasure - debt
    late = kept - ((negative_time + deadline).square_() + fee)
    penalty = torch.as_tensor(penalty, dtype=kept.dtype, device=kept.device)   # scalar or stacked per learner
    return torch.where(paid, torch.where(on_time, kept, late), penalty)


@dataclass(frozen=True)
class Kernel:
    """A batched kernel and the names of its parameters, in call order."""

    fn: Callable[..., torch.Tensor]
    params: tuple[str, ...] = ()


#: The one table of built-in kernels, by utility name (``expr`` compiles its own, :mod:`.expr`).
KERNELS: dict[str, Kernel] = {
    "product": Kernel(product),
    "min": Kernel(minimum),
    "max": Kernel(maximum),
    "weighted": Kernel(weighted, ("w",)),
    "ggi": Kernel(ggi, ("w",)),
    "ideal-distance": Kernel(ideal_distance, ("w", "ideal")),
    "nash": Kernel(nash, ("floor",)),
    "dst-debt": Kernel(dst_debt, ("debt", "deadline", "fee", "penalty")),
}
