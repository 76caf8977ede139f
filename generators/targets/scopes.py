"""Where each local is declared: the one analysis behind block-scoped languages.

C and Python declare locals for the whole function. C++ and Rust declare a local at its first
assignment (immutable when assigned once, mutable when reassigned), Java too where it can and
otherwise as a 0.0-initialised local in the innermost block holding every use, and the batch
runner's lanes keep a local as a per-lane scalar only when every use sits in one straight-line
run. All of them read ``placements``.
"""
from __future__ import annotations

from dataclasses import dataclass

from generators import ir
from generators.ir import Assign, Var
from generators.targets.printer import Printer, environment, header_lines, layout, wrap_comment


@dataclass(frozen=True)
class Placement:
    """Where a local lives: the innermost block holding all its uses, the first statement of
    that block touching it (``first_id`` is that statement's id), whether that statement is
    its own assignment (it can be declared there), whether it is reassigned, and whether all
    its uses are plain assignments of one straight-line run of that block."""
    name: str
    scope: tuple
    first_id: int
    inline: bool
    mutable: bool
    one_run: bool


def placements(body: list, result: ir.Expr | None = None) -> dict:
    """Placement of every local (every name the body assigns) of a body."""
    uses: dict = {}  # name -> [(statement path, "read" | "assign", statement)]

    def visit(block, prefix):
        for i, s in enumerate(block):
            path = prefix + (i,)
            exprs, bodies = ir.parts(s)
            for e in exprs:
                for name in ir.vars_read(e):
                    uses.setdefault(name, []).append((path, "read", s))
            if isinstance(s, Assign) and isinstance(s.target, Var):
                uses.setdefault(s.target.name, []).append((path, "assign", s))
            for b, inner in enumerate(bodies):
                visit(inner, path + (b,))

    visit(body, ())
    if result is not None:
        for name in ir.vars_read(result):
            uses.setdefault(name, []).append(((len(body),), "read", None))
    counts = ir.assignment_counts(body)
    return {name: _place(name, uses[name], n, body) for name, n in counts.items()}


def _place(name, occurrences, assignments, body) -> Placement:
    paths = [p for p, _, _ in occurrences]
    scope = paths[0][:-1]
    for p in paths[1:]:
        k = 0
        while k < min(len(scope), len(p) - 1) and scope[k] == p[k]:
            k += 1
        scope = scope[:k]
    scope = scope[:len(scope) - len(scope) % 2]  # a block: (statement, body) pairs
    level = len(scope)
    first = min(p[level] for p in paths)
    at_first = [(p, kind) for p, kind, _ in occurrences if p[level] == first]
    inline = (all(len(p) == level + 1 for p, _ in at_first)
              and [kind for _, kind in at_first] == ["assign"])
    block = _block(body, scope)
    last = max(p[level] for p in paths)
    one_run = (inline and all(len(p) == level + 1 for p in paths)
               and all(isinstance(s, Assign) for s in block[first:last + 1]))
    return Placement(name, scope, id(block[first]) if first < len(block) else 0, inline,
                     assignments > 1, one_run)


def _block(body, scope) -> list:
    for k in range(0, len(scope), 2):
        body = ir.parts(body[scope[k]])[1][scope[k + 1]]
    return body


class DeclaringPrinter(Printer):
    """A printer whose first assignment of a local declares it (mutable if reassigned)."""

    def declaration(self, name: str, mutable: bool) -> str:
        raise NotImplementedError

    def result(self, k: ir.Kernel) -> ir.Array:
        """The kernel's output array (these languages return it)."""
        return next(a for a in k.arrays if a.output)

    def body(self, body: list, arrays: list, level: int = 1, result=None, where="") -> str:
        places = placements(body, result)
        late = [p.name for p in places.values() if not p.inline]
        if late:
            raise ValueError(f"{where}: local {late[0]!r} is used before or outside the block "
                             "of its first assignment, so it cannot be declared there")
        self._declare = {p.first_id: p for p in places.values()}
        return super().body(body, arrays, level)

    def print_Assign(self, s, level):
        place = self._declare.get(id(s))
        if place is None or not isinstance(s.target, Var) or place.name != s.target.name:
            return super().print_Assign(s, level)
        target = self.declaration(self.var(s.target.name), place.mutable)
        return [self.indent * level + self.assign(target, self.expr(s.expr))]

    def count(self, count: ir.Expr) -> str:
        """A loop count as an integer literal: folded parameters make every count a constant."""
        if not (isinstance(count, ir.Const) and count.value.is_integer() and count.value >= 0):
            raise ValueError("loop counts must be whole-number constants (folded parameters)")
        return str(int(count.value))


def array_sizes(module) -> dict:
    """The size of every kernel array by name (the same name has one size in every kernel)."""
    return {a.name: a.size for k in module.kernels for a in k.arrays}


def render_folded(module, printer: DeclaringPrinter, target, templates, names) -> dict:
    """The named templates of a declare-at-first-assignment language (// comments), which
    exports folded parameters only."""
    if not module.folded:
        raise ValueError(f"the {target.name} target exports folded parameters only")
    env = environment(templates)
    ctx = dict(module=module, p=printer, header=wrap_comment(header_lines(module, target), "// "),
               natives=printer.natives_used(), sizes=array_sizes(module), wrap=wrap_comment,
               layout=layout(module))
    return {name: env.get_template(name + ".jinja").render(**ctx) for name in names}
