"""Java target: a final class eom6dof.Block (double[] state, the kernels as private static
methods) and a harness eom6dof.Harness; compiled with javac -Xlint:all -Werror (Java 17, whose
floating-point arithmetic is strict IEEE everywhere)."""
from __future__ import annotations

import subprocess
from pathlib import Path

from generators import ir
from generators.ir import Assign, Var
from generators.targets.printer import Printer, environment, header_lines, wrap_comment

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
        self._declare = _declarations(k.body)
        return self.body(k.body, k.arrays, 2)

    def function_body(self, f: ir.Function) -> str:
        self._declare = _declarations(f.body + [Assign(Var(" result"), f.result)], f.params)
        return self.body(f.body, [], 2)

    def statements(self, body, arrays, level=1, depth=0):
        lines, pad = [], self.indent * level
        for s in body:
            for name in self._declare["before"].get(id(s), ()):
                # first assigned inside a loop but read after it: Java wants a definite value
                lines.append(pad + f"double {self.var(name)} = 0.0;")
            if isinstance(s, Assign):
                line = self.assign(self.target(s.target), self.expr(s.expr, arrays))
                inline = isinstance(s.target, Var) and id(s) in self._declare["inline"]
                lines.append(pad + ("double " if inline else "") + line)
            else:
                lines.append(pad + self.loop_open(self.expr(s.count, arrays), depth))
                lines += self.statements(s.body, arrays, level + 1, depth + 1)
                lines.append(pad + self.loop_close())
        return lines


def _declarations(body: list, params=()) -> dict:
    """Where each local is declared: at its first assignment when every use lies in the same
    block after it (the usual Java style), else as a 0.0-initialised local before the
    statement of the enclosing block that first touches it."""
    uses: dict = {}  # name -> list of (path, order, statement id, top statement ids, is_assign)
    order = [0]

    def visit(b, path, tops):
        for s in b:
            here = tops + (id(s),)
            if isinstance(s, Assign):
                for n in _vars(s.expr):
                    uses.setdefault(n, []).append((path, order[0], here, False))
                order[0] += 1
                if isinstance(s.target, Var):
                    uses.setdefault(s.target.name, []).append((path, order[0], here, True))
                order[0] += 1
            else:
                for n in _vars(s.count):
                    uses.setdefault(n, []).append((path, order[0], here, False))
                order[0] += 1
                visit(s.body, path + (id(s),), here)

    visit(body, (), ())
    inline, before = set(), {}
    for name, occ in uses.items():
        if name in params or name == " result":
            continue
        paths = [p for p, *_ in occ]
        scope = paths[0]
        for p in paths[1:]:
            k = 0
            while k < min(len(scope), len(p)) and scope[k] == p[k]:
                k += 1
            scope = scope[:k]
        first = min(occ, key=lambda o: o[1])
        if first[3] and first[0] == scope:
            inline.add(first[2][-1])
        else:
            before.setdefault(first[2][len(scope)], []).append(name)
    return {"inline": inline, "before": before}


def _vars(e) -> list:
    return sorted({n.name for n in ir.walk_expr(e) if isinstance(n, Var)})


def render(module: ir.Module) -> dict:
    if not module.folded:
        raise ValueError("the java target prints folded parameters only")
    p = JavaPrinter(module)
    env = environment(TEMPLATES)
    kernels = {k.name: p.kernel_name(k) for k in module.kernels}
    ctx = dict(module=module, p=p, kernels=kernels, package=PACKAGE,
               natives=p.natives_used(), header=wrap_comment(header_lines(module, "java"), " * "))
    return {f"{PACKAGE}/{name}.java": env.get_template(f"{name}.java.jinja").render(**ctx)
            for name in ("Block", "Harness")}


def harness(folder: Path) -> list:
    folder = Path(folder)
    classes = folder / "classes"
    sources = [str(folder / PACKAGE / f"{n}.java") for n in ("Block", "Harness")]
    subprocess.run(JAVAC + ["-d", str(classes), *sources], check=True, capture_output=True,
                   text=True)
    # HotSpot leaves methods over 8000 bytecode bytes to the interpreter by default; the update
    # kernel (four inlined derivative evaluations per substep) is one of them.
    return ["java", "-cp", str(classes), f"{PACKAGE}.Harness"]
