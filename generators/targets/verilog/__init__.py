"""Verilog-2005 target: eom_core.v, one module with Q16.16 ports computing in real.

The IR's Functions become ``function real``; the outputs and update kernels are inlined into the
one clocked process (Verilog functions cannot take arrays), their array elements printed as
scalars ``x_3``, ``u_0``, ``y_12``, ``x_next_4``.

One operation per statement: every operand that is not a variable or a constant is first
assigned to a temporary (``op1 = k * u_6; y_2 = op1 * x_3;``). Verilator reassociates nested real
products whatever the parentheses (``(k * u_6) * x_3`` becomes ``k * (u_6 * x_3)`` in its C++,
even at -O0), which changes the doubles; a named temporary it evaluates as written. The
temporaries of one statement are op1, op2, ...; the next statement reuses them.
"""
from __future__ import annotations

from pathlib import Path

from generators import ir
from generators.targets.printer import Printer, environment
from generators.targets import hdl_ports as interface
from generators.targets.target import Target

TEMPLATES = Path(__file__).parent / "templates"


class VerilogPrinter(Printer):
    natives = {"sqrt": "$sqrt", "abs": "eom_abs", "min": "eom_min", "max": "eom_max"}
    net, reg, clocked = "wire", "reg", "always @(posedge clk)"

    # ------------------------------------------------------------ ports: flattened buses
    def bus(self, port) -> str:
        return f"[{interface.WIDTH * port.size - 1}:0]"

    def element(self, port, k: int) -> str:
        if port.size == 1:
            return port.name
        return f"{port.name}[{interface.WIDTH * k + interface.WIDTH - 1}:{interface.WIDTH * k}]"

    def signed_element(self, port, k: int) -> str:
        return f"$signed({self.element(port, k)})"

    def zero(self, port) -> str:
        return f"{{{interface.WIDTH * port.size}{{1'b0}}}}"

    def arg(self, array, ref):
        if array is not None and array.scalar:
            return "T_SAMPLE"  # the sample length T is the core's fixed period
        return f"{ref.array}_{ref.index}"

    def loop_open(self, count, depth):
        i = f"i{depth}"
        return f"for ({i} = 0; {i} < $rtoi({count}); {i} = {i} + 1) begin"

    def loop_close(self):
        return "end"

    # ------------------------------------------------------------ one operation per statement
    temporary_prefix = "op"

    def operand(self, e, pre: list) -> str:
        """An operand as a variable, a constant or a negated one; anything else becomes the
        next temporary of the statement, its operation appended to pre."""
        if isinstance(e, ir.Leaf) or (isinstance(e, ir.Neg) and isinstance(e.operand, ir.Leaf)):
            return self._expr(e)[0]
        text = self.operation(e, pre)
        name = self._fresh()
        pre.append((name, text))
        return name

    def operation(self, e, pre: list) -> str:
        """e as one operation on operands (its nested operations appended to pre)."""
        if isinstance(e, ir.Leaf):
            return self._expr(e)[0]
        if isinstance(e, ir.BinOp):
            return self.binop(e.op, self.operand(e.left, pre), self.operand(e.right, pre))
        if isinstance(e, ir.Neg):
            a = self.operand(e.operand, pre)
            return self.negate(f"({a})" if a.startswith("-") else a)
        if isinstance(e, ir.Call):
            return self.call(e.func, [self.operand(a, pre) for a in e.args])
        if isinstance(e, ir.Compare):
            return (f"{self.operand(e.left, pre)} {self.comparison[e.op]} "
                    f"{self.operand(e.right, pre)}")
        if isinstance(e, ir.Logic):
            return self.logic(e.op, [f"({self.operation(o, pre)})" for o in e.operands])
        if isinstance(e, ir.Select):
            # both branches are computed (a real division by zero does not stop a Verilog
            # simulator); the chosen one is the value, as written
            return self.select(self.operation(e.cond, pre), self.operand(e.if_true, pre),
                               self.operand(e.if_false, pre))
        raise TypeError(f"{type(self).__name__} cannot print {type(e).__name__}")

    def split(self, e, level: int) -> tuple:
        """(lines computing e's nested operations, e as one operation)."""
        pre = []
        self._fresh = ir.fresh_names(self.temporary_prefix, self._taken)
        text = self.operation(e, pre)
        pad = self.indent * level
        for name, _ in pre:
            if name not in self._temporaries:
                self._temporaries.append(name)
        return [pad + self.assign(n, v) for n, v in pre], text

    def print_Assign(self, s, level):
        lines, value = self.split(s.expr, level)
        return lines + [self.indent * level + self.assign(self.target(s.target), value)]

    def print_If(self, s, level):
        lines, cond = self.split(s.cond, level)
        opening, otherwise, closing = self.if_lines(cond)
        pad = self.indent * level
        lines += [pad + opening] + self.nested(s.then, level)
        if s.otherwise:
            lines += [pad + otherwise] + self.nested(s.otherwise, level)
        return lines + [pad + closing]

    def print_Loop(self, s, level):
        lines, count = self.split(s.count, level)
        pad = self.indent * level
        lines += [pad + self.loop_open(count, self._depth)]
        lines += self.nested(s.body, level, loop=True)
        return lines + [pad + self.loop_close()]

    def scope(self, taken) -> None:
        """Start a scope (a function, or the clocked process): its temporaries avoid taken."""
        self._taken = set(taken)
        self._temporaries = []

    def function(self, f: ir.Function) -> dict:
        """Body (the result assigned to the function's name), variables of a Function."""
        local = [self.var(v) for v in f.locals]
        self.scope(local + list(f.params) + [self.function_name(f.name)]
                   + self.loop_vars(f.body))
        name = self.function_name(f.name)
        body = self.lines(f.body + [ir.Assign(ir.Var(name), f.result)], [], 3)
        interface.check_unique(local + self._temporaries + list(f.params) + [name])
        return dict(body="\n".join(body), variables=local + self._temporaries)

    def sample(self) -> dict:
        """The outputs and update kernels' lines and their temporaries."""
        self.scope(self.scope_names())
        outputs, update = self.kernel("outputs"), self.kernel("update")
        out = self.body(outputs.body, outputs.arrays, 3)
        integrate = self.body(update.body, update.arrays, 3)
        interface.check_unique(self.scope_names() + self._temporaries)
        return dict(outputs=out, integrate=integrate, temporaries=self._temporaries)

    # ------------------------------------------------------------ what the template needs
    def kernel(self, name: str) -> ir.Kernel:
        return self.module.kernel(name)

    def initial_state(self) -> list:
        """The folded initialize kernel: the literal of each state element."""
        init = self.kernel("initialize")
        return [self.literal(s.expr.value) for s in init.body]

    def sample_locals(self) -> list:
        """Locals of the outputs and update kernels (one declaration each, shared in order)."""
        names = []
        for k in (self.kernel("outputs"), self.kernel("update")):
            names += [n for n in k.locals if n not in names]
        return [self.var(n) for n in names]

    def loop_vars(self, body: list) -> list:
        return [f"i{d}" for d in range(ir.loop_depth(body))]

    def scope_names(self) -> list:
        """Every name of the clocked process's scope but the temporaries."""
        arrays = [f"{a}_{i}" for a, n in array_sizes(self.module) for i in range(n)]
        ports = [p.name for group in interface.ports(self.module) for p in group]
        return (arrays + ports + self.sample_locals() + self.loop_vars(self.kernel("update").body)
                + ["clk", "rst", "start", "done", "T_SAMPLE", "DEBUG", "debug_fd", "debug_path"])

    def check_names(self):
        interface.check_unique(self.scope_names())


def array_sizes(module) -> list:
    """(array, elements) of the arrays the one clocked process holds as scalars."""
    sizes = module.interface.sizes
    return [("x", sizes["x"]), ("u", sizes["u"]), ("y", sizes["y"]), ("x_next", sizes["x"])]


def context(module, printer: VerilogPrinter, target, layout: str) -> dict:
    if not module.folded:
        raise ValueError(f"the {target.name} target prints folded parameters only")
    printer.check_names()
    inputs, outputs = interface.ports(module)
    return dict(module=module, p=printer, inputs=inputs, outputs=outputs,
                sizes=module.interface.sizes, period=ir.literal(interface.sample_period(module)),
                natives=printer.natives_used(), header=interface.header(module, target, "// ",
                                                                          layout))


LAYOUT = ("Verilog-2005 has no array ports: each port is a flattened bus of 32-bit elements, "
          "element k (0-based, row-major for the 3x3 matrices) at bits [32*k+31 : 32*k], e.g. "
          "DCM_bi[2,3] (k = 5) is DCM_bi[191:160].")


def render(module) -> dict:
    env = environment(TEMPLATES)
    ctx = context(module, VerilogPrinter(module), TARGET, LAYOUT)
    return {"eom_core.v": env.get_template("eom_core.v.jinja").render(**ctx)}


TARGET = Target("verilog", "Verilog-2005", "hdl", interface.CAVEAT, "eom_core.v (module eom_core)",
                render, harness=interface.HARNESS, suffix="v", printer=VerilogPrinter,
                simulators=("iverilog",))
