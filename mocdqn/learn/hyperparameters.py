"""Hyper-parameter dataclasses validated by pydantic, with messages that name the parameter and what is allowed.

A class decorated with :func:`hyperparameters` is a frozen pydantic dataclass: each field's type
(:data:`Whole`, :func:`Real`, ``Literal[...]``, tuples of them) is its validation, each field's
docstring its description (``use_attribute_docstrings``), and a refused value raises
:class:`ConfigError` with one line such as ``learning_rate: must be in (0.0, 1.0], got 2.0``.
"""
from __future__ import annotations

import functools
import types
import typing
from collections.abc import Callable
from typing import Annotated, Any, Literal

import annotated_types as at
from pydantic import ConfigDict, Field, ValidationError
from pydantic.dataclasses import dataclass as pydantic_dataclass


class ConfigError(ValueError):
    """A hyper-parameter is invalid; the message names it and what is allowed."""


def Whole(lo: int = 1, hi: int | None = None) -> Any:  # noqa: N802 - a type
    """A whole number (not a bool, not a float) in ``[lo, hi]``."""
    return Annotated[int, Field(strict=True, ge=lo, le=hi)]


def Real(lo: float, hi: float, *, lo_open: bool = False) -> Any:  # noqa: N802 - a type
    """A finite number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``); whole numbers are accepted."""
    return Annotated[float, Field(strict=True, allow_inf_nan=False, gt=lo if lo_open else None,
                                  ge=None if lo_open else lo, le=hi)]


_SETTINGS = ConfigDict(use_attribute_docstrings=True, extra="forbid")


def hyperparameters(prefix: str = "") -> Callable[[type], type]:
    """Make a frozen, validated dataclass of hyper-parameters; errors name ``prefix + field``."""
    def wrap(cls: type) -> type:
        cls = pydantic_dataclass(frozen=True, config=_SETTINGS)(cls)
        init = cls.__init__

        @functools.wraps(init)
        def __init__(self, *args, **kwargs):
            try:
                init(self, *args, **kwargs)
            except ValidationError as error:
                raise ConfigError(describe(cls, error, prefix)) from None

        cls.__init__ = __init__
        return cls
    return wrap


def docs(cls: type) -> dict[str, str]:
    """Field name -> its docstring."""
    return {name: info.description or "" for name, info in cls.__pydantic_fields__.items()}


def describe(cls: type, error: ValidationError, prefix: str = "") -> str:
    """One line for the first problem of ``error``: the parameter, what is allowed, what was given."""
    err = error.errors(include_url=False)[0]
    name = str(err["loc"][0]) if err["loc"] else "config"
    fields = cls.__pydantic_fields__
    if err["type"] == "unexpected_keyword_argument" or name not in fields:
        return f"{prefix or 'config: '}unknown hyper-parameter {name!r}; allowed: {', '.join(fields)}"
    annotation, metadata = fields[name].annotation, fields[name].metadata
    if len(err["loc"]) > 1:        # an entry of a tuple: name it, and what each entry may be
        name += "".join(f"[{i}]" for i in err["loc"][1:])
        annotation, metadata = typing.get_args(annotation)[0], ()
    elif err["type"] == "too_short":
        return f"{prefix}{name}: must be a non-empty tuple, got {err['input']!r}"
    return f"{prefix}{name}: must be {allowed(annotation, metadata)}, got {err['input']!r}"


def allowed(annotation: Any, metadata: list | tuple = ()) -> str:
    """What a field's type allows, in words."""
    if typing.get_origin(annotation) is Annotated:
        inner, *more = typing.get_args(annotation)
        return allowed(inner, [*metadata, *more])
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        options = [allowed(a) for a in args if a is not type(None)]
        return " or ".join(options) + (" or None" if type(None) in args else "")
    if origin is Literal:
        return " or ".join(repr(a) for a in args)
    if origin is tuple:
        return f"a tuple of one or more, each {allowed(args[0])}"
    bounds = {type(m): m for m in _constraints(metadata)}
    lo = bounds.get(at.Gt) or bounds.get(at.Ge)
    hi = bounds.get(at.Le)
    if annotation is bool:
        return "true or false"
    if annotation is int:
        if hi is not None:
            return f"a whole number in [{lo.ge}, {hi.le}]"
        return f"a whole number >= {lo.ge}" if lo is not None else "a whole number"
    low = "(" + str(lo.gt) if isinstance(lo, at.Gt) else "[" + str(lo.ge)
    return f"in {low}, {hi.le}]"


def python_type(annotation: Any) -> tuple[type, tuple | None]:
    """``(bool | int | float | str | tuple, choices or None)`` of a field's type: what a command-line
    flag for it parses."""
    if typing.get_origin(annotation) is Annotated:
        return python_type(typing.get_args(annotation)[0])
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        return python_type(next(a for a in args if a is not type(None)))
    if origin is Literal:
        return str, args
    if origin is tuple:
        return tuple, None
    return annotation, None


def _constraints(metadata) -> list:
    out = []
    for m in metadata:
        if isinstance(m, (at.Gt, at.Ge, at.Le, at.Lt)):
            out.append(m)
        out.extend(c for c in getattr(m, "metadata", ()) if isinstance(c, (at.Gt, at.Ge, at.Le, at.Lt)))
    return out
