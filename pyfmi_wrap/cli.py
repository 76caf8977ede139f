"""The eom6dof command (also `python -m pyfmi_wrap`): simulate, info, and the build commands."""
from __future__ import annotations

import sys

from generators.commands import BUILD_COMMANDS, run

COMMANDS = dict(BUILD_COMMANDS,
                simulate=("pyfmi_wrap.cli_simulate", "simulate the block and write the result"),
                info=("pyfmi_wrap.cli_info", "print the table of variables"))


def main(argv=None) -> int:
    return run("eom6dof", "EOM 6DOF Simple Variable Mass ECEF Quaternion", COMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())
