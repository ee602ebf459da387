"""The one grammar of utility specs: compact strings, JSON and dicts, families; and back to text.

::

    spec   := NAME [":" ARGS]
    NAME   := one of UTILITY_NAMES; case-insensitive, "_" may replace "-"
    ARGS   := ITEM ("," ITEM)*                  (every built-in except expr)
    ITEM   := KEY "=" NUMBER                    starts parameter KEY
            | NUMBER                            appends to the previous KEY's list
    expr   := "expr:" SOURCE [";" KEY "=" NUMBER ("," KEY "=" NUMBER)*]

A *family* is a compact spec in which a scalar value may be a range ``lo..hi`` (step 1),
``lo..hi/step`` or alternatives ``a|b|c``, and a vector value alternatives ``0.7,0.3|0.5,0.5``;
it stands for the Cartesian product of its swept values. Everything here returns the
definition and its raw parameters; :mod:`.utility` validates and builds.
"""
from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping
from typing import Any

from .params import ParamValue, UtilityError, format_number, format_value, to_number
from .registry import UTILITY_NAMES, Definition, definition

#: More learners than this in one family is almost certainly a typo in a range.
MAX_FAMILY = 64

Items = list[tuple[str, list[str]]]   # (parameter, its comma-separated tokens), in the order given


def _split_items(where: str, rest: str) -> Items:
    """``"debt=20,deadline=17"`` / ``"w=0.7,0.3"``: a key starts an item, a bare value extends it."""
    items: Items = []
    if not rest.strip():
        return items
    for token in rest.split(","):
        token = token.strip()
        key, eq, value = token.partition("=")
        if eq:
            if not key.strip():
                raise UtilityError(f"{where}: missing parameter name before '=' in {token!r}")
            items.append((key.strip(), [value.strip()]))
        elif not items:
            raise UtilityError(f"{where}: value {token!r} has no parameter name; write name=value")
        else:
            items[-1][1].append(token)
    return items


def _split_named(where: str, named: str) -> Items:
    """``expr``'s named numbers after the ``;``: ``c=1, k=2``."""
    items: Items = []
    if not named.strip():
        return items
    for token in named.split(","):
        key, eq, value = token.partition("=")
        if not eq or not key.strip():
            raise UtilityError(f"{where}: expected 'name=value' after ';', got {token.strip()!r}")
        items.append((key.strip(), [value.strip()]))
    return items


def _tokens(where_kind: str, text: str) -> tuple[Definition, str, str | None, Items]:
    """``(definition, where, expr source or None, items)`` of a compact or family spec."""
    name_part, _, rest = text.partition(":")
    d = definition(name_part)
    where = f"{where_kind} {d.name!r}"
    if d.name == "expr":
        source, _, named = rest.partition(";")
        return d, where, source.strip(), _split_named(where, named)
    return d, where, None, _split_items(where, rest)


def _params(where: str, d: Definition, source: str | None, items: Items) -> dict[str, Any]:
    """Raw parameters from items: each key once; a scalar takes exactly one number."""
    params: dict[str, Any] = {"expr": source} if source else {}
    for key, values in items:
        if key in params:
            raise UtilityError(f"{where}: parameter {key!r} is given twice")
        spec = d.spec_of(key)
        if source is not None or (spec is not None and spec.kind == "scalar"):
            if len(values) != 1:
                raise UtilityError(f"{where}: parameter {key!r} takes one number, got {len(values)}: {','.join(values)}")
            params[key] = values[0]
        else:
            params[key] = values
    return params


def parse_compact(text: str) -> tuple[Definition, dict[str, Any]]:
    """A compact spec -> ``(definition, raw params)`` (values still as text)."""
    d, where, source, items = _tokens("utility", text)
    return d, _params(where, d, source, items)


def parse_mapping(spec: Mapping[str, Any]) -> tuple[Definition, Mapping[str, Any]]:
    """``{"name": ..., "params": {...}}`` -> ``(definition, raw params)``."""
    extra = set(spec) - {"name", "params"}
    if extra:
        raise UtilityError(f"utility: unknown key {sorted(extra)[0]!r} in spec; allowed: name, params")
    if "name" not in spec:
        raise UtilityError("utility: spec needs a 'name'; allowed: " + ", ".join(UTILITY_NAMES))
    params = spec.get("params")
    return definition(spec["name"]), {} if params is None else params


def parse_text(text: str) -> tuple[Definition, Mapping[str, Any]]:
    """A JSON object or a compact spec -> ``(definition, raw params)``."""
    text = text.strip()
    if not text:
        raise UtilityError(f"utility: empty spec; allowed names: {', '.join(UTILITY_NAMES)}")
    if text.startswith("{"):
        try:
            loaded = json.loads(text)
        except json.JSONDecodeError as error:
            raise UtilityError(f"utility: spec is not valid JSON: {error}") from None
        if not isinstance(loaded, dict):
            raise UtilityError("utility: a JSON spec must be an object {\"name\": ..., \"params\": {...}}")
        return parse_mapping(loaded)
    return parse_compact(text)


def format_spec(d: Definition, given: Mapping[str, ParamValue]) -> str:
    """The compact text of ``d`` with the parameters ``given`` (those not None); parses back to the same."""
    given = {k: v for k, v in given.items() if v is not None}
    if d.name == "expr":
        named = ", ".join(f"{k}={format_value(v)}" for k, v in given.items() if k != "expr")
        return f"expr:{given['expr']}" + (f"; {named}" if named else "")
    if not given:
        return d.name
    return d.name + ":" + ",".join(f"{k}={format_value(v)}" for k, v in given.items())


# --------------------------------------------------------------------------------------------- families


def _expand_values(where: str, key: str, text: str) -> list[str]:
    """``"15..19"`` -> 15, 16, ..., 19; ``"10..30/5"`` -> 10, 15, ..., 30; ``"1|2|5"`` -> 1, 2, 5."""
    out: list[str] = []
    for alt in text.split("|"):
        alt = alt.strip()
        if ".." not in alt:
            out.append(alt)
            continue
        lo_text, _, rest = alt.partition("..")
        hi_text, _, step_text = rest.partition("/")
        lo = to_number(where, key, lo_text)
        hi = to_number(where, key, hi_text)
        step = to_number(where, key, step_text) if step_text.strip() else 1.0
        if step <= 0 or hi < lo:
            raise UtilityError(f"{where}: parameter {key!r}: range {alt!r} must be lo..hi[/step] with lo <= hi, step > 0")
        count = int(math.floor((hi - lo) / step + 1e-9)) + 1
        if count > MAX_FAMILY:
            raise UtilityError(f"{where}: parameter {key!r}: range {alt!r} has {count} values; allowed at most {MAX_FAMILY}")
        out.extend(format_number(lo + i * step) for i in range(count))
    return out


def parse_family(text: object) -> tuple[Definition, list[dict[str, Any]]]:
    """A family spec -> ``(definition, raw params of each member)``, the product of its swept values::

        dst-debt:debt=20,deadline=15..19     -> five members, deadlines 15, 16, 17, 18, 19
        ggi:w=0.7,0.3|0.5,0.5                -> two members
        expr:r0 - c * r1; c=0..2/0.5         -> five members (expr sweeps its named numbers)
    """
    if not isinstance(text, str) or not text.strip():
        raise UtilityError("family: expected a compact spec such as 'dst-debt:debt=20,deadline=15..19'")
    d, where, source, items = _tokens("family", text.strip())
    choices: list[list[list[str]]] = []
    for key, values in items:
        spec = d.spec_of(key)
        joined = ",".join(values)
        if spec is not None and spec.kind == "vector":
            choices.append([[x.strip() for x in alt.split(",")] for alt in joined.split("|")])
        else:
            choices.append([[v] for v in _expand_values(where, key, joined)])
    combos = list(itertools.product(*choices)) if choices else [()]
    if len(combos) > MAX_FAMILY:
        raise UtilityError(f"{where}: expands to {len(combos)} utilities; allowed at most {MAX_FAMILY}")
    members = [_params(where.replace("family", "utility", 1), d, source,
                       [(key, list(value)) for (key, _), value in zip(items, combo)]) for combo in combos]
    return d, members
