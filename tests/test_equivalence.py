"""Every software target gives the C target's doubles, bit for bit, on the standard scenarios."""
from __future__ import annotations

import numpy as np
import pytest

from generators import targets
from tests.scenarios import SOFTWARE_SCENARIOS
from tests.support import first_difference, run_target

# Interpreted targets run a shorter (but still real) stretch of each scenario.
SAMPLES = {"matlab": 25}


@pytest.fixture(scope="module")
def c_outputs(tmp_path_factory):
    work = tmp_path_factory.mktemp("c")
    return {s.name: run_target("c", s.config, s.rows(), work) for s in SOFTWARE_SCENARIOS}


@pytest.mark.parametrize("scenario", SOFTWARE_SCENARIOS, ids=lambda s: s.name)
@pytest.mark.parametrize("target", [t for t in targets.SOFTWARE if t != "c"])
def test_identical_to_c(target, scenario, c_outputs, tmp_path):
    if target not in targets.available():
        pytest.fail(f"target {target} is not implemented")
    n = SAMPLES.get(target, scenario.samples)
    got = run_target(target, scenario.config, scenario.rows(n), tmp_path)
    want = c_outputs[scenario.name][:n]
    assert got.shape == want.shape
    assert np.array_equal(got, want), first_difference(got, want)
