"""Return-distribution networks for M learners computed as one batched network.

Every layer holds stacked parameters ``[M, n_in, n_out]`` and runs as one
``baddbmm`` for all learners, so M learners cost one forward and one backward pass
(Distributed MO-CDQN) and M = 1 is plain single-policy MO-CDQN. Adam is
element-wise, so one optimiser over the stacked tensors keeps independent state per
learner.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn


class StackedLinear(nn.Module):
    """M independent affine maps ``[M, B, n_in] -> [M, B, n_out]``."""

    def __init__(self, n_learners: int, n_in: int, n_out: int, generator: torch.Generator | None = None):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(n_learners, n_in, n_out))
        self.bias = nn.Parameter(torch.empty(n_learners, 1, n_out))
        # nn.Linear's default initialisation, per learner: U(-1/sqrt(n_in), 1/sqrt(n_in))
        bound = 1.0 / math.sqrt(n_in)
        with torch.no_grad():
            self.weight.uniform_(-bound, bound, generator=generator)
            self.bias.uniform_(-bound, bound, generator=generator)

    def forward(self, x: torch.Tensor, learner: int | None = None) -> torch.Tensor:
        if learner is None:
            return torch.baddbmm(self.bias, x, self.weight)
        return torch.addmm(self.bias[learner], x, self.weight[learner])


class DistributionNetwork(nn.Module):
    """Features -> per learner, per action, logits over the K joint atoms.

    ``forward(x [B, n_in]) -> [M, B, A, K]``; ``forward(x, learner=i) -> [B, A, K]``.
    """

    def __init__(self, n_learners: int, n_in: int, n_actions: int, n_atoms: int, hidden: Sequence[int],
                 generator: torch.Generator | None = None):
        super().__init__()
        self.n_learners, self.n_in, self.n_actions, self.n_atoms = n_learners, n_in, n_actions, n_atoms
        self.hidden = tuple(hidden)
        widths = [n_in, *hidden, n_actions * n_atoms]
        self.layers = nn.ModuleList(
            StackedLinear(n_learners, a, b, generator) for a, b in zip(widths[:-1], widths[1:])
        )

    def forward(self, x: torch.Tensor, learner: int | None = None) -> torch.Tensor:
        B = x.shape[0]
        h = x if learner is not None else x.unsqueeze(0).expand(self.n_learners, B, self.n_in)
        for i, layer in enumerate(self.layers):
            h = layer(h, learner)
            if i < len(self.layers) - 1:
                h = torch.relu(h)
        return h.reshape(*h.shape[:-1], self.n_actions, self.n_atoms)

    def forward_actions(self, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Logits of one given action per sample: ``x [B, n_in], actions [B] -> [M, B, K]``.

        Equal to ``forward(x)`` gathered at ``actions``, but the output layer is computed
        only for the taken actions (samples grouped by action, one batched product per
        action, see :class:`_TakenActionLayer`), so the training step's forward and backward
        pass through the widest layer cost 1/A of the full one.
        """
        B = x.shape[0]
        h = x.unsqueeze(0).expand(self.n_learners, B, self.n_in)
        for layer in self.layers[:-1]:
            h = torch.relu(layer(h))
        order = torch.argsort(actions, stable=True)
        counts = torch.bincount(actions, minlength=self.n_actions).tolist()
        last = self.layers[-1]
        out = _TakenActionLayer.apply(h[:, order], last.weight, last.bias, counts, self.n_atoms)
        return out[:, torch.argsort(order)]

    def select(self, learners: list[int]) -> DistributionNetwork:
        """A new network holding copies of some learners' parameters (e.g. to export one learner)."""
        out = DistributionNetwork(len(learners), self.n_in, self.n_actions, self.n_atoms, self.hidden)
        with torch.no_grad():
            for mine, theirs in zip(out.layers, self.layers):
                mine.weight.copy_(theirs.weight[learners])
                mine.bias.copy_(theirs.bias[learners])
        return out


class _TakenActionLayer(torch.autograd.Function):
    """``h [M, B, n_h]`` (rows grouped by action, ``counts[a]`` rows of action a) through the
    output layer's columns of each row's own action: ``[M, B, K]``.

    Autograd through per-action slices of the weight would allocate and zero a full-size
    gradient per slice; this backward writes each action's block into one gradient.
    """

    @staticmethod
    def forward(ctx, h, weight, bias, counts, n_atoms):
        K = n_atoms
        out = h.new_empty(h.shape[0], h.shape[1], K)
        start = 0
        for a, n in enumerate(counts):
            if n:
                cols = slice(a * K, (a + 1) * K)
                # written in place (a strided slice is a valid BLAS output: no temporary and copy)
                torch.baddbmm(bias[:, :, cols], h[:, start:start + n], weight[:, :, cols], out=out[:, start:start + n])
                start += n
        ctx.save_for_backward(h, weight)
        ctx.counts, ctx.K = counts, K
        return out

    @staticmethod
    def backward(ctx, grad_out):
        h, weight = ctx.saved_tensors
        K = ctx.K
        grad_h = torch.empty_like(h)
        grad_w = torch.empty_like(weight)
        grad_b = torch.empty(weight.shape[0], 1, weight.shape[2], dtype=weight.dtype)
        start = 0
        for a, n in enumerate(ctx.counts):
            if not n:
                # an action absent from the batch: its block gets no gradient (zeroed here only)
                cols = slice(a * K, (a + 1) * K)
                grad_w[:, :, cols] = 0.0
                grad_b[:, :, cols] = 0.0
            else:
                cols = slice(a * K, (a + 1) * K)
                rows = slice(start, start + n)
                g = grad_out[:, rows]
                torch.bmm(g, weight[:, :, cols].transpose(1, 2), out=grad_h[:, rows])
                torch.bmm(h[:, rows].transpose(1, 2), g, out=grad_w[:, :, cols])
                torch.sum(g, 1, keepdim=True, out=grad_b[:, :, cols])
                start += n
        return grad_h, grad_w, grad_b, None, None
