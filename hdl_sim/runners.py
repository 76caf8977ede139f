"""Build and run a generated testbench under Icarus Verilog, Verilator or GHDL.

``build(bench, simulator)`` compiles once (cached on the sources' content); ``run(build,
samples)`` simulates one samples file and returns a Result with the observed codes read back.
"""
from __future__ import annotations

import hashlib
import json
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from generators import targets
from generators.model.variables import interface

GHDL = ["--std=08"]


@dataclass
class Build:
    simulator: str
    argv: list          # the simulation command; the samples/observed arguments are appended
    folder: Path
    seconds: float      # compile wall time (0 when cached)


@dataclass
class Result:
    simulator: str
    passed: bool
    samples: int
    worst: dict                 # port name -> worst |observed - expected| in LSB
    seconds: float              # simulation wall time
    log: str
    observed: np.ndarray = field(repr=False)  # samples x 55 codes

    def summary(self) -> str:
        worst = max(self.worst.values(), default=0)
        return (f"{self.simulator}: {'PASS' if self.passed else 'FAIL'}, {self.samples} samples, "
                f"worst {worst} LSB, {self.seconds:.2f} s"
                + ("" if self.passed else "\n" + self.log.strip()))


def _run(argv, cwd, timeout=1800) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except FileNotFoundError:
        raise ValueError(f"{argv[0]} is not installed") from None


def _compile(steps, cwd):
    for argv in steps:
        done = _run(argv, cwd)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(argv[:2])} failed:\n{done.stdout}{done.stderr}")


def build(bench, simulator: str) -> Build:
    simulators = targets.load(bench.target).simulators
    if simulator not in simulators:
        raise ValueError(f"{bench.target} runs under {', '.join(simulators)}, "
                         f"not {simulator}")
    sources = [str(p.resolve()) for p in bench.sources]
    key = hashlib.sha256(json.dumps([simulator] + [Path(p).read_text() for p in sources])
                         .encode()).hexdigest()[:16]
    folder = bench.folder / f"{simulator}-{key}"
    stamp = folder / ".argv.json"
    if stamp.exists():
        return Build(simulator, json.loads(stamp.read_text()), folder, 0.0)
    folder.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    if simulator == "iverilog":
        std = "-g2012" if bench.target == "systemverilog" else "-g2005"
        _compile([["iverilog", std, "-Wall", "-o", "eom_tb.vvp", *sources]], folder)
        argv = ["vvp", "-n", str(folder / "eom_tb.vvp")]
    elif simulator == "verilator":
        _compile([["verilator", "--binary", "--timing", "-j", "2", "--top-module", "eom_tb",
                   "-Wall", "-Mdir", "obj", "-o", "eom_tb", *sources]], folder)
        argv = [str(folder / "obj" / "eom_tb")]
    else:
        _compile([["ghdl", "-a", *GHDL, *sources], ["ghdl", "-e", *GHDL, "eom_tb"]], folder)
        argv = ["ghdl", "-r", *GHDL, "eom_tb"]
    stamp.write_text(json.dumps(argv))
    return Build(simulator, argv, folder, time.perf_counter() - start)


def run(b: Build, samples: Path, observed: Path | None = None) -> Result:
    samples = Path(samples).resolve()
    observed = Path(observed or samples.with_name(f"{samples.stem}-{b.simulator}.observed"))
    observed = observed.resolve()
    if observed.exists():
        observed.unlink()
    if b.simulator == "ghdl":
        args = [f"-gDATA={samples}", f"-gOBSERVED={observed}"]
    else:
        args = [f"+data={samples}", f"+observed={observed}"]
    start = time.perf_counter()
    done = _run(b.argv + args, b.folder)
    seconds = time.perf_counter() - start
    log = done.stdout + done.stderr
    expected = np.array([[int(v) for v in line.split()[9:]]
                         for line in samples.read_text().splitlines() if line.strip()],
                        dtype=np.int64).reshape(-1, interface().sizes["y"])
    got = np.array([[int(v) for v in line.split()] for line in
                    (observed.read_text().splitlines() if observed.exists() else [])
                    if line.strip()], dtype=np.int64).reshape(-1, interface().sizes["y"])
    n = len(got)
    diff = np.abs(got - expected[:n])
    worst = {p.name: int(diff[:, p.offset:p.offset + p.size].max(initial=0))
             for p in interface().outputs}
    passed = done.returncode == 0 and "PASS" in log and n == len(expected)
    return Result(b.simulator, passed, n, worst, seconds, log, got)
