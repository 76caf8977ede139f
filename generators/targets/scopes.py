"""Where each local is declared, for languages with block-scoped, declare-once locals.

C and Python declare locals for the whole function; C++ and Rust declare a local at its first
assignment: immutable (``const double``, ``let``) when it is assigned once, mutable (``double``,
``let mut``) when it is reassigned (loop-carried). That needs every later use of the local to sit
after its first assignment, in the same block or in blocks nested there; the model's kernels are
written that way, and a body that is not is refused with a clear message.
"""
from __future__ import annotations

from generators import ir
from generators.ir import Assign, Var
from generators.targets.printer import Printer


def _vars_read(e: ir.Expr) -> set:
    return {n.name for n in ir.walk_expr(e) if isinstance(n, Var)}


def reassigned(body: list, result: ir.Expr | None = None, where: str = "") -> frozenset:
    """The locals assigned more than once; raises ValueError when a local cannot be declared
    at its first assignment."""
    first, count, uses = {}, {}, {}

    def visit(block, prefix):
        for i, s in enumerate(block):
            path = prefix + (i,)
            if isinstance(s, Assign):
                for name in _vars_read(s.expr):
                    uses.setdefault(name, []).append((path, "read"))
                if isinstance(s.target, Var):
                    name = s.target.name
                    first.setdefault(name, path)
                    count[name] = count.get(name, 0) + 1
                    uses.setdefault(name, []).append((path, "assign"))
            else:
                for name in _vars_read(s.count):
                    uses.setdefault(name, []).append((path, "read"))
                visit(s.body, path)

    visit(body, ())
    if result is not None:
        for name in _vars_read(result):
            uses.setdefault(name, []).append(((len(body),), "read"))
    for name, p0 in first.items():
        block, k = p0[:-1], p0[-1]
        for path, kind in uses[name]:
            inside = len(path) > len(block) and path[:len(block)] == block
            if not inside or path[len(block)] < k or (path[len(block)] == k and kind == "read"):
                raise ValueError(f"{where}: local {name!r} is used before or outside the block "
                                 "of its first assignment, so it cannot be declared there")
    return frozenset(n for n, c in count.items() if c > 1)


class DeclaringPrinter(Printer):
    """A printer whose first assignment of a local declares it (mutable if reassigned)."""

    def declaration(self, name: str, mutable: bool) -> str:
        raise NotImplementedError

    def result(self, k: ir.Kernel) -> ir.Array:
        """The kernel's output array (these languages return it)."""
        return next(a for a in k.arrays if a.output)

    def body(self, body: list, arrays: list, level: int = 1, result=None, where="") -> str:
        self._mutable = reassigned(body, result, where)
        self._declared = set()
        return super().body(body, arrays, level)

    def target(self, t) -> str:
        if isinstance(t, Var) and t.name not in self._declared:
            self._declared.add(t.name)
            return self.declaration(self.var(t.name), t.name in self._mutable)
        return super().target(t)

    def loop_count(self, count: ir.Expr) -> str:
        """A loop count as an integer literal: folded parameters make every count a constant."""
        if not (isinstance(count, ir.Const) and count.value.is_integer() and count.value >= 0):
            raise ValueError("loop counts must be whole-number constants (folded parameters)")
        return str(int(count.value))


def array_sizes(module) -> dict:
    """The size of every kernel array by name (the same name has one size in every kernel)."""
    return {a.name: a.size for k in module.kernels for a in k.arrays}


def render_folded(module, printer: DeclaringPrinter, target: str, templates, names) -> dict:
    """The named templates of a declare-at-first-assignment language (// comments), which
    exports folded parameters only."""
    from generators.targets.printer import environment, header_lines, wrap_comment
    if not module.folded:
        raise ValueError(f"the {target} target exports folded parameters only")
    env = environment(templates)
    ctx = dict(module=module, p=printer, header=wrap_comment(header_lines(module, target), "// "),
               natives=printer.natives_used(), sizes=array_sizes(module), wrap=wrap_comment)
    return {name: env.get_template(name + ".jinja").render(**ctx) for name in names}
