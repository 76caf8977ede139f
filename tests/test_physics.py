"""The invariants of docs/model.md and the agreement with the independent reference.

The C target runs in-process (pyfmi_wrap.core: the generated C code, compiled); the Python target
runs the same checks over a shorter horizon (it is bit-identical to C: test_equivalence).
"""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from generators.generate import generate
from generators.pipeline import build_module
from generators.model import config as configs
from generators.model.variables import OUTPUT_SCALARS, STATE_SCALARS
from pyfmi_wrap.core import Core
from tests.reference import Body
from tests.scenarios import SOFTWARE_SCENARIOS
from tests.support import run_target

# columns of a run (outputs, then states); state names carry an "x." prefix
COL = {n: i for i, n in enumerate(OUTPUT_SCALARS + [f"x.{n}" for n in STATE_SCALARS])}
SYMMETRIC_I = [[2.0, 0.1, 0.0], [0.1, 3.0, 0.2], [0.0, 0.2, 4.0]]
FREE_BODY = {"initial_location": [30.0, 40.0, 10000.0], "initial_velocity": [200.0, 50.0, -30.0],
             "initial_body_rates": [0.3, -0.2, 0.25], "initial_euler": [0.2, -0.1, 1.0],
             "empty_inertia": SYMMETRIC_I, "full_inertia": [[2 * v for v in r] for r in SYMMETRIC_I],
             "celestial_longitude_greenwich": 12.0}


def cols(a, name, n=None):
    i = COL[name] if n is None else COL.get(f"{name}[1]", COL.get(f"{name}[1,1]"))
    return a[:, i] if n is None else a[:, i:i + n]


def dcm_fi(LG):
    c, s = np.cos(LG), np.sin(LG)
    z, o = np.zeros_like(LG), np.ones_like(LG)
    return np.stack([np.stack([c, s, z], -1), np.stack([-s, c, z], -1), np.stack([z, z, o], -1)], -2)


def free_run(substeps, samples, python=False):
    """A force-free, moment-free, constant-mass run: outputs+states (samples x 70)."""
    values = dict(FREE_BODY, substeps=substeps)
    T = np.full(samples, 0.01)
    if python:
        block = python_block(values)
        out = []
        for _ in range(samples):
            out.append(block.outputs([0.0] * 7) + block.state)
            block.update([0.0] * 7, 0.01)
        return np.array(out)
    y, x = Core(values).run(T, np.zeros(7))
    return np.hstack([y, x])


def python_block(values):
    config, _ = configs.complete(values)
    import tempfile
    folder = generate("python", build_module(config), tempfile.mkdtemp())
    spec = importlib.util.spec_from_file_location("eom6dof_block_test", folder / "eom6dof_block.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.Block()


def line_deviation(run):
    """Largest distance of the inertial position from its best straight line at constant speed."""
    Xi = np.einsum("nji,nj->ni", dcm_fi(cols(run, "x.LG")), cols(run, "x.Xf", 3))
    t = np.arange(len(run)) * 0.01
    A = np.vstack([np.ones_like(t), t]).T
    coef, *_ = np.linalg.lstsq(A, Xi, rcond=None)
    return np.max(np.linalg.norm(Xi - A @ coef, axis=1))


def momentum_energy_drift(run):
    I = np.array(SYMMETRIC_I) * (4.0 / 3.0)  # the default mass 1 sits at λ = 1/3
    C_bi = cols(run, "DCM_bi", 9).reshape(-1, 3, 3)
    wb = cols(run, "wb", 3)
    H = np.einsum("nji,jk,nk->ni", C_bi, I, wb)
    E = 0.5 * np.einsum("ni,ij,nj->n", wb, I, wb)
    return (np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0]),
            np.max(np.abs(E - E[0])) / E[0])


@pytest.mark.parametrize("substeps,line_tol,drift_tol", [(1, 1e-4, 1e-10), (10, 1e-3, 1e-9)])
def test_free_body_line_momentum_energy_c(substeps, line_tol, drift_tol):
    run = free_run(substeps, 60000)  # 600 s at T = 0.01
    assert line_deviation(run) < line_tol
    dH, dE = momentum_energy_drift(run)
    assert dH < drift_tol and dE < drift_tol


def test_free_body_python_target():
    run = free_run(1, 3000, python=True)  # 30 s: the Python target is bit-identical to C
    assert np.array_equal(run, free_run(1, 3000))
    assert line_deviation(run) < 1e-5
    assert max(momentum_energy_drift(run)) < 1e-11


def test_free_body_speed_is_constant():
    run = free_run(1, 6000)
    LG, Xf = cols(run, "x.LG"), cols(run, "x.Xf", 3)
    V_ecef = cols(run, "V_ECEF", 3)
    w = 7.292115e-05
    V_f_inertial = V_ecef + np.cross(np.array([0.0, 0.0, w]), Xf)
    speed = np.linalg.norm(np.einsum("nji,nj->ni", dcm_fi(LG), V_f_inertial), axis=1)
    assert np.max(np.abs(speed - speed[0])) / speed[0] < 1e-10


def test_mass_and_fuel_status():
    m0, me, m_dot, T = 1.6, 0.5, -0.4, 0.01
    values = {"initial_mass": m0, "empty_mass": me, "full_mass": 2.0, "substeps": 4,
              "empty_inertia": [[1.0, 0.1, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]],
              "full_inertia": [[3.0, 0.2, 0.0], [0.0, 5.0, 0.1], [0.0, 0.0, 4.0]],
              "initial_body_rates": [0.3, -0.2, 0.1]}
    u = np.array([0.0, 0.0, 0.0, 0.01, 0.0, -0.02, m_dot])
    y, x = Core(values).run(np.full(500, T), u)
    t = np.arange(500) * T
    m = x[:, 14]
    assert np.allclose(m, np.clip(m0 + m_dot * t, me, 2.0), rtol=0, atol=1e-12)
    fuel = y[:, COL["Fuel"]]
    empty_at = (m0 - me) / -m_dot  # 2.75 s
    assert set(fuel[t < empty_at - 1e-9]) == {0.0} and set(fuel[t > empty_at + 1e-9]) == {-1.0}
    assert np.all(m[fuel == -1.0] == me)
    # Empty: the inertia stays at I_e, but the raw flow's İ still acts on dwb.
    config, _ = configs.complete(values)
    Ie, If = np.array(config["empty_inertia"]), np.array(config["full_inertia"])
    Idot = (If - Ie) / (2.0 - me) * m_dot
    j = np.argmax(fuel == -1.0) + 10
    wb = y[j, COL["wb[1]"]:COL["wb[1]"] + 3]
    M = u[3:6]
    dwb = np.linalg.solve(Ie.T, (M - Idot @ wb) - np.cross(wb, Ie @ wb))
    assert np.allclose(y[j, COL["dwb[1]"]:COL["dwb[1]"] + 3], dwb, rtol=1e-13, atol=1e-16)


@pytest.mark.parametrize("lat,lon,h", [(90.0, 0.0, 0.0), (-90.0, 123.0, 5000.0),
                                       (89.9999999, 180.0, 1e5), (-45.0, -180.0, -100.0),
                                       (0.0, 179.99999, 20.0), (12.5, -33.0, 4e5),
                                       (-89.99, -179.5, 1.0)])
def test_lla_round_trip(lat, lon, h):
    """initial_location -> Xf (LLA->ECEF) -> LLA output, all through the generated code."""
    y, _ = Core({"initial_location": [lat, lon, h]}).run([0.01], np.zeros(7))
    got = y[0, COL["LLA[1]"]:COL["LLA[1]"] + 3]
    assert abs(got[0] - lat) <= 1e-12
    if abs(lat) < 90.0:  # the longitude of a pole is any
        dlon = (got[1] - lon + 180.0) % 360.0 - 180.0
        assert abs(dlon) <= 1e-12
    assert abs(got[2] - h) <= 1e-6


def test_initial_relative_rates_are_the_given_ones():
    values = dict(FREE_BODY)
    y, _ = Core(values).run([0.01], np.zeros(7))
    assert np.allclose(y[0, COL["wb_rel[1]"]:COL["wb_rel[1]"] + 3], values["initial_body_rates"],
                       rtol=0, atol=1e-15)


@pytest.mark.parametrize("scenario", SOFTWARE_SCENARIOS, ids=lambda s: s.name)
def test_generated_code_matches_independent_reference(scenario, tmp_path):
    n = 100 if scenario.name == "defaults" else scenario.samples  # the reference is numpy-slow
    rows = scenario.rows(n)
    got = run_target("c", scenario.config, rows, tmp_path)
    config, _ = configs.complete(scenario.config)
    ref = Body(config).run(rows)
    # relative to the size of each port over the run (a rate of 1e-28 is rounding noise)
    port = [n.split("[")[0] for n in COL]
    size = {p: np.max(np.abs(ref[:, [i for i, q in enumerate(port) if q == p]])) for p in port}
    scale = np.array([size[p] for p in port])
    scale[COL["LLA[3]"]] = config["equatorial_radius"]  # an altitude is a difference of radii
    err = np.abs(got - ref) / (np.abs(ref) + scale + 1e-300)
    assert err.max() <= 1e-12, f"max relative error {err.max():.3e}"


def test_fourth_order_convergence():
    """Halving the substep cuts the error against DOP853 (rtol 1e-12) by about 16."""
    values = {"initial_body_rates": [0.8, -0.6, 0.5], "initial_velocity": [150.0, 20.0, -10.0],
              "initial_location": [20.0, 10.0, 2000.0], "initial_mass": 1.5,
              "empty_inertia": [[1.0, 0.1, 0.0], [0.1, 2.0, 0.0], [0.0, 0.0, 3.0]],
              "full_inertia": [[2.0, 0.2, 0.0], [0.2, 4.0, 0.0], [0.0, 0.0, 5.0]]}
    u = np.array([20.0, -5.0, 10.0, 0.2, -0.1, 0.05, -0.05])
    T, samples = 1.0, 5
    config, _ = configs.complete(values)
    body = Body(config)
    x0 = body.initial_state()
    sol = solve_ivp(lambda t, x: body.derivatives(x, u), (0, T * samples), x0, method="DOP853",
                    rtol=1e-13, atol=1e-12)
    exact = sol.y[:, -1]
    scale = np.maximum(np.abs(exact), 1.0)
    errors = []
    for M in (4, 8, 16):
        core = Core(dict(values, substeps=M))
        core.run(np.full(samples, T), u, outputs=False, states=False)
        errors.append(np.max(np.abs(core.state - exact) / scale))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(13 <= r <= 19 for r in ratios), (errors, ratios)
