"""An independent reference of docs/model.md: numpy matrices and libm, apart from the IR model.

It shares nothing with generators/ but the variable names of the configuration. It gives the
same RK4 scheme (for comparisons at the 1e-12 level) and the continuous ODE (for scipy's
high-accuracy integrators).
"""
from __future__ import annotations

import math

import numpy as np


class Body:
    def __init__(self, config: dict):
        c = config
        self.R = c["equatorial_radius"]
        self.f = c["flattening"]
        self.wE = c["planet_rotation_rate"]
        self.e2 = self.f * (2 - self.f)
        self.b = self.R * (1 - self.f)
        self.ep2 = self.e2 / (1 - self.e2)
        self.me, self.mf = c["empty_mass"], c["full_mass"]
        self.Ie = np.array(c["empty_inertia"], dtype=float)
        self.If = np.array(c["full_inertia"], dtype=float)
        self.substeps = int(c["substeps"])
        self.sample_time = c["sample_time"]
        self.c = c
        self.omega_e = np.array([0.0, 0.0, self.wE])

    # ------------------------------------------------------------ frames
    @staticmethod
    def dcm_of_quaternion(q):
        q0, q1, q2, q3 = np.asarray(q) / np.linalg.norm(q)
        return np.array([
            [q0**2 + q1**2 - q2**2 - q3**2, 2 * (q1 * q2 + q0 * q3), 2 * (q1 * q3 - q0 * q2)],
            [2 * (q1 * q2 - q0 * q3), q0**2 - q1**2 + q2**2 - q3**2, 2 * (q2 * q3 + q0 * q1)],
            [2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1), q0**2 - q1**2 - q2**2 + q3**2]])

    @staticmethod
    def quaternion_of_dcm(C):
        tr = np.trace(C)
        if tr > 0:
            w = 0.5 * math.sqrt(1 + tr)
            q = [w, (C[1, 2] - C[2, 1]) / (4 * w), (C[2, 0] - C[0, 2]) / (4 * w),
                 (C[0, 1] - C[1, 0]) / (4 * w)]
        else:
            k = int(np.argmax(np.diag(C)))
            i, j = (k + 1) % 3, (k + 2) % 3
            v = 0.5 * math.sqrt(max(1 + C[k, k] - C[i, i] - C[j, j], 0))
            q = [0.0] * 4
            q[k + 1] = v
            q[0] = (C[i, j] - C[j, i]) / (4 * v)
            q[i + 1] = (C[k, i] + C[i, k]) / (4 * v)
            q[j + 1] = (C[k, j] + C[j, k]) / (4 * v)
        q = np.array(q)
        return -q if q[0] < 0 else q

    @staticmethod
    def dcm_ef(mu, l, sm=None, cm=None):
        """C_ef; sm, cm: sin and cos of mu when known more accurately than from mu (near a
        pole a double mu next to pi/2 leaves cos mu only a few correct digits)."""
        sm = math.sin(mu) if sm is None else sm
        cm = math.cos(mu) if cm is None else cm
        sl, cl = math.sin(l), math.cos(l)
        return np.array([[-sm * cl, -sm * sl, cm], [-sl, cl, 0.0], [-cm * cl, -cm * sl, -sm]])

    @staticmethod
    def dcm_fi(LG):
        c, s = math.cos(LG), math.sin(LG)
        return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])

    @staticmethod
    def dcm_be(phi, theta, psi):
        def rx(a):
            return np.array([[1, 0, 0], [0, math.cos(a), math.sin(a)], [0, -math.sin(a), math.cos(a)]])

        def ry(a):
            return np.array([[math.cos(a), 0, -math.sin(a)], [0, 1, 0], [math.sin(a), 0, math.cos(a)]])

        def rz(a):
            return np.array([[math.cos(a), math.sin(a), 0], [-math.sin(a), math.cos(a), 0], [0, 0, 1]])
        return rx(phi) @ ry(theta) @ rz(psi)

    # ------------------------------------------------------------ geodesy
    def radii(self, mu, sm=None):
        w = 1 - self.e2 * (math.sin(mu) if sm is None else sm) ** 2
        return self.R / math.sqrt(w), self.R * (1 - self.e2) / w ** 1.5

    def lla_to_ecef(self, mu, l, h):
        N, _ = self.radii(mu)
        return np.array([(N + h) * math.cos(mu) * math.cos(l), (N + h) * math.cos(mu) * math.sin(l),
                         (N * (1 - self.e2) + h) * math.sin(mu)])

    def ecef_to_lla(self, X):
        """(mu, l, h, sin mu, cos mu): Bowring's recursion, 32 passes; sin and cos of mu from
        the last pass's vector (Z, D), accurate near the poles too."""
        x, y, z = X
        s = math.hypot(x, y)
        l = math.atan2(y, x)
        beta = math.atan2(z, (1 - self.f) * s)
        for _ in range(32):
            Z = z + self.ep2 * self.b * math.sin(beta) ** 3
            D = s - self.e2 * self.R * math.cos(beta) ** 3
            mu = math.atan2(Z, D)
            beta = math.atan2((1 - self.f) * math.sin(mu), math.cos(mu))
        r = math.hypot(D, Z)
        sm, cm = (Z / r, D / r) if r > 0 else (math.sin(mu), math.cos(mu))
        cm = cm if cm != 0 else math.cos(math.pi / 2)  # on the axis, as docs/model.md says
        N, _ = self.radii(mu, sm)
        h = s * cm + (z + self.e2 * N * sm) * sm - N
        if abs(mu) > math.pi / 2:
            mu = math.copysign(math.pi, mu) - mu
            l += math.pi
            sm, cm = math.sin(mu), math.cos(mu)
        l = (l + math.pi) % (2 * math.pi) - math.pi if abs(l) > math.pi else l
        return mu, l, h, sm, cm

    # ------------------------------------------------------------ the block
    def initial_state(self):
        c = self.c
        mu, l = math.radians(c["initial_location"][0]), math.radians(c["initial_location"][1])
        Xf = self.lla_to_ecef(mu, l, c["initial_location"][2])
        Vb = np.array(c["initial_velocity"], dtype=float)
        q = self.quaternion_of_dcm(self.dcm_be(*c["initial_euler"]) @ self.dcm_ef(mu, l))
        m = min(max(c["initial_mass"], self.me), self.mf)
        C = self.dcm_of_quaternion(q)
        _, planet, transport = self.rate_terms(C, Xf, Vb)
        wb = np.array(c["initial_body_rates"], dtype=float) + planet + transport
        return np.concatenate([Vb, wb, q, Xf, [math.radians(c["celestial_longitude_greenwich"]), m]])

    def rate_terms(self, C, Xf, Vb):
        mu, l, h, sm, cm = self.ecef_to_lla(Xf)
        C_be = C @ self.dcm_ef(mu, l, sm, cm).T
        VN, VE, _ = C_be.T @ Vb
        N, Mr = self.radii(mu, sm)
        omega_ned = np.array([VE / (N + h), -VN / (Mr + h), -VE * (sm / cm) / (N + h)])
        return C_be, C @ self.omega_e, C_be @ omega_ned

    def inertia(self, m):
        lam = min(max((m - self.me) / (self.mf - self.me), 0.0), 1.0)
        return self.Ie * (1 - lam) + self.If * lam

    def derivatives(self, x, u):
        Vb, wb, q, Xf, m = x[0:3], x[3:6], x[6:10], x[10:13], x[14]
        F, M, m_dot = u[0:3], u[3:6], u[6]
        C = self.dcm_of_quaternion(q)
        I = self.inertia(m)
        Idot = (self.If - self.Ie) / (self.mf - self.me) * m_dot
        a = F / m - np.cross(wb + C @ self.omega_e, Vb) \
            - C @ np.cross(self.omega_e, np.cross(self.omega_e, Xf))
        eps = 2.220446049250313e-16
        a = np.where(np.abs(a) <= eps, 0.0, a - np.sign(a) * eps)
        moment = (M - Idot @ wb) - np.cross(wb, I @ wb)
        wdot = np.linalg.solve(I.T, moment)  # the row vector divided on the right by I
        p, qq, r = wb - C @ self.omega_e
        Omega = np.array([[0, -p, -qq, -r], [p, 0, r, -qq], [qq, -r, 0, p], [r, qq, -p, 0]])
        qdot = 0.5 * Omega @ (q / np.linalg.norm(q))
        held = (m <= self.me and m_dot <= 0) or (m >= self.mf and m_dot >= 0)
        return np.concatenate([a, wdot, qdot, C.T @ Vb, [self.wE, 0.0 if held else m_dot]])

    def outputs(self, x, u):
        Vb, wb, q, Xf, LG, m = x[0:3], x[3:6], x[6:10], x[10:13], x[13], x[14]
        C = self.dcm_of_quaternion(q)
        mu, l, h, sm, cm = self.ecef_to_lla(Xf)
        C_be, planet, transport = self.rate_terms(C, Xf, Vb)
        euler = [math.atan2(C_be[1, 2], C_be[2, 2]), math.asin(min(max(-C_be[0, 2], -1), 1)),
                 math.atan2(C_be[0, 1], C_be[0, 0])]
        xdot = self.derivatives(x, u)
        fuel = 1.0 if m >= self.mf else (-1.0 if m <= self.me else 0.0)
        return np.concatenate([C.T @ Vb, Xf, [math.degrees(mu), math.degrees(l), h], euler,
                               (C @ self.dcm_fi(LG)).ravel(), C_be.ravel(),
                               self.dcm_ef(mu, l, sm, cm).ravel(), Vb, wb - planet - transport, wb,
                               xdot[3:6], xdot[0:3], [fuel]])

    def sample(self, x, u, T):
        """One sample: M classical RK4 substeps, the mass clamped after each."""
        T = self.sample_time if self.sample_time > 0 else T
        h = T / self.substeps
        u = np.asarray(u, dtype=float)
        for _ in range(self.substeps):
            k1 = self.derivatives(x, u)
            k2 = self.derivatives(x + h / 2 * k1, u)
            k3 = self.derivatives(x + h / 2 * k2, u)
            k4 = self.derivatives(x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            x[14] = min(max(x[14], self.me), self.mf)
        return x

    def run(self, rows):
        """Outputs and states (samples x 70), as the harnesses write them."""
        x = self.initial_state()
        out = []
        for r in rows:
            T, u = r[0], np.asarray(r[1:8], dtype=float)
            out.append(np.concatenate([self.outputs(x, u), x]))
            x = self.sample(x, u, T)
        return np.array(out)
