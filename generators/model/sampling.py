"""When samples happen (sample_time > 0), written once: the FMU glue and pyfmi_wrap's core
backend both run the generated ``sample_hits`` kernel, so they perform the same samples.

Hits are at t_j = t_start + j·Ts (j a whole number, never accumulated). A communication step
[t, t + h) performs one sample for every hit t_j, j >= next_hit, with t_j < t + h − 1e-9·Ts (a
hit within 1e-9·Ts of t + h belongs to the next step); t itself is a hit when the next hit is
within 1e-9·Ts of it (the outputs read there are fresh, not held).
"""
from __future__ import annotations

from generators import ir
from generators.model.elementary import MAGIC

HIT_TOLERANCE = 1e-9      # relative to Ts
MAX_SAMPLES_PER_STEP = 1e7  # a step must end: more samples than this are refused


def _ceil(x):
    """The least whole number >= x, for |x| < 2^51 (larger values are clamped by the caller)."""
    r = (x + MAGIC) - MAGIC
    return r + ir.select(r < x, 1.0, 0.0)


def sample_hits(b, Ts, start, next_hit, t, h) -> list:
    """[samples ahead (the estimate a step's cap is checked on), the samples the step [t, t+h)
    performs, 1 when t is a hit else 0]."""
    limit = b.let("hit_limit", (t + h) - HIT_TOLERANCE * Ts)
    first = b.let("first_hit", start + next_hit * Ts)
    ahead = b.let("samples_ahead", (limit - first) / Ts)
    # every candidate j = next_hit, next_hit + 1, ... that can be a hit, counted by the exact
    # comparison (the estimate may be off by rounding); none beyond the cap (the step is
    # refused), so the count is always cheap
    window = b.let("hit_window", ir.select(ahead > MAX_SAMPLES_PER_STEP, 0.0,
                                           ir.fmax(_ceil(ahead), 0.0) + 2.0))
    hits = b.var("hit_count", 0.0)
    candidate = b.var("hit_candidate", next_hit)

    def count():
        b.set(hits, hits + ir.select(start + candidate * Ts < limit, 1.0, 0.0))
        b.set(candidate, candidate + 1.0)

    b.loop(window, count)
    at_hit = ir.select(ir.fabs(first - t) <= HIT_TOLERANCE * Ts, 1.0, 0.0)
    return [ahead, hits, at_hit]
