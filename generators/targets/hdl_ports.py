"""What the three HDL targets share: the Q16.16 port format, the sample period and the header.

The cores compute in ``real`` (simulation only) and meet the outside world at signed 32-bit
Q16.16 ports (value = integer / 2**16), one port per group of the module's interface inputs and
outputs (a 3x3 matrix is one port of 9 elements, row-major).
"""
from __future__ import annotations

from generators.targets.printer import header_lines, wrap_comment

CAVEAT = ("Simulation only: the cores compute in real (IEEE doubles in Icarus, Verilator and "
          "GHDL); only the ports are Q16.16.")
HARNESS = "self-checking testbench against the C target (hdl_sim, build.py testbench)"
WIDTH = 32           # bits of every port element
FRACTION_BITS = 16   # Q16.16: value = code / 2**FRACTION_BITS
SCALE = float(1 << FRACTION_BITS)
CODE_MAX = (1 << (WIDTH - 1)) - 1
CODE_MIN = -(1 << (WIDTH - 1))
DEFAULT_PERIOD = 0.01  # T_SAMPLE when the configuration inherits its step (sample_time <= 0)




def sample_period(module) -> float:
    """T_SAMPLE's default: the configured sample_time when > 0, else DEFAULT_PERIOD."""
    ts = float(module.config.get("sample_time", 0.0))
    return ts if ts > 0 else DEFAULT_PERIOD


def ports(module) -> tuple:
    """(input ports, output ports) of a module: its interface's groups."""
    return list(module.interface.inputs), list(module.interface.outputs)


def header(module, target: str, prefix: str, layout: str) -> list:
    """The generated file's comment: provenance plus the port contract."""
    inputs, outputs = ports(module)
    lines = header_lines(module, target) + [
        "Simulation model: the core computes in real (IEEE doubles) and is not synthesisable.",
        "Ports: clk; rst (synchronous, active high: loads the initial state, clears the outputs "
        "and done); start (sampled at a rising clk edge: one pulse = one sample: the outputs "
        "are published from the state and the inputs sampled at that edge, then the state is "
        "integrated over T_SAMPLE with the configured RK4 substeps; start held high for "
        "n edges = n samples); done (high for the clock cycle after each sample's edge).",
        "Every input and output element is a signed 32-bit Q16.16 code (value = code / 65536). "
        "Outputs are rounded to nearest (ties toward +infinity: floor(value * 65536 + 0.5)) and "
        "saturate at -32768 and 32767.99998 (codes -2^31 and 2^31 - 1); they never wrap.",
        layout,
        "T_SAMPLE (a real generic/parameter, seconds) is the fixed sample length T; its "
        "default is the configuration's sample_time when that is > 0 (then it is also the value "
        "used), else " + repr(DEFAULT_PERIOD) + " s.",
        "Q16.16 holds |value| < 32768: ECEF positions on an Earth-sized planet overflow it, so "
        "the HDL targets are meant for small planets (tests use a 2 km one); the full-size "
        "planet is the software targets' job.",
        "Inputs, in order: " + "; ".join(f"{p.name}[{p.size}] {p.description}"
                                         for p in inputs) + ".",
        "Outputs, in order: " + "; ".join(f"{p.name}[{p.size}] {p.description}"
                                          for p in outputs) + ".",
    ]
    return wrap_comment(lines, prefix)


def check_unique(names) -> None:
    """VHDL ignores case: every generated identifier of one scope must differ case-blind."""
    seen = set()
    for n in names:
        if n.lower() in seen:
            raise ValueError(f"generated HDL name {n!r} is used twice (case-insensitively)")
        seen.add(n.lower())


def saturation_warning(config: dict) -> str | None:
    """A planet whose positions do not fit the Q16.16 ports, said before anyone simulates it."""
    reach = config["equatorial_radius"] + abs(config["initial_location"][2])
    if reach * SCALE <= CODE_MAX:
        return None
    return (f"equatorial_radius + |altitude| = {reach:g} does not fit the Q16.16 ports "
            f"(|value| < 32768): X_ECEF will read saturated codes; the HDL targets are for "
            f"small planets (docs/hdl.md)")
