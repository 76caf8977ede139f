"""What a user would otherwise write: numpy RK4 per substep (an ordinary vectorised one, and
for context tests/reference.py's clarity-first one and the generated Python target), and
scipy solve_ivp at equal accuracy, whole and its integrator alone."""
from __future__ import annotations

import importlib.util

import numpy as np

from benchmarks.numpy_rk4 import NumpyRK4
from benchmarks.stats import interleaved, ratio, scaled
from generators.generate import BUILD, generate
from generators.pipeline import build_module
from generators.model import config as configs
from pyfmi_wrap.core import Core, compile_library, parameter_record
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


def python_target(values: dict):
    """The generated Python target (folded) as a module."""
    folder = generate("python", build_module(values), BUILD / "benchmarks" / "python-target")
    spec = importlib.util.spec_from_file_location("eom6dof_bench_block",
                                                  folder / "eom6dof_block.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def substep_us(samples: int, repeats: int, python_samples: int) -> dict:
    """µs per RK4 substep (one substep per sample) of the vectorised numpy RK4
    (benchmarks/numpy_rk4.py), tests/reference.py's Body.sample and the generated Python
    target's update, taken in turn inside every repeat."""
    values = dict(TUMBLING_DRAINING, substeps=1)
    config, _ = configs.complete(values)
    vec, ref, py = NumpyRK4(config), Body(config), python_target(values)
    x0 = ref.initial_state()
    u = list(INPUTS)

    def numpy_run():
        x = x0
        for _ in range(samples):
            x = vec.sample(x, INPUTS, 0.01)

    def reference_run():
        x = x0
        for _ in range(samples):
            x = ref.sample(x, INPUTS, 0.01)

    def python_run():
        x = list(x0)
        for _ in range(python_samples):
            x = py.update(x, u, 0.01)

    t = interleaved({"numpy": numpy_run, "reference": reference_run, "python": python_run},
                    repeats)
    return {"numpy_vectorised": scaled(t["numpy"], 1e6 / samples),
            "reference_py": scaled(t["reference"], 1e6 / samples),
            "python_target": scaled(t["python"], 1e6 / python_samples)}


RHS_CDEF = """
void eom_prepare(const double p[], double d[]);
void eom_derivatives(const double p[], const double d[], const double x[], const double u[],
                     double xdot[]);
"""


def compiled_rhs(values: dict):
    """The generated C derivatives (runtime mode) as a solve_ivp right-hand side via cffi."""
    ffi, lib = compile_library("rhs", '#include "eom_core.h"\n', RHS_CDEF)
    p = parameter_record(values)
    d = np.empty(64)
    lib.eom_prepare(ffi.from_buffer("double[]", p), ffi.from_buffer("double[]", d))
    pb, db = ffi.from_buffer("double[]", p), ffi.from_buffer("double[]", d)
    ub = ffi.from_buffer("double[]", np.array(INPUTS))
    buf = ffi.from_buffer

    def fun(t, x):
        xdot = np.empty(15)
        lib.eom_derivatives(pb, db, buf("double[]", np.ascontiguousarray(x, dtype=float)), ub,
                            buf("double[]", xdot))
        return xdot
    return fun


def equal_accuracy(stop_time: float, tolerance: float, repeats: int) -> dict:
    """Wall time per simulated second of scipy RK45 and of the C core, each at the cheapest
    setting whose final position is within tolerance (m) of a DOP853 rtol 1e-13 reference.
    scipy is timed whole with the vectorised numpy right-hand side, as its integrator alone
    (whole minus its right-hand-side evaluations at their own measured cost) and driving the
    compiled C derivatives through cffi; with evaluation counts."""
    from scipy.integrate import solve_ivp
    config, _ = configs.complete(TUMBLING_DRAINING)
    ref_body, vec = Body(config), NumpyRK4(config)
    x0 = ref_body.initial_state()
    ref = solve_ivp(lambda t, x: ref_body.derivatives(x, INPUTS), (0.0, stop_time), x0,
                    method="DOP853", rtol=1e-13, atol=1e-13)
    want = ref.y[10:13, -1]
    fun = lambda t, x: vec.derivatives(x, INPUTS)
    c_fun = compiled_rhs(TUMBLING_DRAINING)

    def solve(rtol, f=fun):
        return solve_ivp(f, (0.0, stop_time), x0, method="RK45", rtol=rtol, atol=rtol * 1e-3)

    def error(sol):
        return float(np.max(np.abs(sol.y[10:13, -1] - want)))

    rtol = next((r for r in (10.0 ** -k for k in range(3, 14)) if error(solve(r)) <= tolerance),
                None)
    if rtol is None:
        raise RuntimeError(f"scipy RK45 does not reach {tolerance} m at rtol 1e-13")
    sol, c_sol = solve(rtol), solve(rtol, c_fun)
    samples = int(round(stop_time / SAMPLE))
    T = np.full(samples, SAMPLE)

    cores: dict = {}

    def core_run(substeps):
        core = cores.get(substeps) or cores.setdefault(
            substeps, Core(dict(TUMBLING_DRAINING, substeps=substeps)))
        core.reset()
        core.run(T, INPUTS, outputs=False, states=False)
        return core

    substeps = next((m for m in (2 ** k for k in range(13))
                     if np.max(np.abs(core_run(m).state[10:13] - want)) <= tolerance), None)
    if substeps is None:
        raise RuntimeError(f"the C core does not reach {tolerance} m at 4096 substeps")
    x_mid = sol.y[:, len(sol.t) // 2]
    rhs_calls = 200

    def rhs_run():
        for _ in range(rhs_calls):
            fun(0.0, x_mid)

    t = interleaved({"scipy": lambda: solve(rtol), "scipy_c_rhs": lambda: solve(rtol, c_fun),
                     "core": lambda: core_run(substeps), "rhs": rhs_run}, repeats)
    rhs_us = scaled(t["rhs"], 1e6 / rhs_calls)
    per_s = 1e6 / stop_time
    whole = scaled(t["scipy"], per_s)
    integrator = {k: whole[k] - sol.nfev * rhs_us[k] / stop_time for k in ("min", "median")}
    core = scaled(t["core"], per_s)
    out = {"stop_time_s": stop_time, "tolerance_m": tolerance, "scipy_rtol": rtol,
           "scipy_nfev": int(sol.nfev), "scipy_c_rhs_nfev": int(c_sol.nfev),
           "rhs_us_per_call": rhs_us,
           "rhs_fraction": {k: sol.nfev * rhs_us[k] / stop_time / whole[k]
                            for k in ("min", "median")},
           "scipy_us_per_sim_s": whole, "scipy_integrator_us_per_sim_s": integrator,
           "scipy_c_rhs_us_per_sim_s": scaled(t["scipy_c_rhs"], per_s),
           "core_substep_s": SAMPLE / substeps, "core_substeps": substeps,
           "core_evaluations": 4 * substeps * samples, "core_us_per_sim_s": core,
           "scipy_error_m": error(sol), "scipy_c_rhs_error_m": error(c_sol),
           "core_error_m": float(np.max(np.abs(core_run(substeps).state[10:13] - want)))}
    out["integrator_reliable"] = integrator["min"] > 0 and integrator["median"] > 0
    out["speedup"] = ratio(whole, core)
    out["speedup_integrator_only"] = ratio(integrator, core) if out["integrator_reliable"] \
        else {"status": "unreliable: the integrator's share is not positive"}
    out["speedup_c_rhs"] = ratio(out["scipy_c_rhs_us_per_sim_s"], core)
    return out


def numpy_agreement() -> float:
    """Largest relative difference of the vectorised numpy RK4 from tests/reference.py after
    50 substeps (a check that the baseline computes the same thing)."""
    config, _ = configs.complete(dict(TUMBLING_DRAINING, substeps=1))
    vec, ref = NumpyRK4(config), Body(config)
    a = b = ref.initial_state()
    for _ in range(50):
        a, b = vec.sample(a, INPUTS, 0.01), ref.sample(b, INPUTS, 0.01)
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))

