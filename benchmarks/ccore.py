"""Build the generated C core with benchmarks/timing.c and time it; count its operations."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

from generators import ir
from generators.generate import BUILD
from generators.model import config as configs
from generators.pipeline import build_module
from generators.targets import c as c_target
from pyfmi_wrap.core import parameter_record

HERE = Path(__file__).resolve().parent
FOLDER = BUILD / "benchmarks"


def module(values: dict, folded: bool, passes: bool) -> ir.Module:
    config, _ = configs.complete(values)
    return build_module(config, folded, optimize=passes)


def timing_binary(values: dict, folded: bool, passes: bool) -> Path:
    """Compile the core as the C target does (its CFLAGS) and link the timing main."""
    name = f"{'folded' if folded else 'runtime'}-{'passes' if passes else 'plain'}"
    if folded:
        name += "-m" + str(int(configs.complete(values)[0]["substeps"]))
    folder = FOLDER / name
    folder.mkdir(parents=True, exist_ok=True)
    for file, text in c_target.render(module(values, folded, passes)).items():
        if file.startswith("eom_core"):
            (folder / file).write_text(text)
    flags = [f for f in c_target.CFLAGS if f != "-Wpedantic"]
    exe = folder / "timing"
    core = folder / "eom_core.o"
    subprocess.run(["gcc", *flags, "-c", "-o", str(core), str(folder / "eom_core.c")],
                   check=True, capture_output=True, text=True)
    subprocess.run(["gcc", *flags, "-fno-tree-vectorize", "-fno-tree-slp-vectorize",
                    *(["-DEOM_FOLDED"] if folded else []), f"-I{folder}", "-o", str(exe),
                    str(HERE / "timing.c"), str(core), "-lm"],
                   check=True, capture_output=True, text=True)
    return exe


def _run(argv) -> dict:
    out = subprocess.run([str(a) for a in argv], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def time_runtime(exe: Path, values: dict, reps: int) -> dict:
    record = [repr(float(v)) for v in parameter_record(values)]
    return _run([exe, "core", reps, *record])


def time_folded(exe: Path, reps: int) -> dict:
    return _run([exe, "folded", reps])


def machine_rates(exe: Path, reps: int) -> dict:
    return _run([exe, "rates", reps])


# ---------------------------------------------------------------- operation counts
def derivative_operations(values: dict, passes: bool) -> dict:
    m = module(values, True, passes)
    k = next(k for k in m.kernels if k.name == "derivatives")
    return ir.count_ops(k.body, {f.name: f for f in m.functions})


def floor_ns(ops: dict, rates: dict) -> float:
    """The time the operations take at this machine's independent scalar rates."""
    simple = ops["add"] + ops["mul"] + ops["neg"] + ops["compare"]
    return (simple / rates["muladd_independent_gflops"] + ops["div"] * rates["div_ns"]
            + ops["sqrt"] * rates["sqrt_ns"])
