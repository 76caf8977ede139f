"""VHDL-2008 target: eom_core.vhd, one entity with Q16.16 ports computing in real.

The IR's Functions become ``function ... return real``; the outputs and update kernels are
inlined into the one clocked process, their array elements printed as variables ``x_3``,
``u_0``, ``y_12``, ``x_next_4``. VHDL's quirks live here:

* no conditional expression: each Select becomes an ``if`` assigning a variable, so only the
  chosen branch is evaluated (GHDL stops on a real division by zero or an overflow, and an
  unchosen branch may divide by zero);
* a sign may only start an expression: negations are parenthesised as operands;
* a real literal needs a decimal point; identifiers may not end in ``_``;
* ``sqrt`` is the C library's, bound through GHDL's VHPIDIRECT (``ieee.math_real.sqrt`` is not
  correctly rounded in GHDL: 1 ulp off on about a quarter of inputs); the function body, which
  calls ``math_real.sqrt``, is what a simulator without VHPIDIRECT runs.
"""
from __future__ import annotations

import re
from pathlib import Path

from generators import ir
from generators.targets.printer import PREC, Printer, environment
from generators.targets import hdl_ports as interface
from generators.targets.target import Target
from generators.targets.verilog import array_sizes

TEMPLATES = Path(__file__).parent / "templates"
IDENTIFIER = re.compile(r"^[A-Za-z](_?[A-Za-z0-9])*$")


class VhdlPrinter(Printer):
    comparison = {"<": "<", "<=": "<=", ">": ">", ">=": ">=", "==": "=", "!=": "/="}
    logic_ops = {"and": "and", "or": "or", "not": "not "}
    natives = {"sqrt": "eom_sqrt", "abs": "abs", "min": "eom_min", "max": "eom_max"}
    lowers_selects = True

    def var(self, name: str) -> str:
        name = super().var(name)
        name = name + "v" if name.endswith("_") else name
        if not IDENTIFIER.match(name):
            raise ValueError(f"local {name!r} is not a VHDL identifier")
        return name

    def arg(self, array, ref):
        if array is not None and array.scalar:
            return "T_SAMPLE"  # the sample length T is the core's fixed period
        return f"{ref.array}_{ref.index}"

    def literal(self, v: float) -> str:
        text = ir.literal(v)
        mantissa, _, exponent = text.partition("e")
        if "." not in mantissa:
            mantissa += ".0"
        return mantissa + ("e" + exponent if exponent else "")

    def _expr(self, e):
        text, prec = super()._expr(e)
        # "a * -b" and "a - -b" are not VHDL: a signed operand must be parenthesised
        return text, PREC["+"] if text.startswith("-") else prec

    def logic(self, op, args):
        if op == "not":
            return f"not ({args[0]})"
        return super().logic(op, args)

    def assign(self, target, value):
        return f"{target} := {value};"

    def loop_open(self, count, depth):
        return f"for i{depth} in 1 to integer({count}) loop"

    def loop_close(self):
        return "end loop;"

    def if_lines(self, cond):
        return f"if {cond} then", "else", "end if;"

    # ------------------------------------------------------------ what the template needs
    def kernel(self, name: str) -> ir.Kernel:
        return self.module.kernel(name)

    def initial_state(self) -> list:
        return [self.literal(s.expr.value) for s in self.kernel("initialize").body]

    def function(self, f: ir.Function) -> dict:
        """Lowered body, result and variables of a Function."""
        self.temporaries = []
        result = "result"
        body = "\n".join(self.function_lines(f, result, 2))
        names = [self.var(n) for n in f.locals + self.temporaries + [result]]
        interface.check_unique(names + list(f.params) + [self.function_name(f.name)])
        return dict(body=body, result=result, variables=names)

    def sample(self) -> dict:
        """The lowered outputs and update kernels and every variable of the clocked process."""
        self.temporaries = []
        outputs, update = self.kernel("outputs"), self.kernel("update")
        out_body = self.body(outputs.body, outputs.arrays, 4)
        up_body = self.body(update.body, update.arrays, 4)
        names = []
        for n in outputs.locals + update.locals + self.temporaries:
            if self.var(n) not in names:
                names.append(self.var(n))
        arrays = [f"{a}_{i}" for a, n in array_sizes(self.module) for i in range(n)]
        ports = [p.name for group in interface.ports(self.module) for p in group]
        interface.check_unique(arrays + names + ports
                               + ["clk", "rst", "start", "done", "T_SAMPLE", "sample", "DEBUG",
                                  "debug_file", "debug_line", "debug_open"])
        return dict(outputs=out_body, integrate=up_body, variables=names)


LAYOUT = ("Each port of n > 1 elements is a q16_16_vector(0 to n-1) (package eom_core_pkg, in "
          "this file; q16_16 is signed(31 downto 0)): element k (0-based, row-major for the 3x3 "
          "matrices) is PORT(k), e.g. DCM_bi[2,3] is DCM_bi(5); m_dot and Fuel are q16_16.")


def render(module) -> dict:
    if not module.folded:
        raise ValueError("the vhdl target prints folded parameters only")
    p = VhdlPrinter(module)
    env = environment(TEMPLATES)
    inputs, outputs = interface.ports(module)
    ctx = dict(module=module, p=p, inputs=inputs, outputs=outputs, sizes=module.interface.sizes,
               period=p.literal(interface.sample_period(module)), natives=p.natives_used(),
               header=interface.header(module, TARGET, "-- ", LAYOUT))
    return {"eom_core.vhd": env.get_template("eom_core.vhd.jinja").render(**ctx)}


TARGET = Target("vhdl", "VHDL-2008", "hdl", interface.CAVEAT,
                "eom_core.vhd (entity eom_core, package eom_core_pkg)", render,
                harness=interface.HARNESS, suffix="vhd", printer=VhdlPrinter,
                simulators=("ghdl",))
