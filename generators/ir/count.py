"""Floating-point operations of one execution, as the code is written."""
from __future__ import annotations

from typing import Callable

from generators.ir.nodes import NATIVE, Assign, BinOp, Call, Compare, Const, If, Loop, Neg
from generators.ir.walk import children

OPERATIONS = ("add", "mul", "div", "sqrt", "compare", "neg")
_NATIVE_KIND = {"sqrt": "sqrt", "min": "compare", "max": "compare", "abs": "neg"}


def count_ops(body: list, functions: dict, result=None,
              trips: Callable | None = None) -> dict:
    """Operations of one execution of body (and of a function's result): add (+ and -), mul,
    div, sqrt, compare (comparisons, min, max), neg (negation, abs: a sign flip), and flops,
    their arithmetic sum (add + mul + div + sqrt).

    A call of one of our elementary functions counts as its body's operations; both branches
    of a select count (compiled code often computes both and blends), and both arms of an If.
    A loop runs its constant count; trips(count expression) gives the count of any other loop
    (runtime-mode kernels read substeps from the record), else ValueError."""
    cache: dict = {}

    def of_function(name):
        if name not in cache:
            f = functions[name]
            cache[name] = _count(f.body, f.result)
        return cache[name]

    def expr(e, into):
        stack = [e]
        while stack:
            n = stack.pop()
            stack.extend(children(n))
            if isinstance(n, BinOp):
                into["div" if n.op == "/" else "mul" if n.op == "*" else "add"] += 1
            elif isinstance(n, Neg):
                into["neg"] += 1
            elif isinstance(n, Compare):
                into["compare"] += 1
            elif isinstance(n, Call):
                if n.func in NATIVE:
                    into[_NATIVE_KIND[n.func]] += 1
                else:
                    _add(into, of_function(n.func))

    def run(b, into):
        for s in b:
            if isinstance(s, Assign):
                expr(s.expr, into)
            elif isinstance(s, Loop):
                expr(s.count, into)
                inner = dict.fromkeys(OPERATIONS, 0)
                run(s.body, inner)
                _add(into, inner, _trips(s.count, trips))
            elif isinstance(s, If):
                expr(s.cond, into)
                run(s.then, into)
                run(s.otherwise, into)
            else:
                raise TypeError(f"cannot count {type(s).__name__}")

    def _count(b, res):
        counts = dict.fromkeys(OPERATIONS, 0)
        run(b, counts)
        if res is not None:
            expr(res, counts)
        return counts

    counts = _count(body, result)
    counts["flops"] = counts["add"] + counts["mul"] + counts["div"] + counts["sqrt"]
    return counts


def _add(into, more, times=1):
    for k in OPERATIONS:
        into[k] += more[k] * times


def _trips(count, trips) -> int:
    if isinstance(count, Const):
        return int(count.value)
    if trips is None:
        raise ValueError("a loop count is not a constant: count a folded module or give trips")
    return int(trips(count))
