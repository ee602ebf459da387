"""Utility (scalarisation) functions ``u: R^d -> R`` for the Expected Scalarized Return.

Every utility is batched and holds its own parameters::

    u = utility("ggi:w=0.7,0.3", n_objectives=2)
    u(returns)            # returns[..., d] -> [...], same float dtype and device

Built-ins (paper Sec. 5.3 and the Deep-Sea-Treasure scenario)::

    product                       prod_j r_j                                   (u3)
    min, max                      min_j r_j, max_j r_j                         (u2, u1)
    weighted(w)                   sum_j w_j r_j                 w: uniform 1/d
    ggi(w)                        sum_j w_j sort_asc(r)_j       w_j ~ 2^(d-1-j), sum 1 (u4)
    ideal-distance(w, ideal)      -(sum_j w_j (ideal_j - r_j))^2  w: 1/d, ideal: 10   (u5)
    nash(floor)                   sum_j log(max(r_j, floor))    floor: 1e-3
    dst-debt(debt, deadline, fee, penalty)   DST debt/deadline, d = 2
    expr(expr, <named numbers>)   a user expression, see :mod:`mocdqn.utilities.expr`

Specs: a :class:`Utility`, ``{"name": ..., "params": {...}}``, that dict as JSON, or a compact
string such as ``dst-debt:debt=20,deadline=17`` or ``expr:min(r0, 2*r1) - c; c=1`` (the grammar,
and families such as ``deadline=15..19``: :mod:`mocdqn.utilities.spec`).

Layout: ``kernels`` (the maths), ``params`` (parameter descriptions, coercion, errors),
``registry`` (the one table of built-ins), ``spec`` (the one grammar), ``expr`` (user
expressions), ``utility`` (the object and its construction).
"""
from .condition import Conditioning, ConditioningUnion, ParamRange, condition
from .expr import ALLOWED_FUNCTIONS, ExprError
from .params import ParamSpec, Threshold, UtilityError
from .registry import PARAMS_SCHEMA, UTILITY_NAMES, describe_utilities, schema
from .spec import MAX_FAMILY
from .utility import Utility, UtilityStack, evaluate_many, expand_family, utility

__all__ = [
    "ALLOWED_FUNCTIONS",
    "Conditioning",
    "ConditioningUnion",
    "ParamRange",
    "condition",
    "MAX_FAMILY",
    "PARAMS_SCHEMA",
    "UTILITY_NAMES",
    "ExprError",
    "ParamSpec",
    "Threshold",
    "Utility",
    "UtilityError",
    "describe_utilities",
    "evaluate_many",
    "UtilityStack",
    "expand_family",
    "schema",
    "utility",
]
