"""The categorical grid: atoms in C order, spacings, marginals, JSON, and refusals naming the parameter."""
from __future__ import annotations

import doctest

import numpy as np
import pytest

from mocdqn.core import support as support_module
from mocdqn.core.support import MAX_ATOMS, Support, SupportError


def test_support_atoms_are_c_order_last_objective_fastest():
    s = Support(v_min=[0, 0], v_max=[10, 10], n_atoms=[11, 11])
    assert s.atoms.shape == (121, 2)
    assert tuple(s.atoms[0]) == (0, 0) and tuple(s.atoms[1]) == (0, 1) and tuple(s.atoms[11]) == (1, 0)
    assert s.delta == (1.0, 1.0)
    assert Support.from_json(s.to_json()) == s


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(v_min=[0], v_max=[1], n_atoms=[1]), "n_atoms"),
        (dict(v_min=[1], v_max=[1], n_atoms=[5]), "v_min"),
        (dict(v_min=[2], v_max=[1], n_atoms=[5]), "v_min"),
        (dict(v_min=[0, 0], v_max=[1, 1, 1], n_atoms=[5, 5]), "v_max"),
        (dict(v_min=[0], v_max=[1], n_atoms=[2.5]), "n_atoms"),
        (dict(v_min=[0] * 6, v_max=[1] * 6, n_atoms=[100] * 6), "n_atoms"),
        (dict(v_min=[float("nan")], v_max=[1], n_atoms=[3]), "v_min"),
        (dict(v_min=[-1e308, 0], v_max=[1e308, 1], n_atoms=[3, 3]), "v_min"),    # the span overflows
        (dict(v_min=[0], v_max=[2e6], n_atoms=[3]), "v_max"),
        (dict(v_min=[0], v_max=[1], n_atoms=2.5), "n_atoms"),                     # a lone non-integer
    ],
)
def test_support_rejects_bad_parameters_naming_them(kwargs, field):
    with pytest.raises(SupportError, match=field):
        Support(**kwargs)


def test_marginal_keeps_requested_order():
    s = Support(v_min=[0, 0, 0], v_max=[1, 2, 3], n_atoms=[2, 3, 4])
    rng = np.random.default_rng(0)
    p = rng.dirichlet(np.ones(24))
    grid = p.reshape(2, 3, 4)
    np.testing.assert_allclose(s.marginal(p, [2, 0]), grid.sum(1).T)
    np.testing.assert_allclose(s.marginal(p[None], [1]), grid.sum((0, 2))[None])


def test_the_docstring_example_holds():
    assert doctest.testmod(support_module, raise_on_error=False).failed == 0


def test_axes_and_deltas_per_objective():
    s = Support(v_min=[19.9, -25.0], v_max=[23.7, 0.0], n_atoms=[39, 26])   # the DST family's grid
    assert s.n_objectives == 2 and s.n_total == 39 * 26 and s.shape == (39, 26)
    assert s.delta == pytest.approx((0.1, 1.0))
    assert s.axis(0)[[0, -1]].tolist() == pytest.approx([19.9, 23.7]) and s.axis(1).tolist() == list(range(-25, 1))
    np.testing.assert_array_equal(s.atoms[:, 0].reshape(39, 26)[:, 0], s.axis(0))    # the first objective slowest


def test_one_value_broadcasts_to_every_objective():
    assert Support(v_min=0, v_max=10, n_atoms=11, n_objectives=3) == Support([0, 0, 0], [10, 10, 10], [11, 11, 11])
    # the first vector given fixes d; a one-element one broadcasts, any other length is refused naming it
    assert Support(v_min=[0, 0], v_max=[10], n_atoms=[5, 5]).v_max == (10.0, 10.0)
    with pytest.raises(SupportError, match="v_max: needs 1 value, got 2"):
        Support(v_min=[0], v_max=[10, 20], n_atoms=[5])


def test_the_grid_is_bounded():
    with pytest.raises(SupportError, match=f"allowed at most {MAX_ATOMS}"):
        Support(v_min=[0] * 4, v_max=[1] * 4, n_atoms=[22] * 4)
    with pytest.raises(SupportError, match="missing field"):
        Support.from_json({"v_min": [0], "v_max": [1]})
