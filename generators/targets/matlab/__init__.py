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
from generators.targets.printer import Printer, environment, header_lines, layout, wrap_comment
from generators.targets.target import Target

TEMPLATES = Path(__file__).parent / "templates"
PREFIX = "eom6dof_"
OCTAVE = ["octave-cli", "--norc", "--quiet", "--no-window-system"]


class MatlabPrinter(Printer):
    indent = "    "
    comparison = dict(Printer.comparison, **{"!=": "~="})
    logic_ops = {"and": "&&", "or": "||", "not": "~"}
    natives = {"sqrt": "sqrt", "abs": "abs"}
    lowers_selects = lowers_minmax = True
    temporary_prefix = "pick"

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

    def print_If(self, s, level):
        """if / elseif / else / end: an else arm that is only another If continues the chain."""
        pad = self.indent * level
        lines = [f"{pad}if {self.expr(s.cond)}"] + self.nested(s.then, level)
        tail = s.otherwise
        while len(tail) == 1 and isinstance(tail[0], ir.If):
            lines += [f"{pad}elseif {self.expr(tail[0].cond)}"] + self.nested(tail[0].then, level)
            tail = tail[0].otherwise
        if tail:
            lines += [f"{pad}else"] + self.nested(tail, level)
        return lines + [f"{pad}end"]

    def kernel_body(self, k: ir.Kernel) -> str:
        self.temporaries = []
        return "\n".join(self.lines(k.body, k.arrays, 1, k.locals))

    def function_body(self, f: ir.Function, result: str) -> str:
        self.temporaries = []
        return "\n".join(self.function_lines(f, result, 1))


def render(module: ir.Module) -> dict:
    if not module.folded:
        raise ValueError("the matlab target prints folded parameters only")
    p = MatlabPrinter(module)
    env = environment(TEMPLATES)
    kernels = {k.name: k for k in module.kernels}
    header = wrap_comment(header_lines(module, TARGET), "% ")
    files = {}
    for f in module.functions:
        result = next(n for n in ("result", "result_", "result__") if n not in f.locals)
        files[p.function_name(f.name) + ".m"] = env.get_template("function.m.jinja").render(
            p=p, f=f, result=result, header=header)
    sizes = module.interface.sizes
    for name in ("init", "inputs", "outputs", "derivatives", "update", "harness", "layout"):
        files[PREFIX + name + ".m"] = env.get_template(name + ".m.jinja").render(
            p=p, k=kernels, header=header, prefix=PREFIX, sizes=sizes, layout=layout(module))
    files["run_" + PREFIX + "harness.m"] = env.get_template("run_harness.m.jinja").render(
        header=header, prefix=PREFIX, sizes=sizes)
    return files


def harness(folder: Path) -> list:
    folder = Path(folder)
    return OCTAVE + ["--path", str(folder), str(folder / f"run_{PREFIX}harness.m")]


TARGET = Target(
    "matlab", "MATLAB / GNU Octave", "software",
    "MATLAB and GNU Octave compute scalars in IEEE doubles rounded as written; nothing to set.",
    "eom6dof_init.m, _outputs.m, _update.m, _derivatives.m, one file per function, the harness",
    render, harness, samples=200)  # Octave interprets: a shorter, still real, stretch
