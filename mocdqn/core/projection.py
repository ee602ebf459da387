r"""Projection of the distributional Bellman target onto the fixed grid.

For a categorical distribution ``p`` over the joint atoms ``z`` of a
:class:`~mocdqn.core.support.Support`, the target ``r + gamma * Z`` puts mass ``p_k`` on the
point ``T z_k = r + gamma * z_k`` (per objective), which in general is not an atom.
The *multilinear split* shares that mass among the ``2^d`` atoms around ``T z_k``:
per objective j the weight of atom ``z_{j,i}`` is the hat kernel

.. math::  h_{j,i}(x) = \Big[1 - \frac{|\mathrm{clip}(x, V_{MIN_j}, V_{MAX_j}) - z_{j,i}|}{\Delta z_j}\Big]_0^1

and the joint weight is the product over objectives. For d = 1 this is exactly the
C51 projection (Bellemare et al. 2017, Alg. 1). Because the kernel is a product, the
projection factorises: apply the one-dimensional projection matrix
``W_j[b, i, s] = h_{j,i}(r_{b,j} + gamma_{b,j} z_{j,s})`` along axis j, one axis at a
time. Each step is a batched matrix product, ``O(B K n_j)`` instead of the
``O(B K 2^d)`` scatter with its index arithmetic, and it has no special cases: a target
on an atom gives weights (1, 0) and a clipped target lands on the edge atom, so mass is
conserved (each column of ``W_j`` sums to one) without the floor == ceil fix-ups of
public C51 code.

On an axis whose atoms are given (``Support.values``, not evenly spaced) the kernel is the same
linear split between the two atoms around ``x``, ``z_l <= x < z_{l+1}``, with the local spacing
``z_{l+1} - z_l`` in place of ``Delta z_j``: a point on an atom still keeps all its mass there.
"""
from __future__ import annotations

import functools

import numpy as np
import torch

from .support import Support


@functools.lru_cache(maxsize=64)
def _axis_atoms(lo: float, hi: float, n: int, device, values: tuple[float, ...] | None = None) -> torch.Tensor:
    if values is not None:
        return torch.tensor(values, dtype=torch.float64, device=device)
    return torch.linspace(lo, hi, n, dtype=torch.float64, device=device)


def _given_positions(x: np.ndarray, atoms: np.ndarray) -> np.ndarray:
    """Fractional atom index of each (clipped) ``x`` on an axis of given atoms: ``l + (x - z_l) / (z_{l+1} - z_l)``
    with ``z_l <= x < z_{l+1}`` (the last interval closed), float64."""
    lower = np.clip(np.searchsorted(atoms, x, side="right") - 1, 0, len(atoms) - 2)
    return lower + (x - atoms[lower]) / (atoms[lower + 1] - atoms[lower])


def axis_kernel(rewards_j: torch.Tensor, discounts_j: torch.Tensor, support: Support, j: int) -> torch.Tensor:
    """One-dimensional projection matrices for objective j.

    Args:
        rewards_j: ``[B]`` rewards of objective j.
        discounts_j: ``[B]`` discount of objective j (0 on terminal transitions).
    Returns:
        ``W [B, n_j (target atom), n_j (source atom)]``; every column sums to 1.
    """
    dtype, device = rewards_j.dtype, rewards_j.device
    z = _axis_atoms(support.v_min[j], support.v_max[j], support.n_atoms[j], device, support.values[j])
    tz = (rewards_j.double()[:, None] + discounts_j.double()[:, None] * z[None, :]).clamp(support.v_min[j], support.v_max[j])
    if support.values[j] is not None:
        # the hat kernel in atom-index units: 1 - |position - i|, the position from the local spacing
        b = torch.from_numpy(_given_positions(tz.cpu().numpy(), z.cpu().numpy())).to(device)
        idx = torch.arange(support.n_atoms[j], dtype=torch.float64, device=device)
        w = (1.0 - (b[:, None, :] - idx[None, :, None]).abs()).clamp_(0.0, 1.0)
        return w.to(dtype)
    # float64 for the kernel so that targets on atoms split as exactly (1, 0)
    w = (1.0 - (tz[:, None, :] - z[None, :, None]).abs() / support.delta[j]).clamp_(0.0, 1.0)
    return w.to(dtype)


@functools.lru_cache(maxsize=64)
def _grid(support: Support) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every axis's atoms padded to the longest axis, ``[d, n_max]`` (with 0; the atoms are
    :func:`_axis_atoms`' own float64 values), and per axis ``v_min``, ``v_max``, ``delta`` and the last
    atom's index, ``[d, 1]``."""
    n_max = max(support.n_atoms)
    z = np.zeros((support.n_objectives, n_max), dtype=np.float64)
    for j, (lo, hi, n) in enumerate(zip(support.v_min, support.v_max, support.n_atoms)):
        z[j, :n] = _axis_atoms(lo, hi, n, None, support.values[j]).numpy()
    col = lambda v: np.asarray(v, dtype=np.float64)[:, None]  # noqa: E731
    return z, col(support.v_min), col(support.v_max), col(support.delta), np.asarray(support.n_atoms)[:, None] - 1


def axis_kernels(rewards: torch.Tensor, discounts: torch.Tensor, support: Support) -> torch.Tensor:
    """Every objective's projection matrices at once: ``W [B, d, n_max (target), n_max (source)]``.

    ``W[:, j, :n_j, :n_j]`` equals :func:`axis_kernel` of objective j. The hat kernel puts a source
    atom's mass on two neighbouring targets only, so the matrices are built as two taps per source
    (the lower target ``floor(b)`` gets ``1 - frac(b)``, the upper one ``frac(b)``, with
    ``b = (clip(r + gamma z) - V_MIN) / delta`` in float64, so that a target on an atom splits as
    exactly (1, 0)) written into zeros: the ``n^2``-sized matrices are written once, not computed.
    The taps are a few thousand numbers, computed with numpy (a torch call on so few costs more in
    dispatch than in arithmetic).
    """
    z, lo, hi, dz, last = _grid(support)
    r = rewards.detach().cpu().double().numpy()[:, :, None]
    g = discounts.detach().cpu().double().numpy()[:, :, None]
    B, d = r.shape[:2]
    n_max = z.shape[1]
    x = np.minimum(np.maximum(r + g * z[None], lo[None]), hi[None])
    b = (x - lo[None]) / dz[None]                                                            # [B, d, n_src]
    for j, atoms in enumerate(support.values):
        if atoms is not None:       # given atoms: the position from the interval around each target
            n_j = support.n_atoms[j]
            b[:, j, :n_j] = _given_positions(x[:, j, :n_j], z[j, :n_j])
    lower = np.minimum(np.floor(b).clip(min=0).astype(np.int64), last[None])
    upper = np.minimum(lower + 1, last[None])
    frac = (b - lower).clip(0.0, 1.0)
    dtype = torch.empty((), dtype=rewards.dtype).numpy().dtype
    w = np.zeros((B, d, n_max, n_max), dtype=dtype)
    bi, ji, si = np.ogrid[:B, :d, :n_max]
    w[bi, ji, lower, si] = 1.0 - frac
    w[bi, ji, upper, si] += frac                        # upper == lower only on the last atom, where frac is 0
    return torch.from_numpy(w).to(rewards.device)


def project(probs: torch.Tensor, rewards: torch.Tensor, discounts: torch.Tensor, support: Support) -> torch.Tensor:
    """Project ``r + discount * Z`` onto ``support`` (exact multilinear split).

    Args:
        probs: ``[B, K]`` source distributions over the joint atoms (C order), or
            ``[G, B, K]``: G groups (e.g. learners) of distributions for the same B
            transitions, which share each row's projection matrices (built once, not G times).
        rewards: ``[B, d]`` rewards.
        discounts: ``[B, d]`` per-objective discounts, 0 where the transition is terminal.
        support: the grid, with ``K = prod(n_atoms)``.
    Returns:
        Projected distributions shaped like ``probs`` (same dtype); each row keeps its mass.

    Worked example (Dopamine's C51 test): onto the grid [3..7], source weights
    [.1, .2, .3, .2, .2], reward -6, discount 2 shift the atoms to [0, 2, 4, 6, 8]:

    >>> s = Support(v_min=[3], v_max=[7], n_atoms=[5])
    >>> p = torch.tensor([[.1, .2, .3, .2, .2]])
    >>> project(p, torch.tensor([[-6.]]), torch.tensor([[2.]]), s).tolist()  # doctest: +ELLIPSIS
    [[0.3..., 0.3..., 0.0, 0.2..., 0.2...]]
    """
    if probs.dim() not in (2, 3):
        raise ValueError(f"probs: expected [B, K] or [G, B, K], got shape {tuple(probs.shape)}")
    G = probs.shape[0] if probs.dim() == 3 else 1
    B, K = probs.shape[-2:]
    d = support.n_objectives
    if K != support.n_total:
        raise ValueError(f"probs: expected {support.n_total} atoms per row (support {support.n_atoms}), got {K}")
    if rewards.shape != (B, d) or discounts.shape != (B, d):
        raise ValueError(f"rewards/discounts: expected shape ({B}, {d}), got {tuple(rewards.shape)} and {tuple(discounts.shape)}")
    n = support.n_atoms
    kernels = axis_kernels(rewards.to(probs.dtype), discounts.to(probs.dtype), support)   # [B, d, n_max, n_max]
    # rows first: [B, G, K], so that the groups are one more leading axis of each row's grid
    p = probs.reshape(G, B, K).transpose(0, 1) if G > 1 else probs.reshape(B, K)
    # Each step contracts the last axis and puts the result in front, ``W [B, n_tgt, n_src] @ p^T
    # [B, n_src, rest] -> [B, n_tgt, rest]`` (the transposed operand is a BLAS flag, not a copy): after d
    # steps the objectives are back in their order, with the groups' axis, if any, last. No axis is
    # ever moved by a copy (measured at d = 3, n = 21, B = 64: 2.2 ms, against 3.7 ms moving middle
    # axes to the front).
    for j in reversed(range(d)):
        w = kernels[:, j, :n[j], :n[j]]                                   # [B, n_tgt, n_src]
        p = torch.bmm(w, p.reshape(B, K * G // n[j], n[j]).transpose(1, 2))
    if G > 1:
        return p.reshape(B, K, G).permute(2, 0, 1).reshape(probs.shape)
    return p.reshape(probs.shape)


def clipped_mass(probs: torch.Tensor, rewards: torch.Tensor, discounts: torch.Tensor, support: Support) -> torch.Tensor:
    """How much of ``r + discount * Z`` falls outside the grid, per objective: ``[d, 2]`` float64, the
    mass below ``V_MIN_j`` (column 0) and above ``V_MAX_j`` (column 1), summed over the rows (and groups).

    The projection puts that mass on the edge atom (it is not lost, but the distribution it stands for
    is wrong there): a support that holds every return the task can pay has none. ``probs``,
    ``rewards``, ``discounts`` as in :func:`project`; each objective is read from its marginal.

    >>> s = Support(v_min=[0], v_max=[1], n_atoms=[3])
    >>> clipped_mass(torch.tensor([[.5, .25, .25]]), torch.tensor([[0.75]]), torch.tensor([[1.]]), s).tolist()
    [[0.0, 0.5]]
    """
    G = probs.shape[0] if probs.dim() == 3 else 1
    B, K = probs.shape[-2:]
    n = support.n_atoms
    p = probs.reshape(G, B, *n).double()
    r = rewards.detach().double()
    g = discounts.detach().double()
    out = torch.zeros(len(n), 2, dtype=torch.float64)
    for j in range(len(n)):
        others = tuple(2 + k for k in range(len(n)) if k != j)
        marginal = p.sum(dim=others) if others else p                                # [G, B, n_j]
        z = torch.as_tensor(support.axis(j), dtype=torch.float64)
        shifted = r[:, j, None] + g[:, j, None] * z[None]                            # [B, n_j]
        tol = 1e-9 * max(1.0, abs(support.v_min[j]), abs(support.v_max[j]))
        out[j, 0] = (marginal * (shifted < support.v_min[j] - tol)[None]).sum()
        out[j, 1] = (marginal * (shifted > support.v_max[j] + tol)[None]).sum()
    return out


def project_points(points: torch.Tensor, weights: torch.Tensor, support: Support) -> torch.Tensor:
    """Multilinear split of a weighted point set onto the grid.

    Args:
        points: ``[N, d]`` return vectors; weights: ``[N]`` (e.g. probabilities).
    Returns:
        ``[K]`` distribution over the joint atoms (float64): the projection of
        ``sum_n weights_n * delta(points_n)``; used for the exact "truth on the same grid".
    """
    points = torch.as_tensor(points, dtype=torch.float64)
    weights = torch.as_tensor(weights, dtype=torch.float64)
    N, d = points.shape
    out = weights.clone()[:, None]  # [N, 1]
    for j in range(d):
        zero = torch.zeros(N, dtype=torch.float64)
        # a delta at the point is "reward = point, discount 0" applied to any source atom
        w = axis_kernel(points[:, j], zero, support, j)[:, :, 0]  # [N, n_j]
        out = (out[:, :, None] * w[:, None, :]).reshape(N, -1)
    return out.sum(0)


def project_scatter(probs: torch.Tensor, rewards: torch.Tensor, discounts: torch.Tensor, support: Support) -> torch.Tensor:
    """The straightforward alternative: scatter each atom's mass to its 2^d corners.

    Same result as :func:`project` (up to float rounding); kept as the benchmark's
    baseline. Vectorised over batch and atoms (a loop over the 2^d corners only), with
    public C51 code's ``floor == ceil`` fix-up (all mass to the lower corner).
    """
    B, K = probs.shape
    d = support.n_objectives
    dtype = probs.dtype
    atoms = support.atoms_tensor(dtype, probs.device)                   # [K, d]
    lo = torch.tensor(support.v_min, dtype=dtype)
    hi = torch.tensor(support.v_max, dtype=dtype)
    dz = torch.tensor(support.delta, dtype=dtype)
    tz = (rewards.to(dtype)[:, None, :] + discounts.to(dtype)[:, None, :] * atoms[None]).clamp(lo, hi)  # [B, K, d]
    b = (tz - lo) / dz
    for j, values in enumerate(support.values):
        if values is not None:      # given atoms: the fractional index from the interval around each target
            b[..., j] = torch.from_numpy(_given_positions(tz[..., j].double().numpy(), np.asarray(values))).to(dtype)
    lower, upper = b.floor().long(), b.ceil().long()
    w_upper = b - lower.to(dtype)
    w_lower = torch.where(lower == upper, torch.ones_like(b), upper.to(dtype) - b)
    strides = [1] * d
    for j in range(d - 2, -1, -1):
        strides[j] = strides[j + 1] * support.n_atoms[j + 1]
    out = torch.zeros(B * K, dtype=dtype, device=probs.device)
    offset = (torch.arange(B, device=probs.device) * K)[:, None]
    for corner in range(2 ** d):
        index, mass = offset, probs
        for j in range(d):
            up = (corner >> (d - 1 - j)) & 1
            index = index + (upper[..., j] if up else lower[..., j]) * strides[j]
            mass = mass * (w_upper[..., j] if up else w_lower[..., j])
        out.index_add_(0, index.reshape(-1), mass.reshape(-1))
    return out.view(B, K)
