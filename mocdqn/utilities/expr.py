"""User-written utility expressions, parsed by an AST whitelist and compiled to torch ops.

A utility expression is one Python-syntax *expression* over the objectives of a
return vector, for example ``min(r0, 2*r1) - c`` or ``where(r1 >= 5, r0, 0)``.
It is never handed to ``eval``/``exec``/``compile``: the source is checked for
size, parsed with :func:`ast.parse`, every node is checked against a whitelist,
and the tree is turned into a closure that calls torch functions only.

Grammar (everything else is rejected with a one-line :class:`ExprError`):

* numbers: ``int``/``float`` literals, finite with ``|x| <= 1e12``; ``True``/``False``;
* variables ``r0 .. r{d-1}`` (objective ``j`` of the return vector);
* named parameters: any other identifier that is not a function name; each one
  used must be given a value in ``params``;
* arithmetic ``+ - * /`` and ``**`` with a literal exponent ``|p| <= 16``;
  unary ``-``, ``+``, ``not``;
* comparisons ``< <= > >= == !=`` (chains such as ``0 < r0 < 5`` allowed),
  ``and``/``or`` (element-wise), ``a if cond else b``;
* calls by position to ``abs(x)``, ``min(a, b, ...)``, ``max(a, b, ...)``,
  ``where(cond, a, b)``, ``sqrt(x)``, ``log(x)``, ``exp(x)``, ``clip(x, lo, hi)``.

Booleans take part in arithmetic as 0/1; any non-zero number is true in a
condition. The compiled function maps ``returns[..., d]`` to ``[...]``.

Size limits are checked on the raw string *before* parsing (length, bracket
depth) and on the tree right after (node count, depth), so hostile input is
rejected in bounded time and never reaches a recursive pass deep enough to
exhaust the Python stack.
"""

from __future__ import annotations

import ast
import math
import re
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import torch

__all__ = [
    "ALLOWED_FUNCTIONS",
    "MAX_AST_DEPTH",
    "MAX_BRACKET_DEPTH",
    "MAX_EXPONENT",
    "MAX_LITERAL",
    "MAX_NODES",
    "MAX_SOURCE_LENGTH",
    "ExprError",
    "ParsedExpr",
    "compile_expr",
    "compile_expr_batched",
    "free_names",
    "is_variable_name",
    "parse_expr",
]

MAX_SOURCE_LENGTH = 2000
MAX_BRACKET_DEPTH = 50
MAX_NODES = 500
# The validator, the compiler and the compiled closure each recurse once per
# tree level; 100 levels keeps all three far below Python's recursion limit.
MAX_AST_DEPTH = 100
MAX_EXPONENT = 16
MAX_LITERAL = 1e12

# name -> (number of positional arguments or None for "2 or more", signature for messages)
_FUNCTIONS: dict[str, tuple[int | None, str]] = {
    "abs": (1, "abs(x)"),
    "min": (None, "min(a, b, ...)"),
    "max": (None, "max(a, b, ...)"),
    "where": (3, "where(cond, a, b)"),
    "sqrt": (1, "sqrt(x)"),
    "log": (1, "log(x)"),
    "exp": (1, "exp(x)"),
    "clip": (3, "clip(x, lo, hi)"),
}
ALLOWED_FUNCTIONS: tuple[str, ...] = tuple(_FUNCTIONS)
_ALLOWED_FUNCTIONS_TEXT = ", ".join(ALLOWED_FUNCTIONS)

_VARIABLE = re.compile(r"r(\d+)")

_BINOPS: dict[type, str] = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_REJECTED_BINOPS: dict[type, str] = {
    ast.FloorDiv: "//",
    ast.Mod: "%",
    ast.MatMult: "@",
    ast.BitAnd: "&",
    ast.BitOr: "|",
    ast.BitXor: "^",
    ast.LShift: "<<",
    ast.RShift: ">>",
}
_COMPARISONS: dict[type, str] = {
    ast.Lt: "<",
    ast.LtE: "<=",
    ast.Gt: ">",
    ast.GtE: ">=",
    ast.Eq: "==",
    ast.NotEq: "!=",
}
_REJECTED_COMPARISONS: dict[type, str] = {ast.Is: "is", ast.IsNot: "is not", ast.In: "in", ast.NotIn: "not in"}

# Node types with a dedicated message: the user learns *what* is not allowed.
_REJECTED_NODES: dict[type, str] = {
    ast.Attribute: "attribute access is not allowed",
    ast.Subscript: "subscripts (indexing) are not allowed; use r0, r1, ... for objectives",
    ast.Slice: "slices are not allowed",
    ast.Lambda: "lambda expressions are not allowed",
    ast.ListComp: "comprehensions are not allowed",
    ast.SetComp: "comprehensions are not allowed",
    ast.DictComp: "comprehensions are not allowed",
    ast.GeneratorExp: "generator expressions are not allowed",
    ast.JoinedStr: "f-strings are not allowed",
    ast.FormattedValue: "f-strings are not allowed",
    ast.Starred: "starred arguments (*args) are not allowed",
    ast.NamedExpr: "assignment expressions (':=') are not allowed",
    ast.List: "lists are not allowed",
    ast.Tuple: "tuples are not allowed",
    ast.Set: "sets are not allowed",
    ast.Dict: "dicts are not allowed",
    ast.Await: "await is not allowed",
    ast.Yield: "yield is not allowed",
    ast.YieldFrom: "yield is not allowed",
}

# Operator and context singletons say nothing about size; count real expression nodes.
_UNCOUNTED = (ast.expr_context, ast.operator, ast.boolop, ast.unaryop, ast.cmpop)


class ExprError(ValueError):
    """A utility expression was rejected (syntax, whitelist, size or evaluation)."""


def is_variable_name(name: str) -> bool:
    """True for objective variables ``r0``, ``r1``, ...: names that cannot be parameters."""
    return _VARIABLE.fullmatch(name) is not None


@dataclass(frozen=True)
class ParsedExpr:
    """A syntactically valid, whitelisted expression.

    Attributes:
        source: the stripped source text.
        tree: the checked ``ast.Expression``.
        param_names: named parameters used, in order of first appearance.
        variables: objective indices used (``r3`` -> 3), sorted.
    """

    source: str
    tree: ast.Expression
    param_names: tuple[str, ...]
    variables: tuple[int, ...]


def _snippet(source: str, node: ast.AST) -> str:
    text = ast.get_source_segment(source, node) or type(node).__name__
    if len(text) > 40:
        text = text[:37] + "..."
    return repr(text)  # repr keeps the message on one line


def _check_raw_bounds(source: object) -> str:
    """Checks that need no parser; returns the stripped source."""
    if not isinstance(source, str):
        raise ExprError(f"expression must be a string, got {type(source).__name__}")
    if len(source) > MAX_SOURCE_LENGTH:
        raise ExprError(f"expression is too long: {len(source)} characters, at most {MAX_SOURCE_LENGTH} allowed")
    depth = max_depth = 0
    for ch in source:
        if ch in "([{":
            depth += 1
            if depth > max_depth:
                max_depth = depth
                if max_depth > MAX_BRACKET_DEPTH:
                    raise ExprError(f"expression nests brackets too deeply: more than {MAX_BRACKET_DEPTH} levels")
        elif ch in ")]}":
            depth -= 1
    stripped = source.strip()
    if not stripped:
        raise ExprError("expression is empty")
    return stripped


def _parse(source: str) -> ast.Expression:
    try:
        return ast.parse(source, mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError) as eval_error:
        # Parse again as a module only to explain *why* it is not one expression.
        try:
            module = ast.parse(source, mode="exec")
        except (SyntaxError, ValueError, RecursionError, MemoryError):
            module = None
        if module is not None and len(module.body) > 1:
            raise ExprError(
                f"only a single expression is allowed, got {len(module.body)} statements "
                "(';' and new lines separate statements)"
            ) from None
        if module is not None and module.body and not isinstance(module.body[0], ast.Expr):
            kind = type(module.body[0]).__name__.lower()
            raise ExprError(f"statements are not allowed (got {kind!r}); write a single expression") from None
        if ":=" in source:
            raise ExprError("assignment expressions (':=') are not allowed") from None
        if isinstance(eval_error, SyntaxError):
            where = f" at column {eval_error.offset}" if eval_error.offset else ""
            raise ExprError(f"invalid syntax{where}: {eval_error.msg}") from None
        raise ExprError(f"expression cannot be parsed: {type(eval_error).__name__}") from None


def _check_tree_bounds(tree: ast.Expression) -> None:
    # Iterative, so a pathological tree cannot overflow the stack here.
    count = 0
    stack: list[tuple[ast.AST, int]] = [(tree.body, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, _UNCOUNTED):
            continue
        count += 1
        if count > MAX_NODES:
            raise ExprError(f"expression is too large: more than {MAX_NODES} nodes")
        if depth > MAX_AST_DEPTH:
            raise ExprError(f"expression nests too deeply: more than {MAX_AST_DEPTH} levels of operations")
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))


class _Validator:
    """Pre-order whitelist check, so the outermost offending construct is reported."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.params: dict[str, None] = {}  # ordered set
        self.variables: set[int] = set()

    def fail(self, node: ast.AST, message: str) -> None:
        raise ExprError(f"{message} (at {_snippet(self.source, node)})")

    def visit(self, node: ast.AST) -> None:
        if type(node) in _REJECTED_NODES:
            self.fail(node, _REJECTED_NODES[type(node)])
        method = getattr(self, "visit_" + type(node).__name__, None)
        if method is None:
            self.fail(node, f"{type(node).__name__} is not allowed in a utility expression")
        method(node)

    def visit_Constant(self, node: ast.Constant) -> None:
        value = node.value
        if isinstance(value, bool):
            return
        if isinstance(value, (str, bytes)):
            self.fail(node, "strings are not allowed")
        if not isinstance(value, (int, float)):
            self.fail(node, f"constant {value!r} is not allowed; only int/float numbers and True/False")
        if not (abs(value) <= MAX_LITERAL):  # also catches inf/nan from literals like 1e999
            self.fail(node, f"numbers must be finite with |x| <= {MAX_LITERAL:g}")

    def visit_Name(self, node: ast.Name) -> None:
        match = _VARIABLE.fullmatch(node.id)
        if match:
            self.variables.add(int(match.group(1)))
        elif node.id in _FUNCTIONS:
            self.fail(node, f"function {node.id!r} must be called, e.g. {_FUNCTIONS[node.id][1]}")
        else:
            self.params.setdefault(node.id)

    def visit_BinOp(self, node: ast.BinOp) -> None:
        op = type(node.op)
        if op not in _BINOPS:
            symbol = _REJECTED_BINOPS.get(op, op.__name__)
            hint = "; use 'and'/'or' for logic" if op in (ast.BitAnd, ast.BitOr) else ""
            self.fail(node, f"operator {symbol!r} is not allowed; allowed: + - * / **{hint}")
        if op is ast.Pow and _literal_exponent(node.right) is None:
            self.fail(node, f"exponents must be literal numbers with |p| <= {MAX_EXPONENT}")
        self.visit(node.left)
        self.visit(node.right)

    def visit_UnaryOp(self, node: ast.UnaryOp) -> None:
        if isinstance(node.op, ast.Invert):
            self.fail(node, "operator '~' is not allowed; use 'not'")
        self.visit(node.operand)

    def visit_BoolOp(self, node: ast.BoolOp) -> None:
        for value in node.values:
            self.visit(value)

    def visit_Compare(self, node: ast.Compare) -> None:
        for op in node.ops:
            if type(op) not in _COMPARISONS:
                symbol = _REJECTED_COMPARISONS.get(type(op), type(op).__name__)
                self.fail(node, f"comparison {symbol!r} is not allowed; allowed: < <= > >= == !=")
        self.visit(node.left)
        for comparator in node.comparators:
            self.visit(comparator)

    def visit_IfExp(self, node: ast.IfExp) -> None:
        self.visit(node.test)
        self.visit(node.body)
        self.visit(node.orelse)

    def visit_Call(self, node: ast.Call) -> None:
        if not isinstance(node.func, ast.Name):
            self.visit(node.func)  # raises for attributes, lambdas, subscripts, ...
            self.fail(node, f"only these functions can be called: {_ALLOWED_FUNCTIONS_TEXT}")
        name = node.func.id
        if name not in _FUNCTIONS:
            self.fail(node, f"function {name!r} is not allowed; allowed functions: {_ALLOWED_FUNCTIONS_TEXT}")
        arity, signature = _FUNCTIONS[name]
        if node.keywords:
            self.fail(node, f"keyword arguments are not allowed; pass arguments by position: {signature}")
        if any(isinstance(arg, ast.Starred) for arg in node.args):
            self.fail(node, "starred arguments (*args) are not allowed")
        if arity is None and len(node.args) < 2:
            self.fail(node, f"function {name!r} takes 2 or more arguments: {signature}, got {len(node.args)}")
        if arity is not None and len(node.args) != arity:
            self.fail(node, f"function {name!r} takes {arity} argument(s): {signature}, got {len(node.args)}")
        for arg in node.args:
            self.visit(arg)


def _literal_exponent(node: ast.expr) -> int | float | None:
    """The exponent's value if it is an (optionally signed) number literal with |p| <= 16."""
    sign = 1
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        sign = -1 if isinstance(node.op, ast.USub) else 1
        node = node.operand
    if not isinstance(node, ast.Constant) or isinstance(node.value, bool):
        return None
    if not isinstance(node.value, (int, float)) or not abs(node.value) <= MAX_EXPONENT:
        return None
    return sign * node.value


def parse_expr(source: str) -> ParsedExpr:
    """Check ``source`` against the size limits and the whitelist.

    Raises:
        ExprError: with a one-line message saying what is not allowed.
    """
    stripped = _check_raw_bounds(source)
    tree = _parse(stripped)
    _check_tree_bounds(tree)
    validator = _Validator(stripped)
    validator.visit(tree.body)
    return ParsedExpr(
        source=stripped,
        tree=tree,
        param_names=tuple(validator.params),
        variables=tuple(sorted(validator.variables)),
    )


def free_names(source: str) -> tuple[str, ...]:
    """Named parameters used by ``source`` (not ``r<k>``, not functions), in order of appearance."""
    return parse_expr(source).param_names


# --- compilation ------------------------------------------------------------------------

# A compiled node maps the float returns [..., d] to a tensor broadcastable to [...]
# (0-d for constants); comparisons and logic yield bool tensors.
_Node = Callable[[torch.Tensor], torch.Tensor]


class _Named:
    """A named number given at call time (a tensor per sample, see :func:`compile_expr_batched`), read from
    the calling thread's own values, so that two threads may evaluate one compiled expression at once."""

    def __init__(self, name: str, values: threading.local):
        self.name, self._values = name, values

    def read(self, r: torch.Tensor) -> torch.Tensor:
        return self._values.current[self.name]


def _num(t: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """Booleans join arithmetic as 0/1."""
    return t.to(dtype) if t.dtype == torch.bool else t


def _truth(t: torch.Tensor) -> torch.Tensor:
    return t if t.dtype == torch.bool else t != 0


def _constant(value: float | bool) -> _Node:
    if isinstance(value, bool):
        return lambda r: torch.tensor(value, device=r.device)
    number = float(value)
    return lambda r: torch.tensor(number, dtype=r.dtype, device=r.device)


def _variable(index: int) -> _Node:
    def read(r: torch.Tensor) -> torch.Tensor:
        d = r.shape[-1]
        if index >= d:
            raise ExprError(f"variable 'r{index}' is out of range: returns have {d} objectives, allowed r0..r{d - 1}")
        return r[..., index]

    return read


_ARITHMETIC = {
    ast.Add: torch.add,
    ast.Sub: torch.sub,
    ast.Mult: torch.mul,
    ast.Div: torch.div,
}
_COMPARE_FNS = {
    ast.Lt: torch.lt,
    ast.LtE: torch.le,
    ast.Gt: torch.gt,
    ast.GtE: torch.ge,
    ast.Eq: torch.eq,
    ast.NotEq: torch.ne,
}


def _compile_node(node: ast.expr, params: Mapping[str, float | _Named]) -> _Node:
    """Turn an already validated node into a closure of torch ops."""
    if isinstance(node, ast.Constant):
        return _constant(node.value)
    if isinstance(node, ast.Name):
        match = _VARIABLE.fullmatch(node.id)
        if match:
            return _variable(int(match.group(1)))
        value = params[node.id]
        if isinstance(value, _Named):
            return value.read
        return _constant(float(value))
    if isinstance(node, ast.BinOp):
        left = _compile_node(node.left, params)
        if isinstance(node.op, ast.Pow):
            exponent = _literal_exponent(node.right)
            assert exponent is not None  # guaranteed by the validator
            return lambda r: torch.pow(_num(left(r), r.dtype), exponent)
        right = _compile_node(node.right, params)
        fn = _ARITHMETIC[type(node.op)]
        return lambda r: fn(_num(left(r), r.dtype), _num(right(r), r.dtype))
    if isinstance(node, ast.UnaryOp):
        operand = _compile_node(node.operand, params)
        if isinstance(node.op, ast.Not):
            return lambda r: torch.logical_not(_truth(operand(r)))
        if isinstance(node.op, ast.USub):
            return lambda r: torch.neg(_num(operand(r), r.dtype))
        return lambda r: _num(operand(r), r.dtype)
    if isinstance(node, ast.BoolOp):
        values = [_compile_node(v, params) for v in node.values]
        combine = torch.logical_and if isinstance(node.op, ast.And) else torch.logical_or

        def boolop(r: torch.Tensor) -> torch.Tensor:
            out = _truth(values[0](r))
            for value in values[1:]:
                out = combine(out, _truth(value(r)))
            return out

        return boolop
    if isinstance(node, ast.Compare):
        operands = [_compile_node(node.left, params)] + [_compile_node(c, params) for c in node.comparators]
        fns = [_COMPARE_FNS[type(op)] for op in node.ops]

        def compare(r: torch.Tensor) -> torch.Tensor:
            # Chained: a < b < c == (a < b) and (b < c), each operand evaluated once.
            values = [_num(o(r), r.dtype) for o in operands]
            out = fns[0](values[0], values[1])
            for i, fn in enumerate(fns[1:], start=1):
                out = torch.logical_and(out, fn(values[i], values[i + 1]))
            return out

        return compare
    if isinstance(node, ast.IfExp):
        return _where(
            _compile_node(node.test, params), _compile_node(node.body, params), _compile_node(node.orelse, params)
        )
    if isinstance(node, ast.Call):
        assert isinstance(node.func, ast.Name)
        args = [_compile_node(a, params) for a in node.args]
        return _call(node.func.id, args)
    raise AssertionError(f"unvalidated node {type(node).__name__}")  # the validator rejects it first


def _where(cond: _Node, a: _Node, b: _Node) -> _Node:
    return lambda r: torch.where(_truth(cond(r)), _num(a(r), r.dtype), _num(b(r), r.dtype))


def _call(name: str, args: list[_Node]) -> _Node:
    if name == "where":
        return _where(*args)
    if name in ("min", "max"):
        pairwise = torch.minimum if name == "min" else torch.maximum

        def extremum(r: torch.Tensor) -> torch.Tensor:
            out = _num(args[0](r), r.dtype)
            for arg in args[1:]:
                out = pairwise(out, _num(arg(r), r.dtype))
            return out

        return extremum
    if name == "clip":
        x, lo, hi = args
        # min(max(x, lo), hi): tensor bounds broadcast, and hi wins if lo > hi, as in numpy.clip.
        return lambda r: torch.minimum(torch.maximum(_num(x(r), r.dtype), _num(lo(r), r.dtype)), _num(hi(r), r.dtype))
    unary = {"abs": torch.abs, "sqrt": torch.sqrt, "log": torch.log, "exp": torch.exp}[name]
    (x,) = args
    return lambda r: unary(_num(x(r), r.dtype))


def _check_params(params: Mapping[str, float]) -> dict[str, float]:
    if not isinstance(params, Mapping):
        raise ExprError(f"params must be a mapping of name -> number, got {type(params).__name__}")
    checked: dict[str, float] = {}
    for name, value in params.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ExprError(f"parameter {name!r} must be a finite number, got {value!r}")
        checked[name] = float(value)
    return checked


def compile_expr(
    source: str, n_objectives: int | None, params: Mapping[str, float]
) -> Callable[[torch.Tensor], torch.Tensor]:
    """Compile a utility expression to a batched function.

    Args:
        source: the expression, e.g. ``"min(r0, 2*r1) - c"``.
        n_objectives: d if known: variables ``r{d}`` and beyond are rejected now;
            if ``None`` they are checked when the function is called.
        params: values of the named parameters; every name used must be given,
            extra names are ignored.

    Returns:
        ``f(returns[..., d]) -> [...]``, in the input's float dtype (the default
        float dtype for integer input) and on its device. A constant
        expression is broadcast to ``returns.shape[:-1]``.

    Raises:
        ExprError: one-line message naming what is not allowed.
    """
    parsed = parse_expr(source)
    values = _check_params(params)
    if n_objectives is not None:
        if isinstance(n_objectives, bool) or not isinstance(n_objectives, int) or n_objectives < 1:
            raise ExprError(f"n_objectives must be a positive integer or None, got {n_objectives!r}")
        for index in parsed.variables:
            if index >= n_objectives:
                raise ExprError(
                    f"variable 'r{index}' is out of range: {n_objectives} objectives, allowed r0..r{n_objectives - 1}"
                )
    missing = [name for name in parsed.param_names if name not in values]
    if missing:
        given = ", ".join(values) or "(none)"
        raise ExprError(
            f"name {missing[0]!r} has no value: it is neither a variable r0, r1, ... nor a function, "
            f"so it must be given as a parameter; given parameters: {given}"
        )
    root = _compile_node(parsed.tree.body, values)

    def evaluate(returns: torch.Tensor) -> torch.Tensor:
        """[..., d] -> [...]"""
        if not isinstance(returns, torch.Tensor):
            raise ExprError(f"returns must be a torch.Tensor of shape [..., d], got {type(returns).__name__}")
        if returns.ndim == 0:
            raise ExprError("returns must have shape [..., d] (objectives last), got a 0-d tensor")
        if n_objectives is not None and returns.shape[-1] != n_objectives:
            raise ExprError(
                f"returns have {returns.shape[-1]} objectives (last dimension), expected n_objectives={n_objectives}"
            )
        if returns.is_complex():
            raise ExprError("returns must be real, got a complex tensor")
        r = returns if returns.is_floating_point() else returns.to(torch.get_default_dtype())
        out = _num(root(r), r.dtype)
        return out.expand(r.shape[:-1]).contiguous()

    return evaluate


def compile_expr_batched(source: str, n_objectives: int | None, params: Mapping[str, float],
                         given: tuple[str, ...]) -> Callable[..., torch.Tensor]:
    """Like :func:`compile_expr`, but the named numbers in ``given`` are passed at every call, as tensors
    that broadcast against ``returns[..., 0]`` (one value per sample: ``[B, 1]`` against ``[B, K, d]``)::

        f = compile_expr_batched("where(r0 >= c, r0, 0)", 2, {}, ("c",))
        f(returns, c=torch.tensor([[1.0], [2.0]]))

    Every other named number takes its value from ``params``. With each given tensor filled with one
    value, the result equals :func:`compile_expr` with that value, bit for bit.
    """
    values = threading.local()
    named: dict[str, float | _Named] = dict(_check_params({k: v for k, v in params.items() if k not in given}))
    for name in given:
        named[name] = _Named(name, values)
    parsed = parse_expr(source)
    missing = [name for name in parsed.param_names if name not in named]
    if missing:
        raise ExprError(f"name {missing[0]!r} has no value: give it as a parameter")
    root = _compile_node(parsed.tree.body, named)

    def evaluate(returns: torch.Tensor, **tensors: torch.Tensor) -> torch.Tensor:
        if set(tensors) != set(given):
            raise ExprError(f"named numbers: expected {sorted(given)}, got {sorted(tensors)}")
        if n_objectives is not None and returns.shape[-1] != n_objectives:
            raise ExprError(
                f"returns have {returns.shape[-1]} objectives (last dimension), expected n_objectives={n_objectives}")
        r = returns if returns.is_floating_point() else returns.to(torch.get_default_dtype())
        values.current = {k: v.to(r.dtype) for k, v in tensors.items()}
        try:
            out = _num(root(r), r.dtype)
        finally:
            values.current = {}
        return out.expand(r.shape[:-1]).contiguous()

    return evaluate
