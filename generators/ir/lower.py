"""Select lowering, for the languages without a conditional expression (MATLAB, Structured
Text, VHDL): every Select becomes an If assigning a variable, so only the chosen branch is
evaluated, as in C (an unchosen branch may divide by zero or take the root of a negative).

``min``/``max`` can be lowered too (MATLAB's own min differs from the IR's ``a < b ? a : b``
on signed zeros and NaN): each becomes the select it means, its operands bound once.
"""
from __future__ import annotations

from generators.ir.nodes import Assign, Call, Compare, Expr, If, Leaf, Select, Var
from generators.ir.walk import children, map_statements, rebuild


class SelectLowering:
    """Lowers bodies of one kernel or function; fresh() names each new variable."""

    def __init__(self, fresh, minmax: bool = False):
        self.fresh, self.minmax = fresh, minmax
        self.temporaries: list = []

    def body(self, body: list) -> list:
        def lower(s, exprs, bodies):
            before: list = []
            if isinstance(s, Assign):
                lowered = self.assign(s.target, s.expr, before)
            else:
                lowered = [s.with_parts(tuple(self.expr(e, before) for e in exprs), bodies)]
            return before + lowered
        return map_statements(body, lower)

    def function(self, f, result: str) -> list:
        """A function's body with its result assigned to the variable ``result``."""
        return self.body(f.body + [Assign(Var(result), f.result)])

    def assign(self, target, e: Expr, before: list) -> list:
        """target = e, a Select at the top becoming If directly (no temporary)."""
        e = self._as_select(e, before)
        if not isinstance(e, Select):
            return [Assign(target, self.expr(e, before))]
        cond = self.expr(e.cond, before)
        return [If(cond, self._branch(target, e.if_true), self._branch(target, e.if_false))]

    def _branch(self, target, e) -> list:
        inside: list = []
        lowered = self.assign(target, e, inside)
        return inside + lowered

    def expr(self, e: Expr, before: list) -> Expr:
        e = self._as_select(e, before)
        if isinstance(e, Select):
            temp = self.temporary()
            lowered = self.assign(temp, e, before)
            before.extend(lowered)
            return temp
        kids = children(e)
        new = [self.expr(k, before) for k in kids]
        return e if all(a is b for a, b in zip(kids, new)) else rebuild(e, new)

    def temporary(self) -> Var:
        v = Var(self.fresh())
        self.temporaries.append(v.name)
        return v

    def _as_select(self, e, before):
        if not (self.minmax and isinstance(e, Call) and e.func in ("min", "max")):
            return e
        a, b = (self._operand(x, before) for x in e.args)
        return Select(Compare("<" if e.func == "min" else ">", a, b), a, b)

    def _operand(self, e, before):
        """An operand used twice, as a name or a literal."""
        if isinstance(e, Leaf):
            return e
        temp = self.temporary()
        lowered = self.assign(temp, e, before)
        before.extend(lowered)
        return temp


