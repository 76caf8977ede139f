"""The FMU's generated check refuses the inertia the Python rules refuse, with the same text."""
from __future__ import annotations

import pytest

from generators.model import rules
from tests.scenarios import ASYMMETRIC_EMPTY, ASYMMETRIC_FULL
from tests.test_config import ROUNDING_SINGULAR, diag, off_diagonal
from tests.test_fmu import Slave, set_parameters, unzipped


@pytest.fixture(scope="module")
def default():
    return unzipped({})


@pytest.mark.parametrize("values, rule", [
    ({"empty_inertia": ROUNDING_SINGULAR}, "must be well conditioned"),
    ({"full_inertia": diag(-2.5, -0.5, 1.0)}, "invertible along the tank"),
    ({"empty_inertia": off_diagonal(1.0, 1e-13), "full_inertia": off_diagonal(-1.0, 1e-13)},
     "invertible along the tank"),
], ids=["rounding-singular", "singular mid-tank", "ill-conditioned mid-tank"])
def test_the_fmu_refuses_what_the_rules_refuse(default, values, rule):
    s = Slave(default)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    set_parameters(s.fmu, values)
    text = s.refused("exitInitializationMode")
    assert rule in text and any(r.text in text for r in rules.RULES if rule in r.text), text
    s.free()


def test_the_fmu_accepts_asymmetric_inertia(default):
    s = Slave(default).start({"empty_inertia": ASYMMETRIC_EMPTY, "full_inertia": ASYMMETRIC_FULL})
    s.fmu.doStep(0.0, 0.01)
    s.free()
