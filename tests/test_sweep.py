"""A Dask sweep equals the same runs done one by one, even when a worker dies mid-sweep."""
from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from pyfmi_wrap.sweep import sweep, trajectory

STOP, STEP = 2.0, 0.002
CONFIGS = [{"substeps": 4, "initial_body_rates": [0.02 * k, -0.1, 0.3],
            "initial_velocity": [100.0 + k, 1.0, 0.0], "initial_location": [k - 30.0, 2.0 * k, 500.0]}
           for k in range(60)]
INPUTS = np.array([[0.1 * k, 0.0, -1.0, 0.0, 0.001 * k, 0.0, 0.0] for k in range(len(CONFIGS))])


@pytest.fixture(scope="module")
def serial():
    return [trajectory(c, int(round(STOP / STEP)), STEP, INPUTS[i]) for i, c in enumerate(CONFIGS)]


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster
    from pyfmi_wrap.sweep import _worker_env
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None, env=_worker_env())
    with Client(cluster) as c:
        yield c
    cluster.close()


def _check(result, serial):
    assert len(result) == len(CONFIGS)
    for i, (y, x) in enumerate(serial):
        assert np.array_equal(result["outputs"][i], y), f"trajectory {i} outputs differ"
        assert np.array_equal(result["states"][i], x), f"trajectory {i} states differ"
    assert np.array_equal(result["time"][0], np.arange(len(serial[0][0])) * STEP)


def test_sweep_equals_serial_runs(client, serial):
    _check(sweep(CONFIGS, STOP, STEP, INPUTS, client=client, progress=False), serial)


def test_sweep_survives_a_killed_worker(client, serial):
    killed = []

    def kill_one(done, total):
        if done == 3 and not killed:
            pids = client.run(os.getpid)
            pid = next(iter(pids.values()))
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
    result = sweep(CONFIGS, STOP, STEP, INPUTS, client=client, progress=False,
                   on_result=kill_one)
    assert killed
    _check(result, serial)


def test_sweep_rejects_a_fractional_stop_time():
    with pytest.raises(ValueError, match="whole number of steps"):
        sweep(CONFIGS[:1], 1.0005, 0.001)
