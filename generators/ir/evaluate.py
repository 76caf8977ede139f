"""The IR interpreted with Python floats: the generator's constant folder and a test oracle."""
from __future__ import annotations

import math
from typing import Sequence

from generators.ir.nodes import (NATIVE, ArgRef, Assign, BinOp, Call, Compare, Const, Function,
                                 If, Kernel, Logic, Loop, Neg, Param, Select, Var)


def divide(a, b):
    """IEEE division (Python raises on a zero divisor)."""
    if b != 0:
        return a / b
    if a != a or a == 0:
        return math.inf - math.inf  # the hardware's default NaN, as compiled code gives
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


BINARY = {"+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b,
          "/": divide}
COMPARE = {"<": lambda a, b: a < b, "<=": lambda a, b: a <= b, ">": lambda a, b: a > b,
           ">=": lambda a, b: a >= b, "==": lambda a, b: a == b, "!=": lambda a, b: a != b}


def native(name, args):
    if name == "sqrt":
        return math.sqrt(args[0]) if args[0] >= 0 else math.inf - math.inf
    if name == "abs":
        return abs(args[0])
    if name == "min":
        return args[0] if args[0] < args[1] else args[1]
    if name == "max":
        return args[0] if args[0] > args[1] else args[1]
    raise KeyError(f"no native function {name!r}")


class Evaluator:
    """Runs expressions, bodies, functions and kernels on Python doubles."""

    def __init__(self, functions: Sequence[Function], params: dict | None = None):
        self.functions = {f.name: f for f in functions}
        self.params = params or {}
        self._expr = {Const: lambda e, env: e.value,
                      Var: lambda e, env: env[e.name],
                      Param: lambda e, env: float(self.params[e.name]),
                      ArgRef: lambda e, env: env[e.array][e.index],
                      BinOp: lambda e, env: BINARY[e.op](self.expr(e.left, env),
                                                         self.expr(e.right, env)),
                      Neg: lambda e, env: -self.expr(e.operand, env),
                      Compare: lambda e, env: COMPARE[e.op](self.expr(e.left, env),
                                                            self.expr(e.right, env)),
                      Logic: self._logic,
                      Select: lambda e, env: self.expr(
                          e.if_true if self.expr(e.cond, env) else e.if_false, env),
                      Call: self._call}

    def expr(self, e, env: dict):
        run = self._expr.get(type(e))
        if run is None:
            raise TypeError(f"cannot evaluate {type(e).__name__}")
        return run(e, env)

    def _logic(self, e, env):
        if e.op == "not":
            return not self.expr(e.operands[0], env)
        a, b = (self.expr(o, env) for o in e.operands)
        return (a and b) if e.op == "and" else (a or b)

    def _call(self, e, env):
        args = [self.expr(a, env) for a in e.args]
        return native(e.func, args) if e.func in NATIVE else self.call(e.func, args)

    def body(self, body: list, env: dict):
        for s in body:
            if isinstance(s, Assign):
                v = self.expr(s.expr, env)
                if isinstance(s.target, Var):
                    env[s.target.name] = v
                else:
                    env[s.target.array][s.target.index] = v
            elif isinstance(s, Loop):
                for _ in range(int(self.expr(s.count, env))):
                    self.body(s.body, env)
            elif isinstance(s, If):
                self.body(s.then if self.expr(s.cond, env) else s.otherwise, env)
            else:
                raise TypeError(f"cannot run {type(s).__name__}")

    def call(self, name: str, args: Sequence[float]) -> float:
        f = self.functions[name]
        env = dict(zip(f.params, args))
        self.body(f.body, env)
        return self.expr(f.result, env)

    def kernel(self, k: Kernel, **arrays) -> dict:
        env = {a.name: list(arrays[a.name]) if not a.output else [math.nan] * a.size
               for a in k.arrays}
        self.body(k.body, env)
        return {a.name: env[a.name] for a in k.arrays if a.output}
