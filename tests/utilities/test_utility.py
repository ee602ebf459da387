"""Utilities: worked examples, a plain-Python oracle per built-in, spec round trips, errors."""

from __future__ import annotations

import json
import math

import pytest
import torch

from mocdqn.utilities import (
    PARAMS_SCHEMA,
    UTILITY_NAMES,
    Utility,
    UtilityError,
    describe_utilities,
    schema,
    utility,
)

# --- oracles: one return vector (list of floats) -> float, written from the definitions ----


def _ggi_default(d: int) -> list[float]:
    raw = [2.0 ** (d - 1 - j) for j in range(d)]
    return [x / sum(raw) for x in raw]


def _dst(r: list[float], debt=20.0, deadline=19.0, fee=1.0, penalty=-100.0) -> float:
    treasure, time = r[0], -r[1]
    if treasure < debt:
        return penalty
    if time <= deadline:
        return treasure - debt
    return treasure - debt - ((time - deadline) ** 2 + fee)


ORACLES = {
    "product": lambda r: math.prod(r),
    "min": min,
    "max": max,
    "weighted": lambda r: sum(x / len(r) for x in r),
    "ggi": lambda r: sum(w * x for w, x in zip(_ggi_default(len(r)), sorted(r))),
    "ideal-distance": lambda r: -(sum((10.0 - x) / len(r) for x in r) ** 2),
    "nash": lambda r: sum(math.log(max(x, 1e-3)) for x in r),
    "dst-debt": _dst,
    "expr": lambda r: min(r[0], 2 * r[1]) - 1,
}
DEFAULT_SPECS = {name: name for name in UTILITY_NAMES}
DEFAULT_SPECS["expr"] = "expr:min(r0, 2*r1) - c; c=1"

# Non-default parameters for every built-in, for the round trips.
CUSTOM_SPECS = {
    "product": "product",
    "min": "min",
    "max": "max",
    "weighted": "weighted:w=1,2.5",
    "ggi": "ggi:w=0.7,0.3",
    "ideal-distance": "ideal-distance:w=0.5,0.5,ideal=8,6",
    "nash": "nash:floor=0.01",
    "dst-debt": "dst-debt:debt=20,deadline=17,fee=2,penalty=-50",
    "expr": "expr:where(r1 >= k, r0, 0) - c; c=1, k=2.5",
}


def test_every_name_has_an_oracle_and_a_spec():
    assert set(ORACLES) == set(UTILITY_NAMES) == set(CUSTOM_SPECS)
    assert UTILITY_NAMES == ("product", "min", "max", "weighted", "ggi", "ideal-distance", "nash", "dst-debt", "expr")


@pytest.mark.parametrize("name", UTILITY_NAMES)
@pytest.mark.parametrize("shape", [(2,), (5, 2), (3, 4, 2)])
def test_batched_shape_contract_matches_oracle(name, shape):
    g = torch.Generator().manual_seed(0)
    # Treasure-like first objective and negative time second, so dst-debt visits all branches.
    returns = torch.rand(shape, generator=g, dtype=torch.float64) * torch.tensor([30.0, -25.0], dtype=torch.float64)
    if name == "nash":
        returns = returns.abs()
    u = utility(DEFAULT_SPECS[name])
    out = u(returns)
    assert out.shape == shape[:-1]
    assert out.dtype == torch.float64
    flat_in = returns.reshape(-1, 2).tolist()
    expected = torch.tensor([ORACLES[name](r) for r in flat_in], dtype=torch.float64).reshape(shape[:-1])
    torch.testing.assert_close(out, expected)


@pytest.mark.parametrize(
    "spec, returns, expected",
    [
        ("product", [2.0, 3.0], 6.0),
        ("product", [2.0, 3.0, 4.0], 24.0),
        ("min", [2.0, -3.0, 4.0], -3.0),
        ("max", [2.0, -3.0, 4.0], 4.0),
        ("weighted", [2.0, 4.0], 3.0),  # default w = [1/2, 1/2]
        ("weighted:w=1,2,3", [1.0, 1.0, 1.0], 6.0),
        ("ggi", [5.0, 1.0], 2 / 3 * 1 + 1 / 3 * 5),  # default w = [2/3, 1/3] on the sorted returns
        ("ggi", [1.0, 5.0], 2 / 3 * 1 + 1 / 3 * 5),
        ("ggi:w=0.7,0.3", [9.0, 3.0], 0.7 * 3 + 0.3 * 9),
        ("ggi", [3.0, 1.0, 2.0], 4 / 7 * 1 + 2 / 7 * 2 + 1 / 7 * 3),
        # u5 = -(0.5 * (10 - 4) + 0.5 * (10 - 8))^2 = -16, not the weighted squared distance -20.
        ("ideal-distance", [4.0, 8.0], -16.0),
        ("ideal-distance", [12.0, 8.0], 0.0),  # gaps of opposite sign cancel, as in the paper
        ("ideal-distance:w=0.5,0.5,ideal=8,6", [4.0, 4.0], -9.0),
        ("nash", [math.e, 1.0], 1.0),
        ("nash", [0.0, 1.0], math.log(1e-3)),
        ("nash:floor=0.5", [-2.0, 1.0], math.log(0.5)),
    ],
)
def test_worked_examples(spec, returns, expected):
    out = utility(spec)(torch.tensor(returns, dtype=torch.float64))
    assert out.shape == ()
    assert out.item() == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    "spec, returns, expected",
    [
        ("dst-debt", (23.7, -19.0), 3.7),  # on time: keep treasure - debt
        ("dst-debt", (22.4, -17.0), 2.4),
        ("dst-debt:deadline=17", (23.7, -19.0), 3.7 - (2.0**2 + 1.0)),  # -1.3: late by 2, fee 1
        ("dst-debt", (19.6, -13.0), -100.0),  # treasure below the debt
        ("dst-debt:debt=20,deadline=17,fee=2,penalty=-50", (19.6, -13.0), -50.0),
        ("dst-debt:debt=20,deadline=17,fee=2,penalty=-50", (23.7, -19.0), 3.7 - (4.0 + 2.0)),
        ("dst-debt", (20.0, -19.0), 0.0),  # exactly the debt, exactly on time
    ],
)
def test_dst_debt_cases(spec, returns, expected):
    batch = torch.tensor([returns], dtype=torch.float64)
    assert utility(spec)(batch).item() == pytest.approx(expected, abs=1e-9)


def test_dst_debt_float32_time_tolerance():
    u = utility("dst-debt")
    # Discounted/float32 accumulations land just past 19 steps; they must still be on time.
    returns = torch.tensor([[23.7, -19.000001], [23.7, -19.00001], [20.0 - 1e-6, -19.0]], dtype=torch.float32)
    out = u(returns)
    assert out.dtype == torch.float32
    torch.testing.assert_close(out, torch.tensor([3.7, 3.7, 0.0]), atol=1e-5, rtol=0)
    # A real delay is still late.
    late = u(torch.tensor([23.7, -19.5], dtype=torch.float32)).item()
    assert late == pytest.approx(3.7 - (0.25 + 1.0), abs=1e-5)


def test_dtype_and_integer_input():
    u = utility("weighted")
    assert u(torch.ones(3, 2, dtype=torch.float32)).dtype == torch.float32
    out = u(torch.tensor([[2, 4]]))  # integers become the default float dtype
    assert out.dtype == torch.get_default_dtype()
    assert out.tolist() == [3.0]


def test_lazy_defaults_depend_on_d():
    u = utility("ggi")
    assert u.n_objectives is None and u.params == {"w": None}
    assert u(torch.tensor([1.0, 5.0])).item() == pytest.approx(7 / 3)
    assert u(torch.tensor([3.0, 1.0, 2.0])).item() == pytest.approx(11 / 7)
    bound = utility("ggi", n_objectives=2)
    assert bound.params["w"] == pytest.approx([2 / 3, 1 / 3])
    assert bound.n_objectives == 2


def test_length_mismatch_without_known_d_raises_at_call_time():
    u = utility("weighted:w=1,2,3")
    assert u(torch.ones(4, 3)).tolist() == [6.0] * 4
    with pytest.raises(UtilityError, match="parameter 'w' has 3 entries"):
        u(torch.ones(4, 2))


def test_bound_utility_rejects_other_d_at_call_time():
    with pytest.raises(UtilityError, match="n_objectives=2"):
        utility("product", n_objectives=2)(torch.ones(3))
    with pytest.raises(UtilityError, match="n_objectives=2"):
        utility("dst-debt")(torch.ones(3))


@pytest.mark.parametrize("name", UTILITY_NAMES)
@pytest.mark.parametrize("which", ["default", "custom"])
@pytest.mark.parametrize("n", [None, 2])
def test_round_trips(name, which, n):
    spec = (DEFAULT_SPECS if which == "default" else CUSTOM_SPECS)[name]
    u = utility(spec, n_objectives=n)
    assert utility(u.spec, n_objectives=n) == u
    assert utility(u.to_json(), n_objectives=n) == u
    as_json = json.dumps(u.to_json())
    assert utility(as_json, n_objectives=n) == u
    assert utility(json.loads(as_json)) == u
    assert hash(utility(u.spec, n_objectives=n)) == hash(u)
    assert utility(u) is u
    assert u.name == name
    assert repr(u).startswith("Utility(name=")
    # The round-tripped utility computes the same thing.
    returns = torch.tensor([[23.7, -19.0], [3.0, 4.0]], dtype=torch.float64)
    torch.testing.assert_close(utility(u.spec)(returns), u(returns))


def test_round_trip_of_awkward_floats():
    u = utility({"name": "weighted", "params": {"w": [1 / 3, 0.1, -0.0, 1e-7]}})
    assert u.spec.startswith("weighted:w=")
    assert utility(u.spec) == u
    assert utility(u.spec).params["w"] == [1 / 3, 0.1, 0.0, 1e-7]


def test_params_hold_defaults_as_floats_and_lists():
    assert utility("dst-debt").params == {"debt": 20.0, "deadline": 19.0, "fee": 1.0, "penalty": -100.0}
    assert utility("ideal-distance", 2).params == {"w": [0.5, 0.5], "ideal": [10.0, 10.0]}
    assert utility("nash").params == {"floor": 1e-3}
    assert utility("product").params == {}
    assert utility("expr:min(r0, 2*r1) - c; c=1").params == {"expr": "min(r0, 2*r1) - c", "c": 1.0}
    # params is a copy: mutating it does not change the utility
    u = utility("ggi:w=0.7,0.3")
    u.params["w"].append(1.0)
    assert u.params["w"] == [0.7, 0.3]


def test_dict_and_json_forms():
    expected = utility("expr:min(r0, 2*r1) - c; c=1")
    spec = {"name": "expr", "params": {"expr": "min(r0, 2*r1) - c", "c": 1}}
    assert utility(spec) == expected
    assert utility(json.dumps(spec)) == expected
    assert utility({"name": "product"}) == utility("product")
    assert utility({"name": "dst-debt", "params": {"debt": 20, "deadline": 17}}) == utility(
        "dst-debt:debt=20,deadline=17"
    )
    assert utility({"name": "ggi", "params": {"w": torch.tensor([0.5, 0.5])}}) == utility("ggi:w=0.5,0.5")


def test_compact_grammar():
    assert utility("ideal-distance:w=0.5,0.5,ideal=8,6").params == {"w": [0.5, 0.5], "ideal": [8.0, 6.0]}
    assert utility("weighted:w=1,2,3").params == {"w": [1.0, 2.0, 3.0]}
    assert utility("  DST_Debt : debt = 20 ,  deadline=17 ").params["deadline"] == 17.0
    assert utility("Dst-Debt:debt=20,deadline=17,fee=2,penalty=-50").params == {
        "debt": 20.0,
        "deadline": 17.0,
        "fee": 2.0,
        "penalty": -50.0,
    }
    assert utility("PRODUCT") == utility("product") == utility("product:")
    assert utility("expr:r0 * r1").params == {"expr": "r0 * r1"}
    assert utility("expr:min(r0, 2*r1) - c; c=1, k=2").params == {"expr": "min(r0, 2*r1) - c", "c": 1.0, "k": 2.0}
    assert utility("expr:  r0*k ;k=3").params == {"expr": "r0*k", "k": 3.0}


def test_expr_utility_evaluates():
    u = utility("expr:min(r0, 2*r1) - c; c=1", n_objectives=2)
    out = u(torch.tensor([[3.0, 1.0], [3.0, 4.0]]))
    assert out.tolist() == [1.0, 2.0]
    assert u.with_params(c=0.5)(torch.tensor([3.0, 4.0])).item() == 2.5


def test_with_params_returns_a_new_validated_utility():
    u = utility("dst-debt")
    v = u.with_params(deadline=17)
    assert v.params["deadline"] == 17.0 and u.params["deadline"] == 19.0
    assert v != u and v == utility("dst-debt:deadline=17")
    with pytest.raises(UtilityError, match="parameter 'fee' must be a finite number"):
        u.with_params(fee="x")
    with pytest.raises(UtilityError, match="unknown parameter 'dept'"):
        u.with_params(dept=1)
    w = utility("weighted", 2)
    with pytest.raises(UtilityError, match="parameter 'w' must have 2 entries"):
        w.with_params(w=[1, 2, 3])


def test_equality_and_hash():
    assert utility("ggi:w=0.5,0.5") == utility({"name": "ggi", "params": {"w": [0.5, 0.5]}})
    assert len({utility("min"), utility("MIN"), utility("max")}) == 2
    assert utility("min") != "min"


def test_rebinding_a_utility_to_n_objectives():
    u = utility("weighted")
    assert utility(u, 3).params["w"] == pytest.approx([1 / 3] * 3)
    with pytest.raises(UtilityError, match="parameter 'w' must have 3 entries"):
        utility(utility("weighted", 2), 3)


def test_schema_for_dashboards():
    assert tuple(PARAMS_SCHEMA) == UTILITY_NAMES
    for specs in PARAMS_SCHEMA.values():
        for p in specs:
            assert p.kind in ("scalar", "vector", "expr")
            assert p.description
            if p.range is not None:
                assert p.range[0] < p.range[1]
    assert [p.name for p in PARAMS_SCHEMA["dst-debt"]] == ["debt", "deadline", "fee", "penalty"]
    assert [p.name for p in PARAMS_SCHEMA["ideal-distance"]] == ["w", "ideal"]
    rows = schema("ggi", n_objectives=2)
    assert rows[0]["name"] == "w" and rows[0]["kind"] == "vector"
    assert rows[0]["default"] == pytest.approx([2 / 3, 1 / 3])
    expr_rows = utility("expr:r0 - c; c=2").schema()
    assert [(r["name"], r["kind"]) for r in expr_rows] == [("expr", "expr"), ("c", "scalar")]
    assert expr_rows[1]["value"] == 2.0
    for name in UTILITY_NAMES:
        json.dumps(utility(CUSTOM_SPECS[name]).schema())  # JSON-ready


def test_describe_utilities_one_line_each():
    lines = describe_utilities().splitlines()
    assert len(lines) == len(UTILITY_NAMES)
    for name, line in zip(UTILITY_NAMES, lines):
        assert line.startswith(name + ":")
    dst = lines[UTILITY_NAMES.index("dst-debt")]
    assert "debt=20" in dst and "deadline=19" in dst and "fee=1" in dst and "penalty=-100" in dst


@pytest.mark.parametrize(
    "spec, n, fragment",
    [
        ("foo", None, "unknown name 'foo'; allowed: " + ", ".join(UTILITY_NAMES)),
        ({"name": "foo"}, None, "unknown name 'foo'"),
        ("dst-debt:dept=20", None, "utility 'dst-debt': unknown parameter 'dept'; allowed: debt, deadline, fee, "),
        ({"name": "product", "params": {"w": [1]}}, None, "utility 'product': unknown parameter 'w'"),
        ("dst-debt:debt=abc", None, "utility 'dst-debt': parameter 'debt' must be a finite number, got 'abc'"),
        ("dst-debt:debt=inf", None, "parameter 'debt' must be a finite number"),
        ({"name": "nash", "params": {"floor": True}}, None, "parameter 'floor' must be a finite number"),
        ("nash:floor=0", None, "parameter 'floor' must be > 0"),
        ("ggi:w=0.2,0.3,0.5", 2, "utility 'ggi': parameter 'w' must have 2 entries (one per objective), got 3"),
        ("ideal-distance:ideal=1,2,3", 2, "parameter 'ideal' must have 2 entries"),
        ("ideal-distance:w=0.5,0.5,ideal=1,2,3", None, "'w' has 2, 'ideal' has 3"),
        ("weighted:w=", None, "parameter 'w' must be a finite number, got ''"),
        ("dst-debt", 3, "utility 'dst-debt': requires exactly 2 objectives, got n_objectives=3"),
        ("expr:min(r0, 2*r1) - c", None, "utility 'expr': parameter 'c' is used in the expression but has no value"),
        ("expr:r0 + c; k=1", None, "parameter 'c' is used"),
        ("expr:r2", 2, "utility 'expr': parameter 'expr': variable 'r2' is out of range"),
        ("expr:__import__('os')", None, "utility 'expr': parameter 'expr': function '__import__' is not allowed"),
        ({"name": "expr"}, None, "utility 'expr': parameter 'expr' is required"),
        ("expr:r0; 1", None, "expected 'name=value' after ';'"),
        ("expr:r0 * r1; r1=2", None, "parameter name 'r1' is not allowed"),
        ("expr:r0 * c; c=x", None, "parameter 'c' must be a finite number, got 'x'"),
        ("ggi:0.5,0.5", None, "value '0.5' has no parameter name"),
        ("dst-debt:debt=1,2", None, "parameter 'debt' takes one number"),
        ("dst-debt:debt=1,debt=2", None, "parameter 'debt' is given twice"),
        ("product", 0, "n_objectives must be a positive integer"),
        ("", None, "empty spec"),
        ("{not json", None, "not valid JSON"),
        ({"name": "min", "parms": {}}, None, "unknown key 'parms'"),
        (42, None, "spec must be a Utility, a dict, a JSON string or a compact string"),
    ],
)
def test_error_messages_name_the_culprit(spec, n, fragment):
    with pytest.raises(UtilityError) as info:
        utility(spec, n_objectives=n)
    message = str(info.value)
    assert fragment in message
    assert "\n" not in message
    assert isinstance(info.value, ValueError)


def test_call_time_errors():
    with pytest.raises(UtilityError, match="0-d"):
        utility("min")(torch.tensor(1.0))
    with pytest.raises(UtilityError, match="variable 'r2' is out of range"):
        utility("expr:r2")(torch.ones(2))
    assert isinstance(utility("min"), Utility)


# ---- families ------------------------------------------------------------------------------------

from mocdqn.utilities import expand_family  # noqa: E402


def test_family_range_expands_into_one_utility_per_value():
    us = expand_family("dst-debt:debt=20,deadline=15..19")
    assert [u.params["deadline"] for u in us] == [15, 16, 17, 18, 19]
    assert all(u.params["debt"] == 20 for u in us)


def test_family_steps_alternatives_and_products():
    us = expand_family("dst-debt:debt=10..30/10,deadline=17|19")
    assert [(u.params["debt"], u.params["deadline"]) for u in us] == [
        (10, 17), (10, 19), (20, 17), (20, 19), (30, 17), (30, 19)]
    assert [u.params["w"] for u in expand_family("ggi:w=0.7,0.3|0.5,0.5")] == [[0.7, 0.3], [0.5, 0.5]]
    assert [u.params["c"] for u in expand_family("expr:r0 - c * r1; c=0..1/0.5")] == [0, 0.5, 1]
    assert expand_family("product") == [utility("product")]


@pytest.mark.parametrize("spec, needle", [
    ("dst-debt:deadline=19..15", "deadline"),
    ("dst-debt:deadline=0..1000", "at most"),
    ("dst-debt:deadline=15|15", "repeats"),
    ("nope:x=1", "unknown name"),
])
def test_family_errors_name_the_parameter(spec, needle):
    with pytest.raises(UtilityError, match=needle):
        expand_family(spec)


from mocdqn.utilities import evaluate_many  # noqa: E402


def test_evaluate_many_equals_one_by_one_for_every_family():
    torch.manual_seed(0)
    returns = torch.rand(3, 7, 2, dtype=torch.float64) * 30 - torch.tensor([0.0, 25.0], dtype=torch.float64)
    us = (expand_family("dst-debt:debt=20,deadline=15..19") + expand_family("ggi:w=0.7,0.3|0.5,0.5")
          + [utility("product"), utility("max"), utility("nash:floor=0.5"), utility("weighted"),
             utility("ideal-distance:ideal=5,5"), utility("expr:r0 - c * r1; c=2"), utility("min")])
    stacked = evaluate_many(us, returns)
    assert stacked.shape == (len(us), 3, 7)
    for m, u in enumerate(us):
        torch.testing.assert_close(stacked[m], u(returns))


# --- thresholds and the support ---------------------------------------------------------


def _side_kept_under_clipping(spec: str, v_min, v_max) -> bool:
    """Whether clipping every return of a fine grid onto [v_min, v_max] leaves dst-debt's verdict
    (paid / on time) unchanged: the property `Threshold.faithful` claims, checked by brute force."""
    u = utility(spec)
    treasure = torch.linspace(v_min[0] - 30.0, v_max[0] + 30.0, 1201, dtype=torch.float64)
    time = torch.linspace(v_min[1] - 30.0, v_max[1] + 30.0, 1201, dtype=torch.float64)
    grid = torch.cartesian_prod(treasure, time)
    clipped = torch.maximum(torch.minimum(grid, grid.new_tensor(v_max)), grid.new_tensor(v_min))
    # the verdict: penalty (not paid), kept (on time) or late, as a class per return
    def verdict(r):
        v = u(r)
        kept = r[:, 0] - u.params["debt"]
        return torch.where(v == u.params["penalty"], 0, torch.where(torch.isclose(v, kept), 1, 2))
    return bool(torch.equal(verdict(grid), verdict(clipped)))


@pytest.mark.parametrize("debt, deadline", [(20, 19), (23.7, 0), (19.95, 24.5), (21, 12)])
def test_thresholds_inside_the_faithful_span_survive_clipping(debt, deadline):
    v_min, v_max = [19.9, -25.0], [23.7, 0.0]
    spec = f"dst-debt:debt={debt},deadline={deadline},penalty=-1000"
    assert utility(spec).support_caveats(v_min, v_max) == []
    assert _side_kept_under_clipping(spec, v_min, v_max)


@pytest.mark.parametrize("debt, deadline, flagged", [(19.9, 19, "debt"), (5, 19, "debt"), (24, 19, "debt"),
                                                     (20, 25, "deadline"), (20, 40, "deadline"), (20, -1, "deadline")])
def test_thresholds_outside_it_are_flagged_and_do_change_a_verdict(debt, deadline, flagged):
    v_min, v_max = [19.9, -25.0], [23.7, 0.0]
    spec = f"dst-debt:debt={debt},deadline={deadline},penalty=-1000"
    caveats = utility(spec).support_caveats(v_min, v_max, ["treasure", "time"])
    assert len(caveats) == 1 and caveats[0].startswith(f"{flagged}=")
    assert ("treasure" if flagged == "debt" else "steps taken") in caveats[0]
    assert not _side_kept_under_clipping(spec, v_min, v_max)


def test_threshold_schema_and_utilities_without_thresholds():
    rows = {r["name"]: r for r in utility("dst-debt").schema()}
    assert rows["debt"]["threshold"] == {"objective": 0, "sign": 1.0, "passes": "at-least", "label": ""}
    assert rows["deadline"]["threshold"]["passes"] == "at-most" and rows["fee"]["threshold"] is None
    assert utility("product", n_objectives=2).support_caveats([0.0, 0.0], [1.0, 1.0]) == []
    assert utility("expr:r0 - c; c=100", n_objectives=2).support_caveats([0.0, 0.0], [1.0, 1.0]) == []


def test_thresholds_name_each_threshold_parameter_and_met_agrees_with_the_utility():
    """dst-debt's debt and deadline are its thresholds; `met` passes exactly the returns the utility
    scores as paid / on time (its penalty and late fee say which), float32 returns included."""
    import numpy as np

    u = utility("dst-debt:debt=22.4,deadline=17", n_objectives=2)
    (debt, dv, dth), (deadline, tv, tth) = u.thresholds()
    assert (debt, dv, dth.passes) == ("debt", 22.4, "at-least") and (deadline, tv, tth.passes) == ("deadline", 17.0, "at-most")
    treasure = np.float32(22.4).astype(np.float64)       # 22.399999618530273: still pays a debt of 22.4
    returns = np.array([[treasure, -17.0], [treasure, -18.0], [22.3, -10.0], [23.7, -17.0000001]])
    values = u(torch.as_tensor(returns)).numpy()
    paid, on_time = dth.met(dv, returns), tth.met(tv, returns)
    assert paid.tolist() == [True, True, False, True] and on_time.tolist() == [True, False, True, True]
    assert ((values == -100.0) == ~paid).all()
    kept = returns[:, 0] - 22.4
    assert np.allclose(values[paid & on_time], kept[paid & on_time])
    assert utility("product", n_objectives=2).thresholds() == []
