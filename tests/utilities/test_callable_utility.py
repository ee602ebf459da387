"""A Python function as a utility: checked at construction, equal to the built-in it reimplements (values,
exact optimum, a trained agent bit for bit), and saved by name only: loading needs the function again."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.utilities import UtilityError
from mocdqn.utilities.utility import PROBE_SHAPES, PythonUtility


def product(r: torch.Tensor) -> torch.Tensor:
    return r.prod(-1)


def numpy_product(r: torch.Tensor) -> np.ndarray:
    return np.prod(r.numpy(), axis=-1).astype(np.float64)     # float64 even for float32 returns: cast back


def late_threshold(r: torch.Tensor) -> torch.Tensor:
    """-inf below a threshold on r0, as an undefined expected utility: allowed, like the built-ins'."""
    return torch.where(r[..., 0] >= 1.0, r[..., 1], torch.full_like(r[..., 1], float("-inf")))


FIRST_BATCH: list[int] = []


def batch_dependent(r: torch.Tensor) -> torch.Tensor:
    return r.sum(-1) - r.sum(-1).mean()


def counting(r: torch.Tensor) -> torch.Tensor:
    FIRST_BATCH.append(1)
    return r.sum(-1) + len(FIRST_BATCH)


def in_place(r: torch.Tensor) -> torch.Tensor:
    return r.mul_(2.0).sum(-1)


def uses_view(r: torch.Tensor) -> torch.Tensor:
    return r.view(-1, r.shape[-1]).sum(-1).view(r.shape[:-1])    # fails on the non-contiguous probe


# ---- construction ------------------------------------------------------------------------------------------


def test_construction_name_spec_and_json():
    u = mocdqn.utility(product, n_objectives=2)
    assert isinstance(u, PythonUtility) and isinstance(u, mocdqn.Utility) and u.is_python
    assert not mocdqn.utility("product", n_objectives=2).is_python
    assert u.spec == u.name == f"python:{__name__}.product" and u.label == f"{__name__}.product"
    assert u.params == {} and u.n_objectives == 2 and u.schema() == [] and u.thresholds() == []
    assert u.to_json() == {"name": u.spec, "params": {}, "python": {"module": __name__, "qualname": "product"}}
    json.dumps(u.to_json())
    lam = mocdqn.utility(lambda r: r.sum(-1), n_objectives=3)
    assert lam.spec == f"python:{__name__}.test_construction_name_spec_and_json.<locals>.<lambda>"

    named = mocdqn.utility(product, n_objectives=2, name="my-product")
    assert named.spec == "python:my-product"
    assert mocdqn.utility(product, n_objectives=2, name="python:my-product") == named
    # equal by name and function object
    assert named == mocdqn.utility(product, n_objectives=2, name="my-product") and hash(named) == hash(
        mocdqn.utility(product, 2, name="my-product"))
    assert named != u and named != mocdqn.utility(numpy_product, 2, name="my-product")
    assert named != mocdqn.utility("product", n_objectives=2)
    assert mocdqn.utility(named) is named and mocdqn.utility(named, 2) is named
    assert mocdqn.utility(named, 3).n_objectives == 3                   # re-checked for another d
    assert mocdqn.utility(named, name="other").spec == "python:other"
    assert named.with_params() is named
    with pytest.raises(UtilityError, match=r"^utility: python:my-product is a Python function and has no parameters"):
        named.with_params(w=1)


def test_values_equal_the_builtin_and_keep_the_dtype():
    fn_u, np_u = mocdqn.utility(product, 2), mocdqn.utility(numpy_product, 2)
    builtin = mocdqn.utility("product", n_objectives=2)
    gen = torch.Generator().manual_seed(0)
    for dtype in (torch.float32, torch.float64):
        x = torch.randn(4, 7, 2, generator=gen, dtype=torch.float64).to(dtype)
        assert torch.equal(fn_u(x), builtin(x)) and fn_u(x).dtype == dtype
        assert np_u(x).dtype == dtype and torch.allclose(np_u(x), builtin(x))
        view = x.transpose(-1, -2).contiguous().transpose(-1, -2)     # as the agent passes its atoms
        assert torch.equal(fn_u(view), builtin(view))
    assert torch.equal(fn_u(torch.tensor([[2, 3]])), torch.tensor([6.0]))   # integer returns: float, as built-ins
    stack = mocdqn.utilities.UtilityStack([fn_u, builtin])
    x = torch.rand(3, 5, 2)
    assert torch.equal(stack(x)[0], stack(x)[1])


def test_non_finite_values_are_allowed():
    u = mocdqn.utility(late_threshold, n_objectives=2)
    out = u(torch.tensor([[0.5, 3.0], [2.0, 3.0]]))
    assert out[0] == float("-inf") and out[1] == 3.0
    log = mocdqn.utility(lambda r: torch.log(r).sum(-1), n_objectives=2)
    assert torch.isnan(log(torch.tensor([[-1.0, 2.0]]))).all()


@pytest.mark.parametrize("fn, needle", [
    (lambda r: r, r"must map returns \[\.\.\., d\] to one value per return, \[\.\.\.\].*got shape \[2\] for returns of shape \[2\]"),
    (lambda r: r.sum(), r"got shape \[\] for returns of shape \[5, 2\]"),
    (lambda r: r.sum(-1).tolist(), r"must return a torch.Tensor or a numpy array of floats, got (list|float)"),
    (lambda r: (r > 0).all(-1), r"must return floating values \(float32 or float64\), got dtype torch.bool"),
    (lambda r: np.zeros(r.shape[:-1], dtype=np.int64), r"must return floating values .*numpy dtype int64"),
    (lambda r: r.sum(-1).to(torch.complex64), r"must return floating values .*complex64"),
    (in_place, r"modified its input in place .* it must leave returns unchanged"),
    (counting, r"must be deterministic \(a function of the returns alone\), but two calls on the same"),
    (lambda r: r.sum(-1) + torch.rand(r.shape[:-1]), r"must be deterministic"),
    (batch_dependent, r"must score each return on its own, not depending on the rest of the batch"),
    (uses_view, r"raised RuntimeError on probe returns of dtype torch.float32, shape \[2, 3, 2\] .*non-contiguous"),
    (lambda r: 1 / 0, r"raised ZeroDivisionError on probe returns .*: division by zero$"),
])
def test_refusals_name_the_parameter_and_what_is_allowed(fn, needle):
    with pytest.raises(UtilityError, match=needle) as info:
        mocdqn.utility(fn, n_objectives=2)
    message = str(info.value)
    assert message.startswith("utility: python:") and "\n" not in message


def test_refusals_of_the_arguments():
    with pytest.raises(UtilityError, match=r"^utility: a Python function needs n_objectives.*n_objectives=2\)$"):
        mocdqn.utility(product)
    with pytest.raises(UtilityError, match=r"^utility: n_objectives must be a positive integer"):
        mocdqn.utility(product, n_objectives=0)
    for bad in ("", "my product", "a,b", "x" * 201, "python:"):
        with pytest.raises(UtilityError, match=r"^utility: name must be 1 to 200 characters of letters, digits"):
            mocdqn.utility(product, n_objectives=2, name=bad)
    with pytest.raises(UtilityError, match=r"^utility: name must be a string"):
        mocdqn.utility(product, n_objectives=2, name=3)
    with pytest.raises(UtilityError, match=r"^utility: name= names a Python function's utility"):
        mocdqn.utility("product", n_objectives=2, name="p")
    with pytest.raises(UtilityError, match=r"or a Python function"):
        mocdqn.utility(3, n_objectives=2)


def test_the_probe_covers_both_dtypes_and_three_batch_shapes():
    seen = []

    def record(r):
        seen.append((r.dtype, tuple(r.shape), r.is_contiguous()))
        return r.sum(-1)

    mocdqn.utility(record, n_objectives=3)
    assert PROBE_SHAPES == ((), (5,), (2, 3))
    assert {(dt, shape) for dt, shape, _ in seen} == {(dt, s + (3,)) for dt in (torch.float32, torch.float64)
                                                       for s in PROBE_SHAPES}
    assert any(not contiguous for *_, contiguous in seen)


def test_a_python_spec_needs_its_function():
    u = mocdqn.utility(product, n_objectives=2, name="my-product")
    for spec in (u.spec, u.to_json(), json.dumps(u.to_json()), "Python:my-product"):
        with pytest.raises(UtilityError, match=r"^utility: 'python:my-product' is a Python function; it is never "
                                               r"imported or run from its name, so pass the function again"):
            mocdqn.utility(spec, n_objectives=2)
        assert mocdqn.utility(spec, 2, functions={"my-product": product}) == u
    assert mocdqn.utility(u.to_json(), 2, functions={"python:my-product": u}) == u
    with pytest.raises(UtilityError, match=r"\(given: python:other\)$"):
        mocdqn.utility(u.spec, 2, functions={"other": product})
    with pytest.raises(UtilityError, match=r"^functions: 'p' must map to a Python function, got str"):
        mocdqn.utility(u.spec, 2, functions={"p": "product"})
    with pytest.raises(UtilityError, match=r"^functions: must map a Python utility's name to its function"):
        mocdqn.utility(u.spec, 2, functions=[product])


# ---- everywhere a utility is taken ----------------------------------------------------------------------------


def test_exact_optimum_equals_the_builtins():
    task = mocdqn.make_task("toy")
    builtin = mocdqn.exact_optimum(task, mocdqn.utility("product", n_objectives=2))
    for u in (mocdqn.utility(product, n_objectives=2), mocdqn.utility(numpy_product, 2)):
        got = mocdqn.exact_optimum(task, u)
        assert got.value == builtin.value and got.to_json()["trajectory"] == builtin.to_json()["trajectory"]
    assert mocdqn.exact_optimum(task, product).value == builtin.value   # the oracle also calls a bare function


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """The toy task, 300 steps, seed 0: under "product" and under the same product as a Python function
    (written to a run directory: logs and checkpoints)."""
    out = tmp_path_factory.mktemp("run")
    fn = mocdqn.utility(product, n_objectives=2, name="my-product")
    with_fn = mocdqn.train("toy", utility=fn, steps=300, seed=0, out=out)
    builtin = mocdqn.train("toy", utility="product", steps=300, seed=0)
    return with_fn, builtin, out


def _outputs(agent):
    task = agent.task
    s0 = task.initial_state()
    obs = np.stack([task.observation(s0)] * 3)
    return (agent.scores(obs, np.array([[0, 0], [1, 2], [3, 0.5]], dtype=np.float32), np.array([0, 1, 2])),
            agent.return_distribution(task.observation(s0)).probs)


def test_training_with_the_function_equals_training_with_the_builtin(trained):
    with_fn, builtin, _ = trained
    assert with_fn.utility.spec == "python:my-product" and builtin.utility.spec == "product"
    own, ref = with_fn.network.state_dict(), builtin.network.state_dict()
    assert own.keys() == ref.keys() and all(torch.equal(own[k], ref[k]) for k in own)
    (q1, p1), (q2, p2) = _outputs(with_fn), _outputs(builtin)
    assert torch.equal(q1, q2) and np.array_equal(p1, p2)
    s0 = with_fn.task.observation(with_fn.task.initial_state())
    assert with_fn.act(s0) == builtin.act(s0)


def test_the_name_is_in_the_logs_and_the_checkpoint(trained):
    _, _, out = trained
    assert "python:my-product" in (out / "eval.csv").read_text()
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["utilities"] == [{"name": "python:my-product", "params": {},
                                 "python": {"module": __name__, "qualname": "product"}}]


def test_evaluate_and_several_utilities_take_a_function(trained):
    _, builtin, _ = trained
    by_spec = mocdqn.evaluate(builtin, episodes=4)
    by_fn = mocdqn.evaluate(builtin, episodes=4, utility=product)
    assert by_fn.utility == f"python:{__name__}.product"
    assert (by_fn.optimum, by_fn.greedy.esr, by_fn.softmax.esr) == (by_spec.optimum, by_spec.greedy.esr, by_spec.softmax.esr)
    agent = mocdqn.train("toy", utilities=[product, "product"], steps=100, seed=0)
    assert [u.spec for u in agent.utilities] == [f"python:{__name__}.product", "product"]
    assert agent.resolve(product) == (0, agent.utilities[0], "learner")


def test_save_and_load_need_the_function_again(trained, tmp_path):
    with_fn, _, out = trained
    mocdqn.save(with_fn, tmp_path)
    for directory in (out, tmp_path):
        with pytest.raises(mocdqn.CheckpointError, match=r"config.json: utility: 'python:my-product' is a Python function; "
                                                         r"it is never imported or run from its name, so pass the "
                                                         r"function again, e\.g\. mocdqn\.load\(path, utilities="):
            mocdqn.load(directory)
        for key in ("python:my-product", "my-product"):
            loaded = mocdqn.load(directory, utilities={key: product})
            assert loaded.utility == with_fn.utility and loaded.utility.spec == "python:my-product"
            (q1, p1), (q2, p2) = _outputs(loaded), _outputs(with_fn)
            assert torch.equal(q1, q2) and np.array_equal(p1, p2)
    with pytest.raises(mocdqn.CheckpointError, match=r"utility: python:my-product must map returns"):
        mocdqn.load(tmp_path, utilities={"my-product": lambda r: r})   # the function given is checked again
    with pytest.raises(UtilityError, match=r"^utilities: must map a Python utility's name to its function"):
        mocdqn.load(tmp_path, utilities=[product])


def test_a_checkpoint_never_imports_the_module_it_names(trained, tmp_path):
    with_fn, _, _ = trained
    mocdqn.save(with_fn, tmp_path)
    path = tmp_path / "config.json"
    cfg = json.loads(path.read_text())
    cfg["utilities"][0]["python"] = {"module": "mocdqn_test_not_a_module", "qualname": "evil"}
    path.write_text(json.dumps(cfg))
    with pytest.raises(mocdqn.CheckpointError, match="never imported or run"):
        mocdqn.load(tmp_path)
    assert "mocdqn_test_not_a_module" not in sys.modules
    assert mocdqn.load(tmp_path, utilities={"my-product": product}).utility == with_fn.utility
