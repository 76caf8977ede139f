"""The other software targets' harnesses and the FMU through fmpy, timed on this machine."""
from __future__ import annotations

import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from generators import targets
from tests.support import built_harness, write_stimulus

ROW = [0.01, 0.3, -0.2, 0.1, 0.01, 0.0, -0.02, -0.001]


def _wall(argv, rows: int, work: Path) -> float:
    stim = write_stimulus(work / f"stimulus-{rows}.txt", [ROW] * rows)
    t0 = time.perf_counter()
    subprocess.run(argv + [str(stim), str(work / "outputs.txt")], check=True,
                   capture_output=True, timeout=1800)
    return time.perf_counter() - t0


def target_ms_per_1000(target: str, values: dict, samples: int, repeats: int) -> float:
    """Start-up excluded: the run of 2N samples minus the run of N, per 1,000 samples."""
    argv = built_harness(target, values)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        one = min(_wall(argv, samples, work) for _ in range(repeats))
        two = min(_wall(argv, 2 * samples, work) for _ in range(repeats))
    return 1e3 * max(two - one, 1e-9) * 1000 / samples


def all_targets(values: dict, samples: dict, repeats: int, only=None) -> dict:
    out = {}
    for name in targets.of_kind("software"):
        if only is not None and name not in only:
            out[name] = {"status": "skipped (--quick)"}
        else:
            try:
                out[name] = {"ms_per_1000_samples": target_ms_per_1000(
                    name, values, samples.get(name, samples["default"]), repeats)}
            except (subprocess.CalledProcessError, OSError) as e:
                out[name] = {"status": f"unavailable: {type(e).__name__}: {e}"[:200]}
    return out


def fmu_step_us(values: dict, steps: int, repeats: int) -> dict:
    """µs per communication step: fmpy's FMU2Slave.doStep + getReal of every output, and the
    same two FMI calls made directly through ctypes with prepared arrays (the glue's own cost,
    without fmpy's per-call Python wrapping)."""
    import ctypes
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    try:
        from generators.fmu import build_fmu
    except ImportError as e:
        return {"status": f"unavailable: {e}"}
    from generators.model import config as configs
    config, _ = configs.complete(values)
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_fmu(config, tmp)
        md = read_model_description(str(fmu))
        outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        inputs = [v.valueReference for v in md.modelVariables if v.causality == "input"]
        unzipped = extract(str(fmu), str(Path(tmp) / "unzipped"))
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
        slave.instantiate()
        vrs = (ctypes.c_uint * len(outputs))(*outputs)
        values = (ctypes.c_double * len(outputs))()

        def fmpy_step(t, h):
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            slave.getReal(outputs)

        def direct_step(t, h):
            slave.fmi2DoStep(slave.component, t, h, 1)
            slave.fmi2GetReal(slave.component, vrs, len(outputs), values)

        try:
            best = {"fmpy": float("inf"), "direct": float("inf")}
            for _ in range(repeats):
                for way, step in (("fmpy", fmpy_step), ("direct", direct_step)):
                    slave.reset()
                    slave.setupExperiment(startTime=0.0)
                    slave.enterInitializationMode()
                    slave.exitInitializationMode()
                    slave.setReal(inputs, ROW[1:1 + len(inputs)])
                    h = ROW[0]
                    t0 = time.perf_counter()
                    for k in range(steps):
                        step(k * h, h)
                    best[way] = min(best[way], time.perf_counter() - t0)
        finally:
            slave.terminate()
            slave.freeInstance()
    return {"us_per_step": 1e6 * best["fmpy"] / steps,
            "us_per_step_direct": 1e6 * best["direct"] / steps, "outputs": len(outputs)}


def batch_rates(sizes, substeps: int, body_substeps: int, threads: int) -> dict:
    """Body-substeps per second of the batch runner for each number of bodies."""
    from pyfmi_wrap.batch import Batch
    out = {}
    for n in sizes:
        batch = Batch({"substeps": substeps}, n=n)
        samples = max(1, body_substeps // (n * substeps))
        T = np.full(samples, 0.01)
        batch.run(T[:1], ROW[1:], states=False, threads=threads)  # warm the threads
        t0 = time.perf_counter()
        batch.run(T, ROW[1:], states=False, threads=threads)
        out[str(n)] = n * samples * substeps / (time.perf_counter() - t0)
    return out
