"""The sample-hit rule (generators/model/sampling.py) as the FMU glue and the core backend run
it, against a count written here from the rule itself: one sample for every hit
t_j = t_start + j·Ts, j >= next_hit, with t_j < t + h − 1e-9·Ts."""
from __future__ import annotations

import pytest

from pyfmi_wrap.core import Core


def independent_count(start, Ts, next_hit, t, h):
    limit = (t + h) - 1e-9 * Ts
    n, j = 0, next_hit
    while start + j * Ts < limit:
        n, j = n + 1, j + 1
    return n


CASES = [  # (start, Ts, next hit, t, h)
    (0.0, 0.01, 0, 0.0, 0.05), (0.0, 0.01, 0, 0.0, 0.05 - 1e-12), (0.0, 0.01, 0, 0.0, 0.05 + 1e-12),
    (0.0, 0.01, 0, 0.0, 0.0499999), (0.0, 0.01, 3, 0.03, 0.0), (0.0, 0.01, 3, 0.03, 0.01),
    (10.0, 0.1, 7, 10.7, 0.1), (10.0, 0.1, 7, 10.7, 0.35), (-5.0, 0.02, 0, -5.0, 1.0),
    (0.0, 1e-6, 0, 0.0, 0.5), (1e6, 0.001, 0, 1e6, 0.1), (0.0, 0.3, 1, 0.3, 0.9),
    (0.0, 0.01, 100, 1.0, 0.0), (0.0, 0.01, 100, 0.99, 0.02),
]


@pytest.mark.parametrize("start, Ts, next_hit, t, h", CASES)
def test_the_generated_rule_counts_the_hits_of_a_step(start, Ts, next_hit, t, h):
    core = Core({"sample_time": Ts})
    ahead, samples, at_hit = core.sample_hits(start, next_hit, t, h)
    assert samples == independent_count(start, Ts, next_hit, t, h)
    assert at_hit == (abs(start + next_hit * Ts - t) <= 1e-9 * Ts)
    assert ahead == pytest.approx((t + h - 1e-9 * Ts - (start + next_hit * Ts)) / Ts, abs=1e-6)


def test_a_step_beyond_the_cap_counts_nothing_and_says_how_far():
    core = Core({"sample_time": 1e-6})
    ahead, samples, _ = core.sample_hits(0.0, 0, 0.0, 100.0)
    assert ahead > 1e7 and samples == 0
