"""What a user would write in numpy: the equations of motion as matrix and vector operations,
classical RK4 with the mass clamped after each substep. Written for the benchmark from the
equations (docs/model.md), independent of the generator and of tests/reference.py."""
from __future__ import annotations

import numpy as np

EPS = np.finfo(float).eps


def cross(a, b):
    """a x b of two 3-vectors (np.cross costs about 15 µs a call on 3-vectors, ten times
    this)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


class NumpyRK4:
    def __init__(self, config: dict):
        c = config
        self.w_e = float(c["planet_rotation_rate"])
        self.Omega_e = np.array([0.0, 0.0, self.w_e])
        self.m_empty, self.m_full = float(c["empty_mass"]), float(c["full_mass"])
        self.I_empty = np.array(c["empty_inertia"], dtype=float)
        self.I_full = np.array(c["full_inertia"], dtype=float)
        self.dI_dm = (self.I_full - self.I_empty) / (self.m_full - self.m_empty)
        self.substeps = int(c["substeps"])
        self.sample_time = float(c["sample_time"])

    @staticmethod
    def dcm(q):
        """Earth to body direction cosines of a (normalised) quaternion."""
        q0, q1, q2, q3 = q / np.sqrt(q @ q)
        return np.array([
            [q0*q0 + q1*q1 - q2*q2 - q3*q3, 2*(q1*q2 + q0*q3), 2*(q1*q3 - q0*q2)],
            [2*(q1*q2 - q0*q3), q0*q0 - q1*q1 + q2*q2 - q3*q3, 2*(q2*q3 + q0*q1)],
            [2*(q1*q3 + q0*q2), 2*(q2*q3 - q0*q1), q0*q0 - q1*q1 - q2*q2 + q3*q3]])

    def derivatives(self, x, u):
        V, w, q, X, m = x[0:3], x[3:6], x[6:10], x[10:13], x[14]
        F, M, m_dot = u[0:3], u[3:6], u[6]
        C = self.dcm(q)
        lam = min(max((m - self.m_empty) / (self.m_full - self.m_empty), 0.0), 1.0)
        I = self.I_empty + lam * (self.I_full - self.I_empty)
        w_e_b = C @ self.Omega_e
        a = F / m - cross(w + w_e_b, V) - C @ cross(self.Omega_e, cross(self.Omega_e, X))
        a = np.where(np.abs(a) <= EPS, 0.0, a - np.copysign(EPS, a))
        w_dot = np.linalg.solve(I.T, M - (self.dI_dm * m_dot) @ w - cross(w, I @ w))
        p, r_q, r = w - w_e_b
        Om = np.array([[0.0, -p, -r_q, -r], [p, 0.0, r, -r_q], [r_q, -r, 0.0, p],
                       [r, r_q, -p, 0.0]])
        q_dot = 0.5 * Om @ (q / np.sqrt(q @ q))
        held = (m <= self.m_empty and m_dot <= 0) or (m >= self.m_full and m_dot >= 0)
        out = np.empty(15)
        out[0:3], out[3:6], out[6:10], out[10:13] = a, w_dot, q_dot, C.T @ V
        out[13], out[14] = self.w_e, 0.0 if held else m_dot
        return out

    def sample(self, x, u, T):
        h = (self.sample_time if self.sample_time > 0 else T) / self.substeps
        f = self.derivatives
        for _ in range(self.substeps):
            k1 = f(x, u)
            k2 = f(x + 0.5 * h * k1, u)
            k3 = f(x + 0.5 * h * k2, u)
            k4 = f(x + h * k3, u)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            x[14] = min(max(x[14], self.m_empty), self.m_full)
        return x
