"""Verilog-2005 target: eom_core.v, one module with Q16.16 ports computing in real.

The IR's Functions become ``function real``; the outputs and update kernels are inlined into the
one clocked process (Verilog functions cannot take arrays), their array elements printed as
scalars ``x_3``, ``u_0``, ``y_12``, ``x_next_4``.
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

    def check_names(self):
        arrays = [f"{a}_{i}" for a, n in array_sizes(self.module) for i in range(n)]
        ports = [p.name for group in interface.ports(self.module) for p in group]
        interface.check_unique(arrays + ports + self.sample_locals()
                               + self.loop_vars(self.kernel("update").body)
                               + ["clk", "rst", "start", "done", "T_SAMPLE"])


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
