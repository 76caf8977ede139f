"""Many independent trajectories on Dask: a LocalCluster by default, any scheduler by address.

Each trajectory is one configuration run on the cffi core (``Core(values).run``) for
``stop_time / step`` samples with constant inputs. A worker that dies takes its running tasks
with it; the scheduler hands them to another worker, and anything still failed at the end is
submitted again, so every trajectory is in the result or the call raises.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from pyfmi_wrap.core import N_INPUTS, N_OUTPUTS, N_STATES, Core, library

ROOT = Path(__file__).resolve().parent.parent
RESUBMISSIONS = 3


def trajectory(values: dict, samples: int, step: float, inputs) -> tuple:
    """(outputs (samples, 55), states (samples, 15)) of one configuration."""
    return Core(values).run(np.full(samples, step), inputs)


def result_dtype(samples: int) -> np.dtype:
    return np.dtype([("time", float, (samples,)), ("outputs", float, (samples, N_OUTPUTS)),
                     ("states", float, (samples, N_STATES))])


def sweep(configs: list, stop_time: float, step: float, inputs=None, address: str | None = None,
          workers: int = 2, progress: bool = True, on_result=None, client=None) -> np.ndarray:
    """Run every config from 0 to stop_time in samples of step; one structured array back.

    inputs: one (7,) input vector for all, or one per config (len(configs), 7).
    address: a Dask scheduler ("tcp://host:8786"); default an embedded LocalCluster of
    ``workers`` processes. client: an existing distributed.Client (overrides address).
    on_result(done, total): called as trajectories arrive (progress=True prints a bar).
    Result fields: time (samples,), outputs (samples, 55), states (samples, 15) — the state
    at each sample time before that sample's update, as Core.run returns it."""
    from distributed import Client, LocalCluster, as_completed

    samples = int(round(stop_time / step))
    if samples < 1 or not np.isclose(samples * step, stop_time, rtol=1e-9, atol=0.0):
        raise ValueError(f"stop_time {stop_time!r} is not a whole number of steps of {step!r}")
    if not configs:
        raise ValueError("sweep needs at least one config")
    u = np.zeros(N_INPUTS) if inputs is None else np.asarray(inputs, dtype=float)
    per_config = np.broadcast_to(u, (len(configs), N_INPUTS))
    library()  # compile once here, not in every worker at the same time

    own = None
    if client is None:
        if address is None:
            own = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, env=_worker_env())
            client = Client(own)
        else:
            client = Client(address)
    try:
        futures = {client.submit(trajectory, c, samples, step, per_config[i], pure=False): i
                   for i, c in enumerate(configs)}
        out = np.zeros(len(configs), dtype=result_dtype(samples))
        out["time"] = np.arange(samples) * step
        done = set()
        for attempt in range(RESUBMISSIONS + 1):
            failed = {}
            for future in as_completed(list(futures)):
                i = futures[future]
                if future.status != "finished":
                    failed[client.submit(trajectory, configs[i], samples, step, per_config[i],
                                         pure=False)] = i
                    continue
                out["outputs"][i], out["states"][i] = future.result()
                done.add(i)
                _report(len(done), len(configs), progress, on_result)
            if not failed:
                break
            futures = failed
        missing = sorted(set(range(len(configs))) - done)
        if missing:
            raise RuntimeError(f"{len(missing)} trajectories failed after {RESUBMISSIONS} "
                               f"resubmissions, first index {missing[0]}")
        if progress:
            print(file=sys.stderr)
        return out
    finally:
        if own is not None:
            client.close()
            own.close()


def _report(done, total, progress, on_result):
    if progress:
        width = 40
        bar = "#" * (width * done // total)
        print(f"\rsweep [{bar:<{width}}] {done}/{total}", end="", file=sys.stderr, flush=True)
    if on_result is not None:
        on_result(done, total)


def _worker_env() -> dict:
    """Worker processes import this package from the same checkout."""
    path = os.environ.get("PYTHONPATH", "")
    return {"PYTHONPATH": str(ROOT) + (os.pathsep + path if path else "")}
