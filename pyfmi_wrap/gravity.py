"""WGS84 gravitation with J2, for closing the loop around the block.

The block applies no gravity of its own: its equations carry the rotating frame's Coriolis,
transport and centrifugal terms, so what it needs from outside is the *gravitation* (the
attraction of the planet's mass), not the gravity of a plumb line (gravitation + centrifugal).
This module computes exactly that, from the standard zonal J2 expansion:

    g = -GM/r^2 · [ (1 + 1.5 J2 (a/r)^2 (1 - 5 s^2)) · x/r,
                    (1 + 1.5 J2 (a/r)^2 (1 - 5 s^2)) · y/r,
                    (1 + 1.5 J2 (a/r)^2 (3 - 5 s^2)) · z/r ],   s = z/r

in planet-fixed (ECEF) axes, and in body axes from the block's own DCM outputs
(C_bf = DCM_be · DCM_ef). A closed loop is one line::

    simulate(cfg, 60, 0.01, inputs=lambda t, y: {"F": gravity.body_force(y, mass)})

A force held over each communication step lags a rotating body by half a step (an error of
about |ω × g|·step/2 in the acceleration, first order in the step); ``lead=step/2`` evaluates
the force at the pose predicted half a step ahead, which makes the loop second order
(docs/validation.md measures both).
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

GM = 3.986004418e14          # m^3/s^2, WGS84 (EGM96) gravitational parameter
J2 = 1.08262998905e-3        # WGS84 EGM second zonal harmonic (unnormalised)
A = 6378137.0                # m, WGS84 semi-major axis (the reference radius of J2)
OMEGA_E = 7.292115e-05       # rad/s, WGS84 rotation rate (the block's default)


def _vector(x, name, n=3):
    v = np.asarray(x, dtype=float)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be {n} finite values, got {x!r}")
    return v


def _matrix(x, name):
    m = np.asarray(x, dtype=float)
    if m.shape == (9,):
        m = m.reshape(3, 3)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise ValueError(f"{name} must be a finite 3x3 matrix, got {x!r}")
    return m


def _positive(x, name):
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {x!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be finite and > 0, got {x!r}")
    return v


def gravitation_ecef(X, *, gm: float = GM, j2: float = J2, a: float = A) -> np.ndarray:
    """Gravitational acceleration (m/s^2, ECEF axes) at the ECEF position X (m).

    Gravitation only: no centrifugal term (the block's equations carry it)."""
    X = _vector(X, "X_ECEF")
    gm, a = _positive(gm, "gm"), _positive(a, "a")
    j2 = float(j2)
    if not np.isfinite(j2):
        raise ValueError(f"j2 must be finite, got {j2!r}")
    r = float(np.sqrt(X @ X))
    if not r > 0:
        raise ValueError("X_ECEF is the planet's centre: gravitation is undefined there")
    s2 = (X[2] / r) ** 2
    k = 1.5 * j2 * (a / r) ** 2
    scale = np.array([1.0 + k * (1.0 - 5.0 * s2), 1.0 + k * (1.0 - 5.0 * s2),
                      1.0 + k * (3.0 - 5.0 * s2)])
    return -gm / (r * r) * scale * X / r


def _get(y, name):
    if isinstance(y, Mapping):
        if name not in y:
            raise ValueError(f"the outputs lack {name} (pass the block's outputs, e.g. the "
                             f"callable's y)")
        return y[name]
    if not hasattr(y, name):
        raise ValueError(f"the outputs lack {name} (pass the block's outputs, e.g. the "
                         f"callable's y)")
    return getattr(y, name)


def dcm_body_from_ecef(y) -> np.ndarray:
    """C_bf = DCM_be · DCM_ef from the block's outputs (ECEF to body axes)."""
    return _matrix(_get(y, "DCM_be"), "DCM_be") @ _matrix(_get(y, "DCM_ef"), "DCM_ef")


def _rotation(axis_angle):
    """The rotation matrix R = exp([θ]×) (Rodrigues), θ the axis-angle vector."""
    th = float(np.sqrt(axis_angle @ axis_angle))
    K = np.array([[0.0, -axis_angle[2], axis_angle[1]], [axis_angle[2], 0.0, -axis_angle[0]],
                  [-axis_angle[1], axis_angle[0], 0.0]])
    if th < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(th) / th * K + (1.0 - np.cos(th)) / th ** 2 * K @ K


def gravitation_body(y, *, lead: float = 0.0, planet_rotation_rate: float = OMEGA_E,
                     **constants) -> np.ndarray:
    """Gravitational acceleration (m/s^2) in body axes from the block's outputs y
    (an Outputs, or a mapping with X_ECEF, DCM_be, DCM_ef; with lead > 0 also V_ECEF and wb).

    lead (s): evaluate at the pose predicted that far ahead with the current velocity and
    rates held (position X + V_ECEF·lead; attitude turned by the body rates relative to the
    planet, wb - C_bf·[0, 0, planet_rotation_rate], over lead). planet_rotation_rate must be
    the block's; it is used only when lead > 0."""
    lead = float(lead)
    if not (np.isfinite(lead) and lead >= 0):
        raise ValueError(f"lead must be finite and >= 0, got {lead!r}")
    X = _vector(_get(y, "X_ECEF"), "X_ECEF")
    C = dcm_body_from_ecef(y)
    if lead > 0:
        w_e = float(planet_rotation_rate)
        if not np.isfinite(w_e):
            raise ValueError(f"planet_rotation_rate must be finite, got {w_e!r}")
        V = _vector(_get(y, "V_ECEF"), "V_ECEF")
        wb = _vector(_get(y, "wb"), "wb")
        w_rel = wb - C[:, 2] * w_e
        # body axes turn by w_rel·lead: vectors fixed in ECEF appear turned by the opposite
        C = _rotation(-w_rel * lead) @ C
        X = X + V * lead
    return C @ gravitation_ecef(X, **constants)


def body_force(y, mass, *, lead: float = 0.0, planet_rotation_rate: float = OMEGA_E,
               **constants) -> np.ndarray:
    """The gravitational force m·g (N, body axes) for the block's F input."""
    return _positive(mass, "mass") * gravitation_body(
        y, lead=lead, planet_rotation_rate=planet_rotation_rate, **constants)
