#!/usr/bin/env python3
"""The main entry.

    python build.py                 generate every target, build the FMU, run the demo
    python build.py generate --target {python,c,cpp,rust,java,matlab,vhdl,verilog,
                                       systemverilog,st,all} [--config FILE] [--out DIR]
    python build.py fmu [--config FILE] [--out DIR]
    python build.py testbench --target {vhdl,verilog,systemverilog} --stimulus FILE ...
    python build.py simulink-export [--config FILE] [--out DIR]
    python build.py simulink-import MODEL [--block PATH] [--out config.json]

Exit codes: 0 success, 1 a failed run, 2 bad input (the message names what is wrong).
"""
from __future__ import annotations

import argparse
import importlib
import sys

# subcommand -> (module with add_arguments(parser) and main(args), help)
COMMANDS = {
    "generate": ("generators.generate", "print the model into a language"),
    "fmu": ("generators.fmu", "build the FMI 2.0 Co-Simulation FMU"),
    "testbench": ("hdl_sim.testbench", "write a self-checking HDL testbench"),
    "simulink-export": ("generators.simulink.export", "write a MATLAB script creating the block"),
    "simulink-import": ("generators.simulink.importer", "read a Simulink model's block"),
    "all": ("generators.everything", "generate every target, build the FMU, run the demo"),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="build.py", description=__doc__.split("\n")[1])
    sub = parser.add_subparsers(dest="command")
    loaded = {}
    for name, (module, help_text) in COMMANDS.items():
        try:
            loaded[name] = importlib.import_module(module)
        except ModuleNotFoundError as e:
            if not module.startswith(e.name or "\0"):
                raise
            continue
        loaded[name].add_arguments(sub.add_parser(name, help=help_text))
    args = parser.parse_args(argv if argv is not None else sys.argv[1:] or ["all"])
    from generators.model.config import ConfigError
    try:
        return loaded[args.command].main(args)
    except (ConfigError, ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
