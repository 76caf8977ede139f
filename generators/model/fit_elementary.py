"""Derive the polynomial coefficients and split constants used by ``elementary.py``.

Run ``python3 -m generators.model.fit_elementary`` (or this file directly); it prints the float
literals that are pasted into elementary.py. Nothing imports this module at generation time.

Method: every kernel is written as ``f = lead + weight * h(z)`` where h is smooth in z (the
square of the reduced argument). h is fitted by a weighted least-squares polynomial on many
Chebyshev nodes at 300-bit precision (near-minimax), with the weight chosen so that the
residual is the error contributed to the *final* result, relative to that result. The
coefficients are then rounded to doubles one at a time, lowest degree first, refitting the
remaining ones after each rounding so that they absorb the rounding error. The maximum error of
the rounded polynomial (evaluated exactly) is measured on a dense grid and printed.
"""
from __future__ import annotations

import mpmath as mp

mp.mp.prec = 300


def _lsq(f, w, a, b, deg, fixed):
    """Coefficients c[len(fixed)..deg] minimising sum (w*(f - sum c_k z^k))^2 on nodes."""
    m = 6 * deg + 60
    nodes = [a + (b - a) * (1 + mp.cos(mp.pi * (2 * i + 1) / (2 * m))) / 2 for i in range(m)]
    k0 = len(fixed)
    n = deg + 1 - k0
    rows, rhs = [], []
    for z in nodes:
        wz = w(z)
        base = f(z) - sum(c * z ** k for k, c in enumerate(fixed))
        rows.append([wz * z ** (k0 + j) for j in range(n)])
        rhs.append(wz * base)
    A = mp.matrix(rows)
    y = mp.matrix(rhs)
    sol = mp.lu_solve(A.T * A, A.T * y)
    return [sol[j] for j in range(n)]


def fit(f, w, a, b, deg):
    fixed = []
    while len(fixed) <= deg:
        rest = _lsq(f, w, a, b, deg, fixed)
        fixed.append(mp.mpf(float(rest[0])))
    coeffs = [float(c) for c in fixed]
    grid = [a + (b - a) * i / 4000 for i in range(4001)]
    err = max(abs(w(z) * (f(z) - sum(mp.mpf(c) * z ** k for k, c in enumerate(coeffs))))
              for z in grid)
    return coeffs, float(mp.log(err, 2)) if err else -999.0


# h(z) with its z -> 0 limits: series avoid 0/0 at the left end.
def h_sin(z):   # sin(r) = r + r^3 h(z)
    if z < mp.mpf("1e-30"):
        return -mp.mpf(1) / 6 + z / 120
    r = mp.sqrt(z)
    return (mp.sin(r) - r) / (r * z)


def w_sin(z):
    if z == 0:
        return mp.mpf(0)
    r = mp.sqrt(z)
    return r * z / mp.sin(r)


def h_cos(z):   # cos(r) = 1 - z/2 + z^2 h(z)
    if z < mp.mpf("1e-30"):
        return mp.mpf(1) / 24 - z / 720
    return (mp.cos(mp.sqrt(z)) - 1 + z / 2) / (z * z)


def w_cos(z):
    return z * z / mp.cos(mp.sqrt(z))


def h_atan(z):  # atan(v) = v + v^3 h(z)
    if z < mp.mpf("1e-30"):
        return -mp.mpf(1) / 3 + z / 5
    r = mp.sqrt(z)
    return (mp.atan(r) - r) / (r * z)


def w_atan(z):
    if z == 0:
        return mp.mpf(0)
    r = mp.sqrt(z)
    return r * z / mp.atan(r)


def h_asin(z):  # asin(v) = v + v^3 h(z)
    if z < mp.mpf("1e-30"):
        return mp.mpf(1) / 6 + 3 * z / 40
    r = mp.sqrt(z)
    return (mp.asin(r) - r) / (r * z)


def w_asin(z):
    if z == 0:
        return mp.mpf(0)
    r = mp.sqrt(z)
    return r * z / mp.asin(r)


def split(value, bits, parts):
    """value as a sum of doubles, the first parts-1 with at most `bits` significant bits."""
    out, rest = [], mp.mpf(value)
    for i in range(parts):
        if i == parts - 1:
            out.append(float(rest))
        else:
            e = int(mp.floor(mp.log(abs(rest), 2)))
            q = mp.mpf(2) ** (e - bits + 1)
            hi = mp.nint(rest / q) * q
            assert float(hi) == hi
            out.append(float(hi))
            rest -= hi
    return out


# Reduced-argument ranges (see elementary.py): a few ulps of slack beyond the nominal ends.
SIN_ZMAX = mp.mpf(0.7854) ** 2         # |r| <= pi/4 (+ rounding of n)
ATAN_ZMAX = mp.mpf(0.21875) ** 2       # direct range; the table residual |u| <= 1/32 is inside
ASIN_ZMAX = mp.mpf(0.25)               # |v| <= 0.5

KERNELS = [
    ("SIN", h_sin, w_sin, SIN_ZMAX),
    ("COS", h_cos, w_cos, SIN_ZMAX),
    ("ATAN", h_atan, w_atan, ATAN_ZMAX),
    ("ASIN", h_asin, w_asin, ASIN_ZMAX),
]


def main(target=-57.0):
    for name, h, w, zmax in KERNELS:
        for deg in range(2, 20):
            coeffs, err = fit(h, w, mp.mpf(0), zmax, deg)
            print(f"# {name} degree {deg}: max weighted error 2^{err:.1f}")
            if err <= target:
                break
        print(f"{name} = (")
        for c in coeffs:
            print(f"    {c!r},")
        print(")\n")
    print("# pi/2 = P1 + P2 + P3 + P4, P1..P3 with 33 significant bits:",
          split(mp.pi / 2, 33, 4))
    print("# pi/2 hi/lo:", split(mp.pi / 2, 53, 2))
    print("# pi   hi/lo:", split(mp.pi, 53, 2))
    print("# 2/pi:", float(2 / mp.pi))
    print("ATAN_TABLE = (  # k: (hi, lo) of atan(k/16), k = 4..16")
    for k in range(4, 17):
        hi, lo = split(mp.atan(mp.mpf(k) / 16), 53, 2)
        print(f"    ({hi!r}, {lo!r}),")
    print(")")


if __name__ == "__main__":
    main()
