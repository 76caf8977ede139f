"""`python build.py` (no command): every target generated and built, the FMU, and the demo."""
from __future__ import annotations

import argparse
import subprocess
import time

from generators import targets
from generators.generate import BUILD, generate
from generators.model import config as configs
from generators.targets.hdl_ports import saturation_warning


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("--config", help="JSON file of parameter values by FMU name")
    parser.add_argument("--no-demo", action="store_true", help="skip the demo run")


def main(args) -> int:
    config, warnings = configs.load(getattr(args, "config", None))
    for w in warnings:
        print(f"warning: {w}")
    for name in targets.ALL:
        started = time.monotonic()
        folder = generate(name, config)
        built = ""
        module = targets.load(name)
        if name in targets.SOFTWARE:
            try:
                module.harness(folder)
                built = ", harness built"
            except subprocess.CalledProcessError as e:
                raise RuntimeError(f"{name}: building the harness failed:\n{e.stderr}") from None
        print(f"{name:14s} {folder.relative_to(BUILD.parent)}{built} "
              f"({time.monotonic() - started:.1f} s)")
        warning = saturation_warning(config) if name == targets.HDL[0] else None
        if warning:
            print(f"{'':14s} note: {warning}")
    from generators.fmu import build_fmu
    fmu = build_fmu(config, BUILD)
    print(f"{'fmu':14s} {fmu.relative_to(BUILD.parent)}")
    if not getattr(args, "no_demo", False):
        from pyfmi_wrap import demo
        demo.main(BUILD / "demo")
    return 0
