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
import sys

from generators.commands import BUILD_COMMANDS, run

COMMANDS = dict(BUILD_COMMANDS, all=("generators.everything",
                                     "generate every target, build the FMU, run the demo"))



def main(argv=None) -> int:
    return run("build.py", "Build the EOM 6DOF block's targets and FMU.", COMMANDS, argv,
               default="all")


if __name__ == "__main__":
    sys.exit(main())
