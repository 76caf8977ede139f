"""MATLAB target: function files over a struct state, for MATLAB and GNU Octave alike.

``block = eom6dof_init()``, ``y = eom6dof_outputs(block, u)``, ``block = eom6dof_update(block,
u, T)`` and ``xdot = eom6dof_derivatives(block, u)``; one file per scalar function
(``eom6dof_sin.m`` ...). MATLAB has no conditional expression, so every select (and min/max,
whose IR meaning ``a < b ? a : b`` differs from MATLAB's min on signed zeros and NaN) is printed
as an if/else statement assigning a temporary: only the chosen branch is evaluated, as in C.
"""
from __future__ import annotations

from pathlib import Path

from generators import ir
from generators.ir import Assign, Call, Compare, Const, Select, Var
from generators.targets.printer import PREC, Printer, environment, header_lines, wrap_comment

TEMPLATES = Path(__file__).parent / "templates"
PREFIX = "eom6dof_"
OCTAVE = ["octave-cli", "--norc", "--quiet", "--no-window-system"]


class MatlabPrinter(Printer):
    indent = "    "
    comparison = dict(Printer.comparison, **{"!=": "~="})
    logic_ops = {"and": "&&", "or": "||", "not": "~"}
    natives = {"sqrt": "sqrt", "abs": "abs"}

    def function_name(self, name: str) -> str:
        return PREFIX + name

    def arg(self, array, ref) -> str:
        if array is not None and array.scalar:
            return ref.array
        return f"{ref.array}({ref.index + 1})"

    def logic(self, op, args):
        if op == "not":
            return f"~({args[0]})"
        return super().logic(op, args)

    def loop_open(self, count: str, depth: int) -> str:
        return f"for i{depth} = 1:{count}"

    def loop_close(self) -> str:
        return "end"

    # ------------------------------------------------------------ selects as statements
    def begin(self, taken) -> None:
        """Start a kernel or function body whose names (locals, arguments) are ``taken``."""
        self._taken = {n.lower() for n in taken}
        self._count = 0
        self._pending: list = []

    def temporary(self) -> str:
        while True:
            self._count += 1
            name = f"pick{self._count}"
            if name not in self._taken:
                return name

    def _expr(self, e) -> tuple:
        if self._choice(e):
            name = self.temporary()
            self._pending += self._select_lines(name, e)
            return name, PREC["atom"]
        return super()._expr(e)

    @staticmethod
    def _choice(e) -> bool:
        return isinstance(e, Select) or (isinstance(e, Call) and e.func in ("min", "max"))

    def _as_select(self, e) -> Select:
        if isinstance(e, Select):
            return e
        a, b = (self._operand(x) for x in e.args)
        return Select(Compare("<" if e.func == "min" else ">", a, b), a, b)

    def _operand(self, e):
        """An argument of min/max as a name or a literal (it is used twice)."""
        if isinstance(e, (Var, Const)):
            return e
        name = self.temporary()
        self._pending.append(self.assign(name, self._expr(e)[0]))
        return Var(name)

    def _branch(self, name: str, e) -> list:
        """The statements assigning ``name = e`` inside one arm of an if."""
        outer, self._pending = self._pending, []
        if self._choice(e):
            lines = self._select_lines(name, e)
        else:
            text = self._expr(e)[0]
            lines = self._pending + [self.assign(name, text)]
        self._pending = outer
        return [self.indent + line for line in lines]

    def _select_lines(self, name: str, e) -> list:
        """``name = e`` for a select (or min/max) as if/elseif/else: only the chosen arm is
        evaluated; the statements the conditions need come first."""
        sel = self._as_select(e)
        lines = [f"if {self._expr(sel.cond)[0]}"]
        while True:
            lines += self._branch(name, sel.if_true)
            nxt = sel.if_false
            if isinstance(nxt, Select):
                outer, self._pending = self._pending, []
                cond = self._expr(nxt.cond)[0]
                needs, self._pending = self._pending, outer
                if not needs:
                    lines.append(f"elseif {cond}")
                    sel = nxt
                    continue
            return lines + ["else"] + self._branch(name, nxt) + ["end"]

    def lowered(self, e, arrays) -> tuple:
        """(statements computing the selects of e, the text of e over their temporaries)."""
        self._pending = []
        text = self.expr(e, arrays)
        return self._pending, text

    def statements(self, body, arrays, level=1, depth=0):
        lines, pad = [], self.indent * level
        for s in body:
            if isinstance(s, Assign) and self._choice(s.expr):
                self._arrays, self._pending = arrays, []
                chosen = self._select_lines(self.target(s.target), s.expr)
                lines += [pad + line for line in self._pending + chosen]
            elif isinstance(s, Assign):
                pending, text = self.lowered(s.expr, arrays)
                lines += [pad + line for line in pending]
                lines.append(pad + self.assign(self.target(s.target), text))
            else:
                pending, count = self.lowered(s.count, arrays)
                lines += [pad + line for line in pending]
                lines.append(pad + self.loop_open(count, depth))
                lines += self.statements(s.body, arrays, level + 1, depth + 1)
                lines.append(pad + self.loop_close())
        return lines

    def kernel_body(self, k: ir.Kernel) -> str:
        self.begin(list(k.locals) + [a.name for a in k.arrays])
        return self.body(k.body, k.arrays, 1)

    def function_body(self, f: ir.Function, result: str) -> str:
        self.begin(list(f.locals) + list(f.params) + [result])
        lines = self.statements(f.body + [Assign(Var(result), f.result)], {}, 1)
        return "\n".join(lines)


def render(module: ir.Module) -> dict:
    if not module.folded:
        raise ValueError("the matlab target prints folded parameters only")
    p = MatlabPrinter(module)
    env = environment(TEMPLATES)
    kernels = {k.name: k for k in module.kernels}
    header = wrap_comment(header_lines(module, "matlab"), "% ")
    files = {}
    for f in module.functions:
        result = next(n for n in ("result", "result_", "result__") if n not in f.locals)
        files[p.function_name(f.name) + ".m"] = env.get_template("function.m.jinja").render(
            p=p, f=f, result=result, header=header)
    for name in ("init", "inputs", "outputs", "derivatives", "update", "harness"):
        files[PREFIX + name + ".m"] = env.get_template(name + ".m.jinja").render(
            p=p, k=kernels, header=header, prefix=PREFIX)
    files["run_" + PREFIX + "harness.m"] = env.get_template("run_harness.m.jinja").render(
        header=header, prefix=PREFIX)
    return files


def harness(folder: Path) -> list:
    folder = Path(folder)
    return OCTAVE + ["--path", str(folder), str(folder / f"run_{PREFIX}harness.m")]
