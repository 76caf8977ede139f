"""What a user would otherwise write: numpy RK4 per substep, scipy solve_ivp at equal accuracy."""
from __future__ import annotations

import time

import numpy as np

from generators.model import config as configs
from pyfmi_wrap.core import Core
from tests.reference import Body
from tests.scenarios import ASYMMETRIC_EMPTY, ASYMMETRIC_FULL

# 100 s of a tumbling body draining its tank under a small constant force and moment
TUMBLING_DRAINING = {
    "empty_inertia": ASYMMETRIC_EMPTY, "full_inertia": ASYMMETRIC_FULL, "empty_mass": 0.5,
    "full_mass": 2.0, "initial_mass": 1.9, "initial_body_rates": [0.5, -0.3, 0.8],
    "initial_velocity": [120.0, 3.0, -2.0], "initial_location": [40.0, 10.0, 2000.0],
    "initial_euler": [0.2, 0.1, 0.4]}
INPUTS = np.array([0.4, -0.3, 0.2, 0.002, -0.001, 0.003, -0.01])
SAMPLE = 0.1  # s: the C core's sample; its substeps are what the accuracy search varies


def best_time(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def numpy_substep_us(samples: int, repeats: int) -> float:
    """tests/reference.py's Body.sample (numpy, one RK4 substep per sample here)."""
    config, _ = configs.complete(dict(TUMBLING_DRAINING, substeps=1))
    body = Body(config)
    x0 = body.initial_state()

    def run():
        x = x0
        for _ in range(samples):
            x = body.sample(x, INPUTS, 0.01)
    return 1e6 * best_time(run, repeats) / samples


def equal_accuracy(stop_time: float, tolerance: float, repeats: int) -> dict:
    """Wall time per simulated second of scipy RK45 and of the C core, each at the cheapest
    setting whose final position is within tolerance (m) of a DOP853 rtol 1e-13 reference."""
    from scipy.integrate import solve_ivp
    config, _ = configs.complete(TUMBLING_DRAINING)
    body = Body(config)
    x0 = body.initial_state()
    fun = lambda t, x: body.derivatives(x, INPUTS)
    ref = solve_ivp(fun, (0.0, stop_time), x0, method="DOP853", rtol=1e-13, atol=1e-13)
    want = ref.y[10:13, -1]

    def scipy_error(rtol):
        sol = solve_ivp(fun, (0.0, stop_time), x0, method="RK45", rtol=rtol, atol=rtol * 1e-3)
        return float(np.max(np.abs(sol.y[10:13, -1] - want)))

    rtol = next((r for r in (10.0 ** -k for k in range(3, 14)) if scipy_error(r) <= tolerance),
                None)
    if rtol is None:
        raise RuntimeError(f"scipy RK45 does not reach {tolerance} m at rtol 1e-13")
    scipy_s = best_time(lambda: solve_ivp(fun, (0.0, stop_time), x0, method="RK45", rtol=rtol,
                                          atol=rtol * 1e-3), repeats)
    samples = int(round(stop_time / SAMPLE))
    T = np.full(samples, SAMPLE)

    def core_run(substeps):
        core = Core(dict(TUMBLING_DRAINING, substeps=substeps))
        core.run(T, INPUTS, outputs=False, states=False)
        return core

    substeps = next((m for m in (2 ** k for k in range(13))
                     if np.max(np.abs(core_run(m).state[10:13] - want)) <= tolerance), None)
    if substeps is None:
        raise RuntimeError(f"the C core does not reach {tolerance} m at 4096 substeps")
    core_s = best_time(lambda: core_run(substeps), repeats)
    return {"stop_time_s": stop_time, "tolerance_m": tolerance, "scipy_rtol": rtol,
            "scipy_us_per_sim_s": 1e6 * scipy_s / stop_time,
            "core_substep_s": SAMPLE / substeps, "core_substeps": substeps,
            "core_us_per_sim_s": 1e6 * core_s / stop_time, "speedup": scipy_s / core_s,
            "scipy_error_m": scipy_error(rtol),
            "core_error_m": float(np.max(np.abs(core_run(substeps).state[10:13] - want)))}
