"""Java target: a final class eom6dof.Block (double[] state, the kernels as private static
methods) and a harness eom6dof.Harness; compiled with javac -Xlint:all -Werror (Java 17, whose
floating-point arithmetic is strict IEEE everywhere)."""
from __future__ import annotations

import subprocess
from pathlib import Path

from generators import ir
from generators.ir import Var
from generators.targets.printer import Printer, environment, header_lines, layout, wrap_comment
from generators.targets.scopes import placements
from generators.targets.target import Target

TEMPLATES = Path(__file__).parent / "templates"
PACKAGE = "eom6dof"
JAVAC = ["javac", "-Xlint:all", "-Werror", "--release", "17", "-encoding", "UTF-8"]


def camel(name: str) -> str:
    head, *rest = name.split("_")
    return head + "".join(w[:1].upper() + w[1:] for w in rest)


class JavaPrinter(Printer):
    # Math.sqrt and Math.abs are exact IEEE operations; min/max are printed as the IR's
    # "a < b ? a : b" (Math.min differs on signed zeros and NaN).
    natives = {"sqrt": "Math.sqrt", "abs": "Math.abs", "min": "min", "max": "max"}

    def function_name(self, name: str) -> str:
        return camel(name)

    def kernel_name(self, k: ir.Kernel) -> str:
        return camel(k.name) + "Kernel"

    def signature(self, k: ir.Kernel) -> str:
        args = ", ".join(f"double {a.name}" if a.scalar else f"double[] {a.name}"
                         for a in k.arrays)
        return f"private static void {self.kernel_name(k)}({args})"

    def logic(self, op, args):
        if op == "not":  # "!" binds tighter than a comparison
            return f"!({args[0]})"
        return super().logic(op, args)

    def loop_open(self, count: str, depth: int) -> str:
        # the count is evaluated once, as the IR says
        i, n = f"i{depth}", f"n{depth}"
        return f"for (long {i} = 0, {n} = (long) ({count}); {i} < {n}; ++{i}) {{"

    # ------------------------------------------------------------ declarations
    def kernel_body(self, k: ir.Kernel) -> str:
        self._placements(placements(k.body))
        return self.body(k.body, k.arrays, 2)

    def function_body(self, f: ir.Function) -> str:
        self._placements(placements(f.body, f.result))
        return self.body(f.body, [], 2)

    def _placements(self, places: dict):
        """Each local is declared at its first assignment where every use follows it in the
        same block (the usual Java style), else as a 0.0-initialised local before the
        statement of the innermost block holding every use that first touches it (Java wants
        a definite value)."""
        self._inline = {p.first_id for p in places.values() if p.inline}
        self._before: dict = {}
        for p in places.values():
            if not p.inline:
                self._before.setdefault(p.first_id, []).append(p.name)

    def prologue(self, s, level):
        return [f"{self.indent * level}double {self.var(n)} = 0.0;"
                for n in sorted(self._before.get(id(s), ()))]

    def print_Assign(self, s, level):
        line = self.assign(self.target(s.target), self.expr(s.expr))
        inline = isinstance(s.target, Var) and id(s) in self._inline
        return [self.indent * level + ("double " if inline else "") + line]


def render(module: ir.Module) -> dict:
    if not module.folded:
        raise ValueError("the java target prints folded parameters only")
    p = JavaPrinter(module)
    env = environment(TEMPLATES)
    kernels = {k.name: p.kernel_name(k) for k in module.kernels}
    ctx = dict(module=module, p=p, kernels=kernels, package=PACKAGE, sizes=module.interface.sizes,
               layout=layout(module),
               natives=p.natives_used(), header=wrap_comment(header_lines(module, TARGET), " * "))
    return {f"{PACKAGE}/{name}.java": env.get_template(f"{name}.java.jinja").render(**ctx)
            for name in ("Block", "Harness")}


def harness(folder: Path) -> list:
    folder = Path(folder)
    classes = folder / "classes"
    sources = [str(folder / PACKAGE / f"{n}.java") for n in ("Block", "Harness")]
    subprocess.run(JAVAC + ["-d", str(classes), *sources], check=True, capture_output=True,
                   text=True)
    return ["java", "-cp", str(classes), f"{PACKAGE}.Harness"]


TARGET = Target(
    "java", "Java 17", "software",
    "Java 17 arithmetic is strict IEEE 754 (no FMA contraction, no extended precision); "
    "nothing to set.", "eom6dof/Block.java, eom6dof/Harness.java", render, harness)
