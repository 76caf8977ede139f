"""One package per language: a printer, its templates and how to build and run its harness.

Every target module defines ``render(module) -> {file name: text}``. Software targets also define
``harness(folder) -> argv`` (compiling when the language needs it); the harness reads a stimulus
file and writes an outputs file in the shared format (docs/harness-format.md). The HDL targets
are driven by the testbenches and runners of hdl_sim/; hdl_ports.py is their shared port table.
"""
from __future__ import annotations

import importlib

SOFTWARE = ["python", "c", "cpp", "rust", "java", "matlab"]
HDL = ["vhdl", "verilog", "systemverilog"]
PLC = ["st"]
ALL = SOFTWARE + HDL + PLC


def load(name: str):
    """The target module for a language name; a clear error lists the valid ones."""
    if name not in ALL:
        raise ValueError(f"unknown target {name!r}; valid targets: {', '.join(ALL)}, all")
    return importlib.import_module(f"generators.targets.{name}")
