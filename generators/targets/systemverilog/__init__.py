"""SystemVerilog target: eom_core.sv, the Verilog core with packed-array Q16.16 ports.

Same printer as Verilog (functions ``function real``, kernels inlined into the one clocked process);
only the port shapes differ: a port of n elements is ``logic signed [n-1:0][31:0]``, element k
is ``PORT[k]``. Runs under Icarus Verilog (-g2012) and Verilator (--binary --timing).
"""
from __future__ import annotations

from pathlib import Path

import jinja2

from generators.targets.printer import environment
from generators.targets.verilog import TEMPLATES as VERILOG_TEMPLATES, VerilogPrinter, context
from generators.targets import hdl_ports as interface
from generators.targets.target import Target

TEMPLATES = Path(__file__).parent / "templates"

LAYOUT = ("Each port of n elements is a packed array logic signed [n-1:0][31:0]: element k "
          "(0-based, row-major for the 3x3 matrices) is PORT[k] (read it with $signed), e.g. "
          "DCM_bi[2,3] is DCM_bi[5]; m_dot and Fuel are logic signed [31:0].")


class SystemVerilogPrinter(VerilogPrinter):
    # plain always, not always_ff: a process computing in real is not synthesisable logic
    # (Icarus warns about every real variable of an always_ff)
    net, reg = "logic", "logic"

    def bus(self, port) -> str:
        width = f"[{interface.WIDTH - 1}:0]"
        return f"signed {width}" if port.size == 1 else f"signed [{port.size - 1}:0]{width}"

    def element(self, port, k: int) -> str:
        return port.name if port.size == 1 else f"{port.name}[{k}]"

    def zero(self, port) -> str:
        return "'0"


def render(module) -> dict:
    env = environment(TEMPLATES)
    env.loader = jinja2.FileSystemLoader([str(TEMPLATES), str(VERILOG_TEMPLATES)])
    ctx = context(module, SystemVerilogPrinter(module), TARGET, LAYOUT)
    return {"eom_core.sv": env.get_template("eom_core.sv.jinja").render(**ctx)}


TARGET = Target("systemverilog", "SystemVerilog (IEEE 1800-2012)", "hdl", interface.CAVEAT,
                "eom_core.sv (module eom_core)", render, harness=interface.HARNESS, suffix="sv",
                printer=SystemVerilogPrinter, simulators=("iverilog", "verilator"))
