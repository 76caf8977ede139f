"""The block against JSBSim, an independent 6-DOF engine (docs/validation.md).

The gravitation helper against JSBSim's WGS84/J2 gravitation; the initial-condition mapping at
t = 0; the study behind the committed figures (re-run here, checked against the bounds that
docs/validation.md states and against the committed data the figures were drawn from).
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from pyfmi_wrap import gravity, validation as v
from pyfmi_wrap.block import Block
from pyfmi_wrap.simulate import simulate

FIGURES = Path(__file__).resolve().parent.parent / "docs" / "figures"
LBF = 0.45359237 * 9.80665  # N per lbf (exact definitions)


def jsbsim_gravitation(body):
    """JSBSim's gravitation (m/s^2, ECEF) from its weight force (body axes, lbf)."""
    fdm = body.fdm
    W = np.array([fdm[f"forces/fb{k}-weight-lbs"] for k in "xyz"])
    g_body = W / fdm["inertia/mass-slugs"] * v.FT
    return body.state()["DCM_bf"].T @ g_body, g_body


SITES = [(lat, lon, h) for lat in (0.0, 30.0, 45.0, -60.0, 89.9)
         for lon, h in ((7.0, 0.0), (-120.0, 10000.0), (80.0, 400000.0))]


def _at(site, **kw):
    return v.JSBSimBody(dict(v.BODY, initial_location=list(site)), 0.01, **kw)


# ------------------------------------------------------------------ Task A: gravitation
def test_gravitation_equals_jsbsims_j2_gravitation():
    """Same constants (written into JSBSim's planet): agreement to rounding."""
    for site in SITES:
        body = _at(site)
        try:
            g_jsb, _ = jsbsim_gravitation(body)
            g = gravity.gravitation_ecef(body.state()["X_ECEF"])
        finally:
            body.close()
        assert np.linalg.norm(g - g_jsb) <= 1e-12 * np.linalg.norm(g_jsb), site


def test_gravitation_against_jsbsims_own_constants():
    """JSBSim's built-in Earth (GM 14.0764417572e15 ft^3/s^2, J2 1.08262982e-3, its WGS84
    axes in feet) differs from ours by ~1e-10 relative: 1e-8 m/s^2 bounds it. A centrifugal
    term (~0.03 m/s^2 at the equator) would be three million times the bound."""
    for site in SITES:
        body = _at(site, planet_file=False)
        try:
            g_jsb, _ = jsbsim_gravitation(body)
            g = gravity.gravitation_ecef(body.state()["X_ECEF"])
        finally:
            body.close()
        assert np.linalg.norm(g - g_jsb) < 1e-8, site


@pytest.mark.parametrize("case", list(v.CASES))
def test_body_force_from_the_blocks_outputs_equals_jsbsims_weight(case):
    config = v.CASES[case][0]
    body = v.JSBSimBody(config, 0.01)
    try:
        _, g_body = jsbsim_gravitation(body)
    finally:
        body.close()
    with Block(config, backend="core") as blk:
        y = blk.outputs
    m = config["initial_mass"]
    F = gravity.body_force(y, m)
    assert np.linalg.norm(F - m * g_body) <= 1e-12 * np.linalg.norm(m * g_body)
    assert np.allclose(gravity.gravitation_body(y.as_dict() | {
        "X_ECEF": y.X_ECEF, "DCM_be": y.DCM_be, "DCM_ef": y.DCM_ef}), g_body, rtol=1e-12)


def test_lead_predicts_the_force_half_a_step_on():
    """The force at the pose predicted ``lead`` ahead vs the force at the block's actual pose
    then: second order in the lead, where holding the force is first order."""
    config = v.GRAVITY_FLIGHT
    with Block(dict(config, substeps=20), backend="core") as blk:
        y0 = blk.outputs
        g0 = gravity.gravitation_body(y0)
        errors = {}
        for h in (0.02, 0.01):
            blk.reset()
            blk.update(np.zeros(7), h)
            g1 = gravity.gravitation_body(blk.outputs)
            errors[h] = (np.linalg.norm(g0 - g1),
                         np.linalg.norm(gravity.gravitation_body(y0, lead=h) - g1))
    held, led = zip(*(errors[h] for h in (0.02, 0.01)))
    assert 1.8 < held[0] / held[1] < 2.2          # first order
    assert 3.5 < led[0] / led[1] < 4.5            # second order
    assert led[1] < 0.01 * held[1]


@pytest.mark.parametrize("call, message", [
    (lambda: gravity.gravitation_ecef([1.0, 2.0]), "X_ECEF must be 3 finite"),
    (lambda: gravity.gravitation_ecef([np.nan, 0.0, 7e6]), "X_ECEF must be 3 finite"),
    (lambda: gravity.gravitation_ecef([0.0, 0.0, 0.0]), "planet's centre"),
    (lambda: gravity.gravitation_ecef([7e6, 0.0, 0.0], gm=-1.0), "gm must be finite and > 0"),
    (lambda: gravity.body_force({"X_ECEF": [7e6, 0, 0]}, 1.0), "lack DCM_be"),
    (lambda: gravity.body_force({"X_ECEF": [7e6, 0, 0], "DCM_be": np.eye(3),
                                 "DCM_ef": np.eye(3)}, 0.0), "mass must be finite and > 0"),
    (lambda: gravity.body_force({"X_ECEF": [7e6, 0, 0], "DCM_be": np.eye(2),
                                 "DCM_ef": np.eye(3)}, 1.0), "DCM_be must be a finite 3x3"),
    (lambda: gravity.body_force({"X_ECEF": [7e6, 0, 0], "DCM_be": np.eye(3),
                                 "DCM_ef": np.eye(3)}, 1.0, lead=-0.1), "lead must be"),
    (lambda: gravity.body_force({"X_ECEF": [7e6, 0, 0], "DCM_be": np.eye(3),
                                 "DCM_ef": np.eye(3)}, 1.0, lead=0.1), "lack V_ECEF"),
])
def test_bad_input_is_refused(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# ------------------------------------------------------------------ Task B: JSBSim
@pytest.mark.parametrize("case", list(v.CASES))
def test_both_start_from_the_same_state(case):
    """The ic/ mapping (geodetic position, Euler angles, body velocity, NED-relative rates
    turned into JSBSim's ECEF-relative ones) and the inertia tensor, checked at t = 0; and the
    equations themselves: both engines' derivatives at that state (the body acceleration
    relative to the planet, Vb', with its Coriolis and centrifugal terms, and the inertial
    angular acceleration with the full tensor), before any integration."""
    config, with_gravity, inputs = v.CASES[case]
    body = v.JSBSimBody(config, 0.01, gm=gravity.GM if with_gravity else v.NO_GM,
                        inputs=inputs)
    try:
        theirs, J = body.state(), body.inertia()
        assert [body.fdm[p] for p in v.INTEGRATOR_PROPERTIES] == [3.0] * 4  # AB2 everywhere
    finally:
        body.close()
    ours = v._row(v.block_run(config, 0.01, with_gravity=with_gravity, inputs=inputs,
                              step=0.01, lead=0.0), 0)  # the force at this very state
    d = v.differences(ours, theirs)
    assert d["position"] < 1e-3           # m
    assert d["attitude"] < 1e-9           # rad
    assert d["rates"] < 1e-12             # rad/s (inertial body rates)
    assert d["velocity"] < 1e-9           # m/s
    assert np.abs(J - np.array(v.INERTIA)).max() < 1e-12 * np.abs(J).max()
    for k in ("Ab", "dwb"):
        assert np.linalg.norm(ours[k] - theirs[k]) < 1e-12 * np.linalg.norm(theirs[k]), k


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("validation")
    csv_path, pngs = v.make(folder)
    return v.read_csv(csv_path), csv_path, pngs


# the bounds of docs/validation.md (max over 120 s, JSBSim at dt = 0.0025 s, AB2)
BOUNDS = {"gravity": {"position": 2e-3, "attitude": 5e-6, "rates": 1e-7},
          "tumble": {"position": 5e-5, "attitude": 2e-4, "rates": 2e-5},
          "powered": {"position": 4e-3, "attitude": 7e-5, "rates": 2.5e-6}}


@pytest.mark.parametrize("case", list(v.CASES))
def test_differences_within_the_stated_bounds(study, case):
    result = study[0][case]
    for q, bound in BOUNDS[case].items():
        assert max(r[q] for r in result[min(result)]) < bound, q


@pytest.mark.parametrize("case", list(v.CASES))
def test_attitude_and_rates_converge_as_jsbsims_second_order(study, case):
    for q in ("attitude", "rates"):
        assert 1.9 < v.order(study[0][case], q) < 2.1, q


def test_powered_position_converges_as_jsbsims_second_order(study):
    assert 1.9 < v.order(study[0]["powered"], "position") < 2.1


def test_position_difference_is_jsbsims_start_up_step(study):
    """JSBSim starts its Adams-Bashforth history with the first derivative repeated, so its
    first position step is Euler's: an error of g·dt²/2 that then stays. Above the closed
    loop's own floor (~1e-3 m) the position difference is exactly that."""
    runs = study[0]["gravity"]
    g = np.linalg.norm(gravity.gravitation_ecef(
        geodetic(*v.GRAVITY_FLIGHT["initial_location"])))
    for dt in (0.02, 0.04):
        peak = max(r["position"] for r in runs[dt])
        assert abs(peak / (0.5 * g * dt * dt) - 1.0) < 0.1, dt
    assert 1.8 < v.order({dt: runs[dt] for dt in (0.02, 0.04)}, "position") < 2.2


def geodetic(lat, lon, h):
    return v.geodetic_to_ecef(np.radians(lat), np.radians(lon), h, gravity.A,
                              v.WGS84_FLATTENING)


def test_closed_loop_force_held_is_first_order_midpoint_second(study):
    assert 0.9 < v.order(study[0]["loop-held"], "position") < 1.1
    assert 1.8 < v.order(study[0]["loop-midpoint"], "position") < 2.2


def test_committed_figures_show_the_current_data(study):
    """The committed CSV equals the study re-run now (JSBSim and the block are deterministic;
    the tolerance, 1e-6 relative, covers another platform's rounding), and every committed PNG
    records the SHA-256 of the committed CSV it was drawn from."""
    from PIL import Image
    committed = FIGURES / "validation_data.csv"
    with open(committed, newline="") as f:
        old = list(csv.reader(f))
    with open(study[1], newline="") as f:
        new = list(csv.reader(f))
    assert old[0] == new[0] and len(old) == len(new)
    # positions carry the rounding drift of ECEF/ECI coordinates (~1e-5 m over a flight), which
    # another build of JSBSim may round differently: 1e-5 m absolute for them
    atol = np.array([{"time": 0.0, "position": 1e-5, "velocity": 1e-6}.get(n, 1e-12)
                     for n in old[0][2:]])
    for a, b in zip(old[1:], new[1:]):
        assert a[:2] == b[:2]
        x, y = np.array(a[2:], dtype=float), np.array(b[2:], dtype=float)
        assert np.all(np.abs(x - y) <= atol + 1e-6 * np.abs(y)), (a, b)
    digest = v.sha256(committed)
    for png in study[2]:
        with Image.open(FIGURES / png.name) as im:
            assert im.text.get("Source-CSV-SHA256") == digest, png.name


def test_simulate_callable_sees_the_current_state():
    """The callable at t sees the outputs of the state at t (computed with the previous
    inputs), not those of the state one step before."""
    seen = []

    def f(t, y):
        seen.append(float(y.X_ECEF[2]))
        return {"F": [0.0, 0.0, 0.0]}
    r = simulate({"initial_location": [45.0, 7.0, 10000.0], "initial_velocity": [0, 0, 100.0]},
                 0.3, 0.1, f, backend="core", progress=False)
    assert seen == list(r["X_ECEF[3]"])
