"""The algorithms mocdqn trains, by one name each, and how a set of learners picks one.

``mo-cdqn`` (one utility), ``distributed`` (Distributed MO-CDQN: one learner per utility, one shared
stream of experience) and the paper's baselines ``eupg``, ``mocac`` and ``nsw-q`` (one utility).
The CLI's ``--algo``, the dashboard's run form, stored sweep results and checkpoints all use these
names; :func:`canonical` accepts the older and longer spellings too.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .utilities import MAX_FAMILY, Utility, UtilityError, expand_family, utility

ALGORITHMS: tuple[str, ...] = ("mo-cdqn", "distributed", "eupg", "mocac", "nsw-q")
BASELINES: tuple[str, ...] = ("eupg", "mocac", "nsw-q")
#: Legend names, in the order the figures and tables list them.
LABELS = {"distributed": "Distributed MO-CDQN", "mo-cdqn": "MO-CDQN", "eupg": "EUPG", "mocac": "MOCAC",
          "nsw-q": "NSW-Q-learning"}
_ALIASES = {"distributed-mo-cdqn": "distributed", "mocdqn": "mo-cdqn", "nsw-ql": "nsw-q", "nsw-q-learning": "nsw-q",
            "nswq": "nsw-q"}


class AlgorithmError(ValueError):
    """An algorithm name or choice was refused; the message starts with the parameter ``algo``."""


def canonical(name: str) -> str:
    """The one name of an algorithm (case-insensitive; ``_`` for ``-``; older spellings accepted)."""
    key = name.strip().lower().replace("_", "-") if isinstance(name, str) else None
    key = _ALIASES.get(key, key)
    if key not in ALGORITHMS:
        raise AlgorithmError(f"algo: unknown algorithm {name!r}; allowed: {', '.join(ALGORITHMS)}")
    return key


def choose(algo: str | None, n_utilities: int) -> str:
    """The algorithm for ``n_utilities`` learners: ``algo`` if given (checked against the count), else
    ``mo-cdqn`` for one utility and ``distributed`` for several."""
    if algo is None:
        return "distributed" if n_utilities > 1 else "mo-cdqn"
    algo = canonical(algo)
    if algo == "mo-cdqn" and n_utilities != 1:
        raise AlgorithmError(f"algo: mo-cdqn trains one utility, got {n_utilities}; use 'distributed'")
    if algo in BASELINES and n_utilities != 1:
        raise AlgorithmError(f"algo: {algo} trains one utility, got {n_utilities}")
    return algo


def gather_utilities(items: Sequence[tuple[str, str, Any]], n_objectives: int, *, duplicates_field: str = "utility",
                     max_learners: int = MAX_FAMILY) -> list[Utility]:
    """The learners' utilities of a run, in order: ``items`` are ``(field, kind, spec)`` with kind
    ``"utility"`` (one spec) or ``"family"`` (a family spec, one learner per member).

    Raises :class:`FieldError` (a UtilityError naming the ``field`` of the item that failed) for a bad
    spec or too many learners, and for the same utility given twice (``duplicates_field``).
    """
    out: list[Utility] = []
    for field, kind, spec in items:
        try:
            found = expand_family(spec, n_objectives=n_objectives) if kind == "family" else \
                [utility(spec, n_objectives=n_objectives)]
        except UtilityError as e:
            raise FieldError(field, str(e)) from None
        out.extend(found)
        if len(out) > max_learners:
            raise too_many_learners(field.split(".")[0], len(out), max_learners)
    if len(set(out)) != len(out):
        raise FieldError(duplicates_field, f"{duplicates_field}: the same utility is given twice; every learner "
                                           f"needs its own")
    return out


def too_many_learners(field: str, n: int, max_learners: int = MAX_FAMILY) -> FieldError:
    """The refusal of ``n`` learners, more than a run trains, given through ``field``."""
    return FieldError(field, f"{field}: a run trains at most {max_learners} learners (utility, utilities and family "
                             f"together), got {n}")


class FieldError(UtilityError):
    """A learner's utility refused, with the ``field`` (CLI flag or request field) that gave it."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field
