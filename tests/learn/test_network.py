"""The return-distribution network: M learners as one batched network, each learner its own."""
from __future__ import annotations

import pytest
import torch

from mocdqn.learn.network import DistributionNetwork, StackedLinear


def test_stacked_linear_is_m_independent_affine_maps():
    gen = torch.Generator().manual_seed(0)
    layer = StackedLinear(3, 5, 4, generator=gen)
    x = torch.randn(3, 8, 5, generator=gen)
    out = layer(x)
    for m in range(3):
        torch.testing.assert_close(out[m], x[m] @ layer.weight[m] + layer.bias[m])
        torch.testing.assert_close(layer(x[m], learner=m), out[m])
    # nn.Linear's initialisation bound, per learner
    assert float(layer.weight.detach().abs().max()) <= 1 / 5 ** 0.5


def test_shapes_and_one_learner_equals_its_slice_of_all():
    gen = torch.Generator().manual_seed(1)
    net = DistributionNetwork(4, 10, 3, 25, (16, 8), generator=gen)
    x = torch.randn(6, 10, generator=gen)
    all_ = net(x)
    assert all_.shape == (4, 6, 3, 25)
    for m in range(4):
        torch.testing.assert_close(net(x, learner=m), all_[m])


def test_learners_share_nothing():
    """A gradient step on one learner's loss moves only that learner's parameters."""
    gen = torch.Generator().manual_seed(2)
    net = DistributionNetwork(3, 6, 2, 9, (8,), generator=gen)
    x = torch.randn(5, 6, generator=gen)
    net(x)[1].sum().backward()
    for p in net.parameters():
        assert torch.count_nonzero(p.grad[0]) == 0 and torch.count_nonzero(p.grad[2]) == 0
        assert torch.count_nonzero(p.grad[1]) > 0


def test_select_copies_some_learners():
    gen = torch.Generator().manual_seed(3)
    net = DistributionNetwork(5, 7, 2, 11, (12, 6), generator=gen)
    x = torch.randn(4, 7, generator=gen)
    part = net.select([4, 1])
    assert part.n_learners == 2
    torch.testing.assert_close(part(x), net(x)[[4, 1]])
    with torch.no_grad():
        next(part.parameters()).add_(1.0)       # a copy: the original is untouched
    torch.testing.assert_close(net.select([4, 1])(x), net(x)[[4, 1]])


def test_seeded_networks_are_identical():
    a = DistributionNetwork(2, 5, 3, 7, (9,), generator=torch.Generator().manual_seed(7))
    b = DistributionNetwork(2, 5, 3, 7, (9,), generator=torch.Generator().manual_seed(7))
    for p, q in zip(a.parameters(), b.parameters()):
        assert torch.equal(p, q)


@pytest.mark.parametrize("n_learners,n_actions,n_atoms", [(1, 2, 7), (3, 4, 50), (5, 4, 650)])
def test_taken_action_logits_and_gradients_equal_the_full_output_layer(n_learners, n_actions, n_atoms):
    """The training step computes the output layer for the taken actions only; its logits
    and every parameter's gradient must equal the full forward pass gathered at them."""
    gen = torch.Generator().manual_seed(0)
    net = DistributionNetwork(n_learners, 12, n_actions, n_atoms, (32, 16), generator=gen)
    x = torch.randn(64, 12, generator=gen)
    actions = torch.randint(0, n_actions, (64,), generator=gen)
    actions[actions == n_actions - 1] = 0        # one action absent from the batch
    target = torch.softmax(torch.randn(n_learners, 64, n_atoms, generator=gen), -1)
    full = net(x).gather(2, actions[None, :, None, None].expand(n_learners, 64, 1, n_atoms))[:, :, 0]
    taken = net.forward_actions(x, actions)
    # the same products over other matrix shapes: equal up to float rounding, which depends on
    # the CPU's kernels (an output column taken from the wrong action would be off by ~0.1)
    torch.testing.assert_close(taken, full, rtol=1e-5, atol=1e-7)
    grads = []
    for logits in (full, taken):
        loss = -(target * torch.log_softmax(logits, -1)).sum(-1).mean(-1).sum()
        grads.append(torch.autograd.grad(loss, list(net.parameters())))
    for g_full, g_taken in zip(*grads):
        torch.testing.assert_close(g_taken, g_full, rtol=1e-5, atol=1e-7)
    # the absent action's output columns get exactly zero gradient
    w_grad = grads[1][-2].view(n_learners, -1, n_actions, n_atoms)
    assert torch.count_nonzero(w_grad[:, :, n_actions - 1]) == 0
