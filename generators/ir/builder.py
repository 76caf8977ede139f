"""Writing IR: polymorphic helpers and the Builder that collects a body's statements.

On floats the helpers compute, on nodes they build: the elementary functions, the rules and
the model are written against them so that the same source also runs as plain Python.
"""
from __future__ import annotations

import math
from typing import Callable

from generators.ir.nodes import (ArgRef, Assign, Call, Compare, Const, Logic, Loop, Select,
                                 Var, lift)

# kernel array names stay free for the arrays
ARRAY_NAMES = frozenset({"x", "u", "y", "t", "p", "d", "xdot", "x_next", "status", "warned",
                         "timing", "hits"})


def _is_num(*vs):
    return all(isinstance(v, (int, float, bool)) for v in vs)


def select(cond, a, b):
    if isinstance(cond, bool):
        return a if cond else b
    return Select(lift(cond), lift(a), lift(b))


def sqrt(x):
    return math.sqrt(x) if _is_num(x) else Call("sqrt", (lift(x),))


def fabs(x):
    return abs(float(x)) if _is_num(x) else Call("abs", (lift(x),))


def fmin(a, b):
    # C fmin/Java Math.min agree with this for non-NaN operands; printers emit a select.
    return (a if a < b else b) if _is_num(a, b) else Call("min", (lift(a), lift(b)))


def fmax(a, b):
    return (a if a > b else b) if _is_num(a, b) else Call("max", (lift(a), lift(b)))


def eq(a, b):
    return a == b if _is_num(a, b) else Compare("==", lift(a), lift(b))


def ne(a, b):
    return a != b if _is_num(a, b) else Compare("!=", lift(a), lift(b))


def both(a, b):
    return (a and b) if _is_num(a, b) else Logic("and", (lift_bool(a), lift_bool(b)))


def either(a, b):
    return (a or b) if _is_num(a, b) else Logic("or", (lift_bool(a), lift_bool(b)))


def lift_bool(v):
    if isinstance(v, bool):
        return Compare("==", Const(1.0), Const(1.0 if v else 0.0))
    return v


def fresh_names(prefix: str, taken) -> callable:
    """fresh() -> prefix1, prefix2, ... each unused in taken and before, case-insensitively
    (VHDL and Structured Text ignore case): the names of the locals a pass adds."""
    used = {t.lower() for t in taken}
    count = [0]

    def fresh():
        while True:
            count[0] += 1
            name = f"{prefix}{count[0]}"
            if name.lower() not in used:
                used.add(name.lower())
                return name
    return fresh


class Builder:
    """Collects statements and fresh local names for one kernel or function body."""

    def __init__(self, taken=()):
        """taken: names (any case) the new locals must avoid, besides the array names."""
        self.stack = [[]]
        self.local_names = []
        self._taken = set(ARRAY_NAMES) | {t.lower() for t in taken}

    def _fresh(self, name):
        # unique case-insensitively: VHDL and Structured Text ignore case
        base, k = name, 1
        while name.lower() in self._taken:
            k += 1
            name = f"{base}_{k}"
        self._taken.add(name.lower())
        self.local_names.append(name)
        return name

    def let(self, name, expr) -> Var:
        """Bind expr to a new local and return it (floats pass through unchanged)."""
        if _is_num(expr):
            return expr
        v = Var(self._fresh(name))
        self.stack[-1].append(Assign(v, lift(expr)))
        return v

    def lets(self, name, exprs) -> list:
        return [self.let(f"{name}{i + 1}", e) for i, e in enumerate(exprs)]

    def var(self, name, init) -> Var:
        """A mutable local (loop-carried): always a local, even for a constant initial value."""
        v = Var(self._fresh(name))
        self.stack[-1].append(Assign(v, lift(init)))
        return v

    def set(self, var: Var, expr):
        self.stack[-1].append(Assign(var, lift(expr)))

    def store(self, ref: ArgRef, expr):
        self.stack[-1].append(Assign(ref, lift(expr)))

    def loop(self, count, body: Callable[[], None]):
        self.stack.append([])
        body()
        stmts = self.stack.pop()
        self.stack[-1].append(Loop(lift(count), stmts))

    @property
    def body(self):
        assert len(self.stack) == 1
        return self.stack[0]
