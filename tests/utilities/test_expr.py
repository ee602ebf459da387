"""User expressions: hand-computed values, broadcasting, and hostile input rejected fast."""

from __future__ import annotations

import pytest
import torch

from mocdqn.utilities.expr import ExprError, compile_expr, free_names, parse_expr

R = torch.tensor([[2.0, 3.0], [4.0, 6.0], [-1.0, 0.5]], dtype=torch.float64)


def run(source: str, params: dict[str, float] | None = None, returns: torch.Tensor = R, d: int | None = 2):
    return compile_expr(source, d, params or {})(returns)


@pytest.mark.parametrize(
    "source, params, expected",
    [
        ("r0 * r1", {}, [6.0, 24.0, -0.5]),
        ("where(r1 >= 5, r0, 0)", {}, [0.0, 4.0, 0.0]),
        ("min(r0, 2*r1) - c", {"c": 1.0}, [1.0, 3.0, -2.0]),
        ("max(r0, r1, 3)", {}, [3.0, 6.0, 3.0]),
        ("abs(r0) + sqrt(r1 * 0 + 4) + log(exp(1))", {}, [5.0, 7.0, 4.0]),
        ("r0 ** 2 - r1 ** -1", {}, [4 - 1 / 3, 16 - 1 / 6, 1 - 2.0]),
        ("r0 / r1", {}, [2 / 3, 4 / 6, -2.0]),
        ("-r0 + +r1", {}, [1.0, 2.0, 1.5]),
        ("0 < r0 < 3", {}, [1.0, 0.0, 0.0]),  # chained comparison
        ("r0 <= r1 != 6", {}, [1.0, 0.0, 1.0]),
        ("r0 > 0 and r1 > 4", {}, [0.0, 1.0, 0.0]),
        ("r0 < 0 or r1 > 4", {}, [0.0, 1.0, 1.0]),
        ("not r0 > 3", {}, [1.0, 0.0, 1.0]),
        ("r0 if r1 > 2.5 else -10", {}, [2.0, 4.0, -10.0]),
        ("clip(r0, 0, 3)", {}, [2.0, 3.0, 0.0]),
        ("clip(r0, lo, hi)", {"lo": 1, "hi": 2.5}, [2.0, 2.5, 1.0]),
        ("(r0 > 1) * 10 + (r1 > 1)", {}, [11.0, 11.0, 0.0]),  # booleans are 0/1 in arithmetic
        ("True + False", {}, [1.0, 1.0, 1.0]),
        ("(r0 == r0) == True", {}, [1.0, 1.0, 1.0]),
        ("r0 == r0 == 2", {}, [1.0, 0.0, 0.0]),  # chains like Python: (r0 == r0) and (r0 == 2)
    ],
)
def test_hand_values(source, params, expected):
    out = run(source, params)
    assert out.dtype == torch.float64
    assert out.shape == (3,)
    torch.testing.assert_close(out, torch.tensor(expected, dtype=torch.float64))


@pytest.mark.parametrize("shape", [(2,), (5, 2), (3, 4, 2)])
@pytest.mark.parametrize("source", ["c", "2 > 1", "3.5", "min(c, 1)"])
def test_constants_broadcast_to_batch(shape, source):
    out = compile_expr(source, 2, {"c": 2.0})(torch.zeros(shape, dtype=torch.float32))
    assert out.shape == shape[:-1]
    assert out.dtype == torch.float32
    assert torch.all(out == out.reshape(-1)[0]) if out.numel() else True


def test_shapes_and_dtypes():
    f = compile_expr("r0 * r1", None, {})
    assert f(torch.ones(3, 4, 2)).shape == (3, 4)
    assert f(torch.tensor([2, 3])).dtype == torch.get_default_dtype()  # ints -> default float
    assert f(torch.tensor([2, 3])).item() == 6.0


def test_variables_checked_at_call_time_when_d_unknown():
    f = compile_expr("r2 + 1", None, {})
    assert f(torch.tensor([0.0, 0.0, 4.0])).item() == 5.0
    with pytest.raises(ExprError, match=r"variable 'r2' is out of range.*r0\.\.r1"):
        f(torch.zeros(2))


def test_d_mismatch_at_call_time():
    with pytest.raises(ExprError, match="n_objectives=2"):
        compile_expr("r0", 2, {})(torch.zeros(3))


def test_free_names_and_parse():
    assert free_names("min(r0, 2*r1) - c + k * c") == ("c", "k")
    assert free_names("r0 * r1") == ()
    assert parse_expr(" r3 + r0 ").variables == (0, 3)


def test_extra_params_are_fine_missing_ones_are_named():
    assert run("r0", {"unused": 3.0}).tolist() == [2.0, 4.0, -1.0]
    with pytest.raises(ExprError, match="'c'"):
        run("r0 - c")
    with pytest.raises(ExprError, match="parameter 'c' must be a finite number"):
        run("r0 - c", {"c": float("nan")})


HOSTILE = [
    ("__import__('os')", "function '__import__' is not allowed; allowed functions: abs, min, max, where, sqrt, log,"),
    ("__import__('os').system('ls')", "attribute access is not allowed"),
    ("r0.real", "attribute access is not allowed"),
    ("r0[0]", "subscripts"),
    ("(lambda: 1)()", "lambda expressions are not allowed"),
    ("[x for x in r0]", "comprehensions are not allowed"),
    ("(x for x in r0)", "generator expressions are not allowed"),
    ("9**9**9", "exponents must be literal numbers with |p| <= 16"),
    ("r0 ** r1", "exponents must be literal numbers with |p| <= 16"),
    ("r0 ** 17", "exponents must be literal numbers with |p| <= 16"),
    ("'a'", "strings are not allowed"),
    ("f'{r0}'", "f-strings are not allowed"),
    ("a := 1", "assignment expressions (':=') are not allowed"),
    ("(a := 1)", "assignment expressions (':=') are not allowed"),
    ("import os", "statements are not allowed"),
    ("x = 1", "statements are not allowed"),
    ("r0; r1", "only a single expression is allowed"),
    ("r0\nr1", "only a single expression is allowed"),
    ("r0+" * 30000 + "r0", "too long"),
    ("(" * 10000 + "r0" + ")" * 10000, "too long"),
    ("(" * 60 + "r0" + ")" * 60, "nests brackets too deeply"),
    ("-" * 1500 + "r0", "nests too deeply"),
    ("+".join(["r0"] * 101), "nests too deeply"),
    ("min(" + ",".join(["r0"] * 501) + ")", "too large: more than 500 nodes"),
    ("r5", "variable 'r5' is out of range"),
    ("sin(r0)", "function 'sin' is not allowed"),
    ("clip(r0, lo=0, hi=1)", "keyword arguments are not allowed"),
    ("min(*r0)", "starred"),
    ("min(r0)", "2 or more arguments"),
    ("clip(r0, 1)", "takes 3 argument"),
    ("abs", "must be called"),
    ("r0 // 2", "operator '//' is not allowed"),
    ("r0 & r1", "use 'and'/'or'"),
    ("r0 in r1", "comparison 'in' is not allowed"),
    ("1e999 * r0", "numbers must be finite"),
    ("1e13", "numbers must be finite"),
    ("1j", "constant"),
    ("None", "constant"),
    ("(r0, r1)", "tuples are not allowed"),
    ("{r0: 1}", "dicts are not allowed"),
    ("", "empty"),
    ("r0 +", "invalid syntax"),
]


@pytest.mark.parametrize("source, fragment", HOSTILE, ids=[s[:30] for s, _ in HOSTILE])
def test_hostile_input_rejected_with_one_line(source, fragment):
    # how fast each is refused is measured in benchmarks/hostile_input.py
    with pytest.raises(ExprError) as info:
        compile_expr(source, 2, {})
    message = str(info.value)
    assert fragment in message
    assert "\n" not in message
    assert isinstance(info.value, ValueError)


def test_non_string_source():
    with pytest.raises(ExprError, match="must be a string"):
        compile_expr(42, 2, {})  # type: ignore[arg-type]
