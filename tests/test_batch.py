"""The batch runner gives, body for body, the doubles of separate Core runs."""
from __future__ import annotations

import numpy as np

from pyfmi_wrap.batch import Batch
from pyfmi_wrap.core import Core
from tests.scenarios import ASYMMETRIC_EMPTY, ASYMMETRIC_FULL

CONFIGS = [
    {"substeps": 3, "initial_body_rates": [0.1 * k, -0.2, 0.05 * k],
     "initial_velocity": [10.0 + k, 0.0, -1.0], "initial_mass": 1.2 + 0.02 * k,
     "empty_inertia": ASYMMETRIC_EMPTY, "full_inertia": ASYMMETRIC_FULL}
    for k in range(37)]
INPUTS = np.array([[0.5 * np.sin(k), 0.2, -0.1, 0.01 * k, 0.0, -0.02, -0.05 * (k % 3)]
                   for k in range(len(CONFIGS))])


def test_batch_equals_separate_core_runs():
    T = np.full(40, 0.02)
    batch = Batch(CONFIGS)
    got = batch.run(T, INPUTS, threads=2)
    for i, config in enumerate(CONFIGS):
        _, want = Core(config).run(T, INPUTS[i], outputs=False)
        assert np.array_equal(got[:, i, :], want), f"body {i} differs"
    last = Core(CONFIGS[-1])
    last.run(T, INPUTS[-1], outputs=False)
    assert np.array_equal(batch.states[-1], last.state)


def test_one_config_many_bodies_and_continuing():
    batch = Batch({"substeps": 2}, n=5)
    batch.run(np.full(10, 0.01), [1.0, 0, 0, 0, 0.01, 0, 0], states=False)
    x = batch.run(np.full(10, 0.01), [1.0, 0, 0, 0, 0.01, 0, 0])
    core = Core({"substeps": 2})
    _, want = core.run(np.full(20, 0.01), [1.0, 0, 0, 0, 0.01, 0, 0], outputs=False)
    assert all(np.array_equal(x[:, i, :], want[10:]) for i in range(5))


def test_bodies_with_different_substeps_and_sample_times():
    configs = [{"substeps": 1 + k % 3, "sample_time": 0.0 if k % 2 else 0.03,
                "initial_body_rates": [0.3, 0.1 * k, -0.2]} for k in range(11)]
    T = np.full(15, 0.02)
    got = Batch(configs).run(T, [0.1, 0.0, 0.2, 0.0, 0.01, 0.0, -0.1])
    for i, config in enumerate(configs):
        _, want = Core(config).run(T, [0.1, 0.0, 0.2, 0.0, 0.01, 0.0, -0.1], outputs=False)
        assert np.array_equal(got[:, i, :], want), f"body {i} differs"
