"""Milliseconds to refuse hostile utility expressions: mocdqn's bounded parser vs a bare ``ast.parse``.

    python benchmarks/hostile_input.py [--repeats 20]

`mocdqn.utilities.expr` checks the raw text's length and bracket depth before parsing, and the
tree's size and depth right after, so every refusal takes bounded time; the straightforward
alternative parses first (Python's own parser, which on 30,000 nested brackets or 33,000 terms
takes its time or runs out of stack) and checks after. Both run on the same inputs here.
(The tests check what each refusal says; the time it takes is measured here, not asserted.)
"""
from __future__ import annotations

import argparse
import ast
import time

from mocdqn.utilities.expr import ExprError, compile_expr

CASES = [
    ("__import__('os')", "a forbidden call"),
    ("9**9**9", "a huge power"),
    ("r0+" * 33_000 + "r0", "99 kB of terms"),
    ("(" * 999 + "r0" + ")" * 999, "999 nested brackets"),
    ("(" * 30_000 + "r0" + ")" * 30_000, "30,000 nested brackets"),
    ("-" * 1500 + "r0", "1,500 unary minus"),
]


def best_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * min(times)


def refuse(source: str) -> None:
    try:
        compile_expr(source, 2, {})
    except ExprError:
        return
    raise AssertionError(f"accepted: {source[:40]}")


def bare(source: str) -> str:
    try:
        ast.parse(source, mode="eval")
        return "parsed"
    except (SyntaxError, RecursionError, MemoryError) as e:
        return type(e).__name__


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    print(f"{'input':<26} {'mocdqn refuses (ms)':>20} {'ast.parse (ms)':>15}  ast.parse's outcome")
    for source, name in CASES:
        ours = best_ms(lambda: refuse(source), args.repeats)
        theirs = best_ms(lambda: bare(source), max(1, args.repeats // 4))
        print(f"{name:<26} {ours:>20.3f} {theirs:>15.3f}  {bare(source)}")


if __name__ == "__main__":
    main()
