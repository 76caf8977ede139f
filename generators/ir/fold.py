"""Parameter passes: fold parameters into constants, or hoist parameter-only subtrees.

Folding only replaces a subtree whose leaves are all constants by the double that the same
operations give (the IR's own evaluator), so folded and runtime code compute identical doubles.
"""
from __future__ import annotations

from generators.ir.evaluate import Evaluator
from generators.ir.nodes import (BOOLEAN, NATIVE, ArgRef, Call, Const, Leaf, Param, Select, Var)
from generators.ir.walk import children, map_body, map_statements, rebuild


def fold_params(body: list, values: dict) -> list:
    """Folded mode: every Param becomes the constant of its value."""
    return map_body(body, lambda n: Const(float(values[n.name])) if isinstance(n, Param) else None)


def fold_constants(body: list, evaluator: Evaluator) -> list:
    """Replace every subtree whose leaves are constants by its value (same IEEE operations);
    a Select over a constant condition becomes its chosen branch. Truth values stay nodes."""
    def constant_truth(c):
        if isinstance(c, BOOLEAN) and all(isinstance(k, Const) for k in children(c)):
            return bool(evaluator.expr(c, {}))
        return None

    def fold(n):
        if isinstance(n, Select):
            truth = constant_truth(n.cond)
            return None if truth is None else (n.if_true if truth else n.if_false)
        kids = children(n)
        if not kids or isinstance(n, BOOLEAN) or not all(isinstance(k, Const) for k in kids):
            return None
        return Const(evaluator.expr(n, {}))

    return map_body(body, fold)


def hoist_derived(kernels: list, functions: list) -> list:
    """Runtime mode: lift every maximal parameter-only subtree that is not a bare leaf into a
    derived constant (computed once when parameters are set). Returns (name, expr) pairs and
    rewrites the kernels in place to read them as Params named ``derived:<k>``."""
    derived: list = []
    keys: dict = {}
    pure = {f.name for f in functions}  # functions of their arguments only

    def param_only(n, memo):
        r = memo.get(id(n))
        if r is None:
            if isinstance(n, (Const, Param)):
                r = True
            elif isinstance(n, (Var, ArgRef)):
                r = False
            else:
                r = all(param_only(k, memo) for k in children(n)) and (
                    not isinstance(n, Call) or n.func in NATIVE or n.func in pure)
            memo[id(n)] = r
        return r

    def key(n):
        if isinstance(n, Const):
            return ("c", n.value.hex())
        if isinstance(n, Param):
            return ("p", n.name)
        return (type(n).__name__, getattr(n, "op", getattr(n, "func", "")),
                tuple(key(k) for k in children(n)))

    def rewrite(n, memo):
        if isinstance(n, Leaf):
            return n
        if param_only(n, memo):
            if isinstance(n, BOOLEAN):
                return n
            k = key(n)
            if k not in keys:
                keys[k] = f"derived:{len(derived)}"
                derived.append((keys[k], n))
            return Param(keys[k])
        kids = children(n)
        new = [rewrite(c, memo) for c in kids]
        return n if all(a is b for a, b in zip(kids, new)) else rebuild(n, new)

    for k in kernels:
        memo: dict = {}
        k.body = map_statements(k.body, lambda s, exprs, bodies: s.with_parts(
            tuple(rewrite(e, memo) for e in exprs), bodies))
    return derived

