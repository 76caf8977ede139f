"""The standard scenarios every target runs: a configuration and a stimulus each.

Inputs vary smoothly with time so that every term of the model is exercised; they are built
from plain arithmetic here (tests only), never from the code under test.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

ASYMMETRIC_EMPTY = [[1.2, 0.1, -0.05], [0.08, 1.5, 0.02], [-0.03, 0.04, 1.9]]
ASYMMETRIC_FULL = [[2.4, 0.15, -0.1], [0.12, 3.1, 0.05], [-0.06, 0.07, 3.6]]


@dataclass
class Scenario:
    name: str
    config: dict
    samples: int
    T: float
    force: tuple = (0.0, 0.0, 0.0)
    moment: tuple = (0.0, 0.0, 0.0)
    m_dot: float = 0.0
    wobble: float = 0.0  # relative amplitude of a slow sinusoid on the force and moment
    tags: set = field(default_factory=set)

    def rows(self, samples: int | None = None) -> list:
        out = []
        for j in range(self.samples if samples is None else samples):
            t = j * self.T
            s = 1.0 + self.wobble * math.sin(0.7 * t)
            out.append([self.T] + [f * s for f in self.force] + [m * s for m in self.moment]
                       + [self.m_dot])
        return out


DEFAULTS = Scenario("defaults", {}, 500, 0.01, force=(0.3, -0.2, 0.1), moment=(0.01, 0.0, -0.02),
                    wobble=0.5)
TANK_EMPTYING = Scenario(
    "tank_emptying",
    {"empty_inertia": ASYMMETRIC_EMPTY, "full_inertia": ASYMMETRIC_FULL, "initial_mass": 1.6,
     "empty_mass": 0.5, "full_mass": 2.0, "initial_body_rates": [0.2, -0.1, 0.3],
     "initial_velocity": [50.0, 2.0, -1.0], "initial_location": [45.0, 7.0, 3000.0],
     "initial_euler": [0.1, 0.2, 0.3], "substeps": 20},
    500, 0.01, force=(5.0, 1.0, -2.0), moment=(0.05, -0.02, 0.03), m_dot=-0.4)
NEAR_POLE = Scenario(
    "near_pole",
    {"initial_location": [89.995, -60.0, 800.0], "initial_velocity": [250.0, 0.0, 0.0],
     "initial_euler": [0.0, 0.05, 0.0], "initial_body_rates": [0.0, 0.0, 0.01], "substeps": 10},
    500, 0.01, force=(0.0, 0.0, 9.8), wobble=0.1)
OTHER_PLANET = Scenario(
    "other_planet",
    {"equatorial_radius": 3396200.0, "flattening": 0.00589, "planet_rotation_rate": 7.088218e-05,
     "celestial_longitude_greenwich": 30.0, "initial_location": [-20.0, 170.0, 10000.0],
     "initial_velocity": [100.0, 20.0, 5.0], "initial_euler": [-0.4, 0.3, 2.5],
     "initial_body_rates": [0.05, 0.02, -0.03], "substeps": 5, "sample_time": 0.02},
    300, 0.02, force=(1.0, -3.0, 3.7), moment=(0.0, 0.01, 0.0), m_dot=0.1, wobble=0.2)
# Positions fit in Q16.16 (|value| < 32768): the HDL targets' planet.
SMALL_PLANET = {"equatorial_radius": 2000.0, "flattening": 0.01, "planet_rotation_rate": 0.002,
                "initial_location": [30.0, 40.0, 100.0], "initial_velocity": [3.0, 0.5, -0.2]}
SMALL_EMPTYING = Scenario(
    "small_emptying",
    dict(SMALL_PLANET, empty_inertia=ASYMMETRIC_EMPTY, full_inertia=ASYMMETRIC_FULL,
         initial_mass=1.2, substeps=4),
    200, 0.01, force=(0.2, 0.1, -0.1), moment=(0.01, 0.0, 0.005), m_dot=-0.5, wobble=0.3)
SMALL_TUMBLING = Scenario(
    "small_tumbling",
    dict(SMALL_PLANET, initial_body_rates=[1.5, -2.0, 2.5], initial_euler=[0.3, -0.2, 1.0],
         empty_inertia=[[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]],
         full_inertia=[[2.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 6.0]], substeps=4),
    200, 0.01, moment=(0.02, -0.01, 0.0), wobble=0.5)

SOFTWARE_SCENARIOS = [DEFAULTS, TANK_EMPTYING, NEAR_POLE, OTHER_PLANET]
HDL_SCENARIOS = [SMALL_EMPTYING, SMALL_TUMBLING]
