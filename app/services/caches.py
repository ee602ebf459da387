"""The dashboard's memo tables: bounded, thread-safe, and keyed by values (numpy inputs included)."""
from __future__ import annotations

import json
import math
import threading

import numpy as np
from cachetools import LRUCache

import mocdqn
from mocdqn.exact.oracle import Optimum, Oracle
from mocdqn.exact.walks import accrued_key

from .errors import Invalid


class LRU(LRUCache):
    """`cachetools.LRUCache` behind a lock (requests run in a thread pool), counting hits and misses."""

    def __init__(self, maxsize: int):
        super().__init__(maxsize)
        self._lock = threading.RLock()
        self.hits = self.misses = 0

    def get(self, key, default=None):
        with self._lock:
            if key in self:
                self.hits += 1
                return self[key]
            self.misses += 1
            return default

    def put(self, key, value) -> None:
        with self._lock:
            self[key] = value

    def __setitem__(self, key, value) -> None:
        with self._lock:
            super().__setitem__(key, value)

    def clear(self) -> None:
        with self._lock:
            super().clear()


def utility_key(utility: mocdqn.Utility) -> str:
    """A utility as a cache key (its JSON, keys sorted)."""
    return json.dumps(utility.to_json(), sort_keys=True)


def _recipe(task: mocdqn.Task) -> str:
    """A task as a cache key: its recipe as JSON, keys sorted."""
    return json.dumps(task.to_json(), sort_keys=True)


def not_solvable(utility: mocdqn.Utility, error: Exception | None) -> Invalid:
    """A utility that is NaN (or infinite) on some reachable return has no exact ESR optimum to show."""
    why = f" ({type(error).__name__}: {error})" if error is not None else ""
    return Invalid("utility", f"utility: {utility.spec} is not finite on every reachable return (NaN or "
                              f"infinity, e.g. a division by zero or log of a negative number), so the "
                              f"exact optimum is undefined{why}; use a utility finite on the support")


class OracleCache:
    """Exact optima per (task recipe, utility, state, accrued, t): one `Oracle` per (task, utility) keeps its
    memo tables across queries, behind its own lock."""

    def __init__(self, results: int = 4096, oracles: int = 32):
        self.results = LRU(results)
        self.oracles = LRU(oracles)
        self._guard = threading.Lock()

    def _oracle(self, recipe: str, ukey: str) -> tuple[Oracle, threading.Lock]:
        key = (recipe, ukey)
        with self._guard:
            hit = self.oracles.get(key)
            if hit is None:
                own = mocdqn.make_task(**json.loads(recipe))    # its own Task: the oracle steps its model env
                hit = (Oracle(own, mocdqn.utility(json.loads(ukey), n_objectives=own.n_objectives)), threading.Lock())
                self.oracles.put(key, hit)
            return hit

    def action_values(self, task: mocdqn.Task, utility: mocdqn.Utility, state, accrued, t: int) -> np.ndarray:
        """float64 [A]: the exact ESR of each action, then acting optimally (the oracle's memo is shared
        with `optimum`, so states the start's solve reached cost a look-up)."""
        oracle, lock = self._oracle(_recipe(task), utility_key(utility))
        with lock:
            try:
                return oracle.action_values(tuple(state), list(map(float, accrued)), int(t))
            except (IndexError, ValueError, ArithmeticError, RuntimeError) as e:
                raise not_solvable(utility, e) from None

    def optimum(self, task: mocdqn.Task, utility: mocdqn.Utility, state, accrued, t: int) -> Optimum:
        recipe, ukey = _recipe(task), utility_key(utility)
        key = (recipe, ukey, tuple(state), accrued_key(accrued), int(t))
        hit = self.results.get(key)
        if hit is not None:
            return hit
        oracle, lock = self._oracle(recipe, ukey)
        with lock:
            try:
                opt = oracle.optimum(tuple(state), list(map(float, accrued)), int(t))
            except (IndexError, ValueError, ArithmeticError, RuntimeError) as e:
                raise not_solvable(utility, e) from None
        if not math.isfinite(opt.value):
            raise not_solvable(utility, None)
        self.results.put(key, opt)
        return opt


def uncached_optimum(task, utility, state, accrued, t) -> Optimum:
    """The straightforward alternative (benchmarks): a fresh oracle per query."""
    try:
        opt = mocdqn.exact_optimum(task, utility, state=tuple(state), accrued=list(map(float, accrued)), t=int(t))
    except (IndexError, ValueError, ArithmeticError, RuntimeError) as e:
        raise not_solvable(utility, e) from None
    if not math.isfinite(opt.value):
        raise not_solvable(utility, None)
    return opt
