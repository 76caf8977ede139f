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


def _warnings(slave):
    return [m for c, _, m in slave.messages if c == "logStatusWarning"]


def test_the_fmu_logs_the_warnings_the_rules_give(default):
    """The FMU's warnings are generated from rules.WARNINGS: the same ones, in order, with the
    values quoted (a matrix as its rows)."""
    from generators.model.config import complete
    values = {"empty_inertia": ASYMMETRIC_EMPTY, "full_inertia": diag(4.0, 4.0, 9.0),
              "initial_mass": 7.0}
    s = Slave(default).start(values)
    logged = _warnings(s)
    s.free()
    expected = complete(values)[1]
    assert len(logged) == len(expected) == 3, logged
    patterns = [w.text for w in rules.WARNINGS
                if any(m.startswith(w.text.split("{}")[0]) and m.endswith(w.text.split("{}")[-1])
                       for m in expected)]
    for fmu_text, pattern in zip(logged, patterns):
        parts = pattern.split("{}")
        assert fmu_text.startswith(parts[0]) and fmu_text.endswith(parts[-1]), fmu_text
        assert all(part in fmu_text for part in parts), fmu_text
    assert logged[0].startswith("initial_mass = 7 is outside [empty_mass, full_mass] = [0.5, 2]")
    assert logged[1].startswith("empty_inertia = [[1.2, 0.10000000000000001, -0.050000000000000003"
                                "], [0.080000000000000002, 1.5, 0.02], [")


def test_the_fmu_message_quotes_every_value_a_rule_compares(default):
    s = Slave(default)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    set_parameters(s.fmu, {"empty_mass": 3.0, "full_mass": 2.0})
    text = s.refused("exitInitializationMode")
    s.free()
    assert "empty_mass = 3 must be < full_mass = 2" in text, text
