r"""The particle representation of the joint return distribution (``Config.representation = "particles"``).

Per learner and action the network gives ``N`` equally weighted points ``z_1..z_N`` in the space of the
d objectives' returns (``N * d`` outputs, on the scale of the support box: output ``o`` is the return
``o * scale``), so memory and time per update grow linearly in d, where the categorical grid's
``prod_j n_j`` atoms grow exponentially. Following MD3QN (Zhang et al. 2021) the points are trained by
minimising a maximum mean discrepancy to the Bellman target's points ``r + gamma z'_n`` (the target
network's points at s' for the learner's own greedy action, no projection and no clipping); the default
kernel is the energy distance's, ``k(x, y) = -||x - y||``, under which multivariate distributional TD
with particles is analysed by Wiltzer, Farebrother, Gretton and Rowland (2024, "Foundations of
Multivariate Distributional Reinforcement Learning"). ESR scoring is unchanged in idea:
``E[u(G_acc + gamma^t Z)]`` is the mean of ``u`` over the translated points.

For the dashboard and every consumer of a categorical distribution, :func:`binned` puts the points on the
support's grid (each point on its nearest atom per axis; :func:`support_box` keeps that grid within the
support's 200,000 atoms at any number of objectives), so heatmaps, marginals and the 3-D view read a
particle agent as they read a categorical one.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

from ..core import Support
from ..core.support import MAX_ATOMS
from ..utilities import Utility, UtilityStack, evaluate_many

#: Bandwidths of the Gaussian kernel mixture, on the support box's scale (``particle_kernel="gaussian"``).
GAUSSIAN_BANDWIDTHS = (0.02, 0.1, 0.5, 2.0)

def support_box(base: dict) -> dict:
    """A particle agent's support from a task's default grid ``{"v_min", "v_max", "n_atoms"}``: the same box (the
    network's output scale and the display's axes) with at most ``MAX_ATOMS ** (1 / d)`` atoms per axis, so
    that a grid of many objectives, never allocated by the particles, is still a valid support."""
    d = len(base["n_atoms"])
    cap = max(2, int(math.floor(MAX_ATOMS ** (1.0 / d) + 1e-9)))
    return {**base, "n_atoms": [min(int(n), cap) for n in base["n_atoms"]]}


def points(raw: torch.Tensor, n_particles: int, scale: torch.Tensor) -> torch.Tensor:
    """Network outputs ``[..., N * d]`` as future returns ``[..., N, d]`` (outputs times the support's scale)."""
    d = scale.shape[0]
    return raw.reshape(*raw.shape[:-1], n_particles, d) * scale


def pairwise(x: torch.Tensor, y: torch.Tensor, kernel: str) -> torch.Tensor:
    """``k(x_i, y_j)`` averaged over all pairs: ``x [..., N, d], y [..., N', d] -> [...]``.

    The energy kernel ``-||x - y||`` is computed as ``-sqrt(||x - y||^2 + eps)``: finite gradients where two
    points coincide (every terminal target is N copies of its reward)."""
    # ||x||^2 + ||y||^2 - 2 x.y: one batched product, no [..., N, N', d] difference tensor (whose reduction over
    # an innermost axis of d = 2 or 3 entries ran ten times slower); clamped at 0 against rounding
    lead = x.shape[:-2]
    xf, yf = x.reshape(-1, *x.shape[-2:]), y.reshape(-1, *y.shape[-2:])
    sq = torch.baddbmm((xf * xf).sum(-1, keepdim=True) + (yf * yf).sum(-1)[:, None, :], xf, yf.transpose(1, 2),
                       alpha=-2.0).clamp_min(0.0).reshape(*lead, x.shape[-2], y.shape[-2])
    if kernel == "energy":
        k = -torch.sqrt(sq + 1e-8)
    elif kernel == "gaussian":
        k = sum(torch.exp(-sq / (2.0 * h * h)) for h in GAUSSIAN_BANDWIDTHS)
    else:
        raise ValueError(f"particle_kernel: must be 'energy' or 'gaussian', got {kernel!r}")
    return k.mean((-1, -2))


def mmd_loss(pred: torch.Tensor, target: torch.Tensor, kernel: str = "energy") -> torch.Tensor:
    """The squared MMD between the predicted points and the (fixed) target points, per row: ``[...]``.

    ``pred [..., N, d]`` (requires grad), ``target [..., N', d]``, both in the support's scale (so that one
    kernel bandwidth fits every objective): ``E k(x, x') - 2 E k(x, y) + E k(y, y')``. With the energy
    kernel this is the energy distance between the two point sets (>= 0, 0 when they are equal)."""
    with torch.no_grad():
        self_target = pairwise(target, target, kernel)
    return pairwise(pred, pred, kernel) - 2.0 * pairwise(pred, target, kernel) + self_target


def energy_distance(x: np.ndarray, wx: np.ndarray | None, y: np.ndarray, wy: np.ndarray | None) -> float:
    """The energy distance ``2 E||X - Y|| - E||X - X'|| - E||Y - Y'||`` between two weighted point sets
    (``x [n, d]`` with weights ``wx [n]`` summing to 1, None: equal): a metric between distributions, 0
    exactly when they are equal."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    wx = np.full(len(x), 1.0 / len(x)) if wx is None else np.asarray(wx, dtype=np.float64)
    wy = np.full(len(y), 1.0 / len(y)) if wy is None else np.asarray(wy, dtype=np.float64)

    def mean_dist(a, wa, b, wb):
        dist = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))
        return float(wa @ dist @ wb)

    return max(0.0, 2.0 * mean_dist(x, wx, y, wy) - mean_dist(x, wx, x, wx) - mean_dist(y, wy, y, wy))


def translated(z: torch.Tensor, accrued: torch.Tensor, t: torch.Tensor, gamma: torch.Tensor) -> torch.Tensor:
    """Episode returns ``G_acc + gamma^t z``: ``z [M, B, A, N, d]``, ``accrued [B, d]``, ``t [B]`` -> same shape."""
    scale = gamma[None, :] ** t.to(gamma.dtype)[:, None]          # [B, d]
    return accrued[None, :, None, None, :] + scale[None, :, None, None, :] * z


def scores(z: torch.Tensor, accrued: torch.Tensor, t: torch.Tensor, gamma: torch.Tensor,
           utilities: Sequence[Utility] | UtilityStack | None = None, conditioning=None, theta=None,
           across: bool = False) -> torch.Tensor:
    """Expected utilities of particle distributions.

    ``z [M, B, A, N, d]`` future returns. With ``utilities`` (M of them, or one for every row when ``z`` has
    one learner): learner m's points scored by ``utilities[m]``, ``[M, B, A]``; with ``across``, every
    learner's points scored by every utility, ``[M_u, B, M, A]``. With ``conditioning`` and ``theta [B, dim]``,
    each row's own ``u_theta`` (``z`` of one learner): ``[1, B, A]``.
    """
    M, B, A, N, d = z.shape
    ret = translated(z, accrued, t, gamma)                        # [M, B, A, N, d]
    flat = ret.permute(1, 0, 2, 3, 4).reshape(B, M * A * N, d)    # [B, M A N, d]
    if conditioning is not None and theta is not None:
        u = conditioning.evaluate(flat, theta)                    # [B, M A N]
        return u.view(B, M, A, N).mean(-1).permute(1, 0, 2)
    u = evaluate_many(utilities, flat)                            # [M_u, B, M A N]
    u = u.view(u.shape[0], B, M, A, N).mean(-1)                   # [M_u, B, M, A]
    if across:
        return u
    if u.shape[0] == M:
        return torch.diagonal(u, dim1=0, dim2=2).permute(2, 0, 1)  # [M, B, A]: learner m under utility m
    if M == 1:
        return u[:, :, 0]                                          # [M_u, B, A]: one learner, several utilities
    raise ValueError(f"utilities: {u.shape[0]} utilities for {M} learners' particles")


def binned(z: np.ndarray, support: Support) -> np.ndarray:
    """Points ``z [..., N, d]`` as probabilities on the support's grid ``[..., K]`` (each point on its nearest
    atom per axis, clipped to the grid): a particle agent's distributions in the categorical shape every
    heatmap reads (for many objectives a coarse grid, :func:`support_box`'s; bin pairs of objectives on a
    sub-support for a finer view)."""
    if z.shape[-1] != support.n_objectives:
        raise ValueError(f"z: points of {z.shape[-1]} objectives on a support of {support.n_objectives}")
    z = np.asarray(z, dtype=np.float64)
    idx = np.zeros(z.shape[:-1], dtype=np.int64)
    for j, n in enumerate(support.n_atoms):
        axis = support.axis(j)
        # nearest atom: searchsorted between midpoints (axes may be non-uniform)
        mids = (axis[1:] + axis[:-1]) / 2.0
        k = np.searchsorted(mids, z[..., j])
        idx = idx * n + np.clip(k, 0, n - 1)
    K = support.n_total
    lead = idx.shape[:-1]
    N = idx.shape[-1]
    out = np.zeros((math.prod(lead), K))
    rows = np.repeat(np.arange(out.shape[0]), N)
    np.add.at(out, (rows, idx.reshape(-1)), 1.0 / N)
    return out.reshape(*lead, K)


__all__ = ["GAUSSIAN_BANDWIDTHS", "binned", "energy_distance", "mmd_loss", "pairwise",
           "points", "scores", "support_box", "translated"]
