"""``python build.py simulink-export [--config FILE] [--out DIR]``: the block for Simulink.

Writes ``create_eom6dof_ecef.m``, a MATLAB script that adds Aerospace Blockset's block to a
model (a new one, or the one named by ``model`` when it is set) and sets every mapped mask
parameter, and ``eom6dof_ecef_block.mdl``, the same block in the .mdl text format.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from generators.generate import BUILD
from generators.model import config as configs
from generators.model.variables import BLOCK_NAME, SIMULINK_BLOCK
from generators.simulink import CAVEATS, UNMAPPED
from generators.simulink.mask import mask_values
from generators.simulink.mdl_classic import escape

SCRIPT = "create_eom6dof_ecef.m"
SNIPPET = "eom6dof_ecef_block.mdl"
DEFAULT_MODEL = "eom6dof_ecef"


def matlab_string(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def matlab_sprintf(text: str) -> str:
    """A sprintf call producing ``text``: the way to write a newline in MATLAB source."""
    fmt = text.replace("\\", "\\\\").replace("%", "%%").replace("\n", "\\n")
    return f"sprintf({matlab_string(fmt)})"


def matlab_script(config: dict) -> str:
    comment = "\n".join("% " + line if line else "%" for line in CAVEATS.splitlines())
    lines = [
        f"% {BLOCK_NAME} as Aerospace Blockset's library block",
        f"% {SIMULINK_BLOCK!r}.",
        "% Written by 'python build.py simulink-export'; run it in MATLAB with Aerospace",
        "% Blockset. Set model to a model's name first to add the block to that model;",
        f"% otherwise the model '{DEFAULT_MODEL}' is created (save it with save_system).",
        "%",
        comment,
        "if ~exist('model', 'var')",
        f"    model = {matlab_string(DEFAULT_MODEL)};",
        "end",
        "if ~bdIsLoaded(model)",
        "    if exist(model, 'file') == 4",
        "        load_system(model);",
        "    else",
        "        new_system(model);",
        "    end",
        "end",
        "load_system('aerolib6dof2');",
        f"block = add_block({matlab_sprintf(SIMULINK_BLOCK)}, ...",
        f"    [model {matlab_string('/' + BLOCK_NAME)}], 'MakeNameUnique', 'on');",
    ]
    lines += [f"set_param(block, {matlab_string(k)}, {matlab_string(v)});"
              for k, v in mask_values(config)]
    return "\n".join(lines) + "\n"


def mdl_block(config: dict) -> str:
    """The block as a classic .mdl ``Block { }`` section, to paste into a ``System { }``."""
    fields = [("BlockType", "Reference"), ("Name", escape(BLOCK_NAME)),
              ("SourceBlock", escape(SIMULINK_BLOCK))]
    fields += [(k, escape(v)) for k, v in mask_values(config)]
    width = max(len(k) for k, _ in fields) + 2
    return "Block {\n" + "".join(f"  {k:<{width}}{v}\n" for k, v in fields) + "}\n"


def export(config: dict, out: Path) -> list:
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in ((SCRIPT, matlab_script(config)), (SNIPPET, mdl_block(config))):
        (out / name).write_text(text)
        written.append(out / name)
    return written


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("--config", help="JSON file of parameter values (default: defaults)")
    parser.add_argument("--out", type=Path, default=BUILD / "simulink",
                        help="output folder (default: build/simulink)")


def main(args) -> int:
    config, warnings = configs.load(args.config)
    for w in warnings:
        print(f"warning: {w}")
    for p in UNMAPPED:
        if config[p.name] != p.default:
            print(f"note: {p.name} = {config[p.name]!r} does not cross (no Simulink "
                  "counterpart; the block is continuous)")
    for path in export(config, args.out):
        print(f"wrote {path}")
    return 0
