"""The golden reference of a cocotb testbench: the C core computing the expected Q16.16 codes.

A ``Scoreboard`` holds the C core in-process (``pyfmi_wrap.core.Core``) and follows the DUT
sample by sample: ``check(sample, input_codes, observed_codes)`` feeds the core the inputs the
DUT saw (the dequantised codes), quantises its outputs with ``hdl_sim.quantise`` and compares
every output element with a per-port tolerance in LSB. The first mismatch is kept for the report
(sample, port, element, expected and observed code). No simulator is needed here: the cocotb
test module (hdl_sim/templates/test_eom.py.jinja) drives the DUT and calls this.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from generators.model.variables import interface
from hdl_sim.quantise import to_codes, to_values


@dataclass
class Mismatch:
    sample: int
    port: str
    element: str      # as the ports table names it: [1], [2], [1,3], ...
    expected: int
    observed: int
    tolerance: int

    def __str__(self) -> str:
        return (f"MISMATCH at sample {self.sample}: port {self.port} element {self.element}: "
                f"expected code {self.expected}, observed {self.observed} "
                f"({abs(self.observed - self.expected)} LSB, tolerance {self.tolerance})")


def element_label(port, k: int) -> str:
    return port.scalar_names()[k][len(port.name):] or "[1]"


class Scoreboard:
    """Expected codes on the fly from the C core; worst difference per port; first mismatch."""

    def __init__(self, config: dict, period: float, tolerance: int = 0,
                 port_tolerance: dict | None = None):
        from pyfmi_wrap.core import Core
        face = interface(config["units"]) if "units" in config else interface()
        self.outputs = list(face.outputs)
        unknown = set(port_tolerance or {}) - {p.name for p in self.outputs}
        if unknown:
            raise ValueError(f"no output port {', '.join(sorted(unknown))}; ports: "
                             f"{', '.join(p.name for p in self.outputs)}")
        self.tolerance = {p.name: int((port_tolerance or {}).get(p.name, tolerance))
                          for p in self.outputs}
        self.core = Core(config)
        self.period = float(period)
        self.samples = 0
        self.mismatches = 0
        self.first: Mismatch | None = None
        self.worst = {p.name: 0 for p in self.outputs}

    def reset(self):
        """The DUT was reset: the reference restarts from the initial state."""
        self.core.reset()

    def expected(self, input_codes) -> np.ndarray:
        """The 55 expected codes of one sample (and the reference integrates the sample)."""
        u = to_values(np.asarray(input_codes, dtype=np.int64))
        y = self.core.outputs(u)
        self.core.update(u, self.period)
        return to_codes(y)

    def check(self, sample: int, input_codes, observed) -> list:
        """Compare one sample's observed codes; returns its mismatches (the first is kept)."""
        want = self.expected(input_codes)
        got = np.asarray(observed, dtype=np.int64)
        found = []
        for p in self.outputs:
            for k in range(p.size):
                e, o = int(want[p.offset + k]), int(got[p.offset + k])
                self.worst[p.name] = max(self.worst[p.name], abs(o - e))
                if abs(o - e) > self.tolerance[p.name]:
                    found.append(Mismatch(sample, p.name, element_label(p, k), e, o,
                                          self.tolerance[p.name]))
        self.samples += 1
        self.mismatches += len(found)
        if found and self.first is None:
            self.first = found[0]
        return found

    def summary(self) -> dict:
        return dict(samples=self.samples, mismatches=self.mismatches,
                    worst=max(self.worst.values(), default=0), worst_by_port=self.worst,
                    first_mismatch=str(self.first) if self.first else "",
                    passed=self.mismatches == 0)


def stimulus_codes(stimulus: str | None, callable_name: str | None, samples: int | None):
    """The input codes (samples x 7) of a stimulus file (T and 7 inputs a line) or of a Python
    callable ``module:function`` called with the sample number, returning the 7 inputs."""
    from hdl_sim.testbench import read_stimulus
    if callable_name:
        module, _, name = callable_name.partition(":")
        if not name:
            raise ValueError(f"a stimulus callable is module:function, not {callable_name!r}")
        fn = getattr(importlib.import_module(module), name)
        if not samples:
            raise ValueError("a stimulus callable needs the number of samples")
        rows = [list(map(float, fn(j))) for j in range(samples)]
        if any(len(r) != 7 for r in rows):
            raise ValueError(f"{callable_name} must return 7 inputs per sample")
        return to_codes(np.array(rows))
    rows = read_stimulus(Path(stimulus))
    if samples:
        rows = rows[:samples]
    return to_codes(np.array(rows)[:, 1:])
