"""``python build.py simulink-import MODEL [--block PATH] [--out config.json]``.

Reads a Simulink model (.slx, or .mdl in either text format), finds the instances of
Aerospace Blockset's block and writes one instance's parameters as our JSON configuration.
A model with several instances needs ``--block`` (the error lists their paths); a path may be
given with or without the model's name in front, a newline in a name typed as a space.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from generators.generate import BUILD
from generators.model.config import ConfigError, shown
from generators.model.variables import SIMULINK_BLOCK
from generators.simulink.mask import CannotImport, Imported, config_from_mask
from generators.simulink.model_files import display, read_instances


LISTED = 10  # instances named in a message


def choose(model_file, model: str, instances: list, block: str | None):
    if not instances:
        raise ValueError(f"{model_file}: no instance of the library block "
                         f"'{display(SIMULINK_BLOCK)}'")
    listed = ", ".join(shown(display(i.path)) for i in instances[:LISTED])
    if len(instances) > LISTED:  # a message stays a line, whatever the model holds
        listed += f" and {len(instances) - LISTED} more"
    if block is None:
        if len(instances) > 1:
            raise ValueError(f"{model_file} holds {len(instances)} instances of the block; "
                             f"choose one with --block: {listed}")
        return instances[0]
    wanted = {display(block), display(f"{model}/{block}")}
    for i in instances:
        if display(i.path) in wanted:
            return i
    raise ValueError(f"{model_file}: no instance of the block at {shown(block)} (instances: "
                     f"{listed})")


def import_block(model_file, block: str | None = None) -> tuple[str, Imported]:
    """(the instance's path, its configuration) from a model file."""
    model, instances = read_instances(model_file)
    instance = choose(model_file, model, instances, block)
    where = f"{model_file}: block {shown(display(instance.path))}"
    try:
        return instance.path, config_from_mask(instance.parameters)
    except CannotImport as e:
        raise ValueError(f"{where} cannot be imported: {e}") from None
    except ConfigError as e:
        raise ValueError(f"{where}: {e}") from None


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("model", type=Path, help="the Simulink model (.slx or .mdl)")
    parser.add_argument("--block", help="the instance's block path, when there are several")
    parser.add_argument("--out", type=Path, help="config file to write (default: "
                        "build/simulink/MODEL.json)")


def main(args) -> int:
    path, imported = import_block(args.model, args.block)
    out = args.out or BUILD / "simulink" / f"{args.model.stem}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = (f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in imported.values.items())
    out.write_text("{\n" + ",\n".join(rows) + "\n}\n")
    for note in imported.notes:
        print(f"note: {note}")
    print(f"wrote {out} from {shown(display(path))}")
    return 0
