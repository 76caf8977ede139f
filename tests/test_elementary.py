"""Our sin, cos, atan2, asin (generators/model/elementary.py) against glibc through ``math``.

Contract: at most 1 ulp (in ulps of the libm result) over 10^6 seeded random arguments per
function in its working range, plus special values; the IR built by the same source and run by
``ir.Evaluator`` gives the same bits as the float path. About a minute in total (pure Python).
"""
from __future__ import annotations

import math
import random

import pytest

from generators import ir
from generators.model import elementary as E

N = 10 ** 6          # random arguments per function
N_IR = 3000          # arguments per function for the IR-vs-float comparison
FB = ir.Builder()    # the float path never appends to it


def ulps(got: float, ref: float) -> float:
    if got == ref:                     # also treats -0.0 == 0.0 (zero signs are not modelled)
        return 0.0
    if math.isnan(got) or math.isnan(ref):
        return math.inf
    return abs(got - ref) / math.ulp(ref)


def check(fn, ref, args):
    worst, where, equal = 0.0, None, 0
    for a in args:
        u = ulps(fn(FB, *a), ref(*a))
        if u == 0.0:
            equal += 1
        elif u > worst:
            worst, where = u, a
    return worst, where, 100.0 * equal / len(args)


def _sin_cos_args(rng, n):
    pio2 = math.pi / 2
    out = []
    for i in range(n):
        kind = i % 10
        if kind < 4:
            x = rng.uniform(-1e5, 1e5)
        elif kind < 8:
            x = rng.uniform(-2 * math.pi, 2 * math.pi)
        elif kind == 8:
            x = rng.choice((-1.0, 1.0)) * 10.0 ** rng.uniform(-300, 0)
        else:                          # next to a multiple of pi/2: cancellation in reduction
            k = rng.randint(-63000, 63000)
            x = k * pio2
            for _ in range(rng.randint(0, 3)):
                x = math.nextafter(x, rng.choice((-math.inf, math.inf)))
        out.append((x,))
    return out


SIN_COS_SPECIAL = [0.0, -0.0, 5e-324, -5e-324, 1e-308, 1e-30, 1e-8, 0.5, math.pi / 4,
                   -math.pi / 4, math.pi / 2, math.pi, 3 * math.pi / 2, 2 * math.pi, 1e5, -1e5,
                   99999.99999999999, 355.0, 103993.0 / 2, 710.0, 1.0, -1.0]


def _atan2_args(rng, n):
    out = []
    sign = lambda: rng.choice((-1.0, 1.0))
    for i in range(n):
        kind = i % 10
        if kind < 3:                   # all quadrants, moderate
            a = (rng.uniform(-1, 1), rng.uniform(-1, 1))
        elif kind < 7:                 # y/x ratios over 1e-300 .. 1e300
            a = (sign() * rng.uniform(1, 10) * 10.0 ** rng.uniform(-150, 150),
                 sign() * rng.uniform(1, 10) * 10.0 ** rng.uniform(-150, 150))
        elif kind < 9:                 # |y| ~ |x|: the pi/2 - atan and table boundaries
            x = sign() * 10.0 ** rng.uniform(-5, 5)
            a = (sign() * abs(x) * rng.uniform(0.2, 5.0), x)
        else:                          # extreme magnitudes (ratios may under/overflow)
            a = (sign() * 10.0 ** rng.uniform(-307, 307), sign() * 10.0 ** rng.uniform(-307, 307))
        out.append(a)
    return out


ATAN2_SPECIAL = [(0.0, 1.0), (0.0, -1.0), (0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (2.5, 0.0),
                 (-1e-300, 0.0), (0.0, -1e300), (0.0, 5e-324), (1.0, 1.0), (-1.0, -1.0),
                 (1.0, -1.0), (-1.0, 1.0), (1e300, 1e-300), (1e-300, 1e300), (-1e-300, -1e300),
                 (1.7e308, 1.7e308), (5e-324, 5e-324), (5e-324, -1.7e308), (1.7e308, -5e-324),
                 (0.21875, 1.0), (0.25, 1.0), (3.0, 4.0), (1.0, 2.0), (1.0, 3.0)]


def _asin_args(rng, n):
    out = []
    sign = lambda: rng.choice((-1.0, 1.0))
    for i in range(n):
        kind = i % 10
        if kind < 5:
            x = rng.uniform(-1, 1)
        elif kind < 7:                 # 1 - 1e-k
            x = sign() * (1.0 - 10.0 ** rng.uniform(-16, -1))
        elif kind == 7:
            x = sign() * 10.0 ** rng.uniform(-300, -2)
        else:                          # around the 1/2 switch
            x = sign() * rng.uniform(0.45, 0.55)
        out.append((x,))
    return out


ASIN_SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, -0.5, math.nextafter(0.5, 1), math.nextafter(0.5, 0),
                math.nextafter(1.0, 0), -math.nextafter(1.0, 0), 1 - 2 ** -30, 5e-324, 1e-300,
                0.99999999999, 0.70710678118654757, 0.8660254037844386]


CASES = {
    "sin": (E.sin, math.sin, _sin_cos_args, [(x,) for x in SIN_COS_SPECIAL]),
    "cos": (E.cos, math.cos, _sin_cos_args, [(x,) for x in SIN_COS_SPECIAL]),
    "atan2": (E.atan2, math.atan2, _atan2_args, ATAN2_SPECIAL),
    "asin": (E.asin, math.asin, _asin_args, [(x,) for x in ASIN_SPECIAL]),
}


@pytest.mark.parametrize("name", list(CASES))
def test_within_one_ulp_of_libm(name):
    fn, ref, gen, special = CASES[name]
    worst, where, equal = check(fn, ref, special)
    assert worst <= 1.0, f"{name}{where}: {worst} ulp (special value)"
    worst, where, equal = check(fn, ref, gen(random.Random(20240611 + len(name)), N))
    print(f"\n{name}: max {worst:.3f} ulp at {where}, {equal:.3f}% bit-equal to libm")
    assert worst <= 1.0, f"{name}{where}: {worst} ulp"


def test_exact_special_values():
    pi, pio2 = math.pi, math.pi / 2
    assert E.sin(FB, 0.0) == 0.0 and E.cos(FB, 0.0) == 1.0
    assert E.sin(FB, 1e-300) == 1e-300 and E.cos(FB, 1e-300) == 1.0
    assert E.atan2(FB, 0.0, 0.0) == 0.0
    assert E.atan2(FB, 0.0, -1.0) == pi and E.atan2(FB, 0.0, -1e-300) == pi
    assert E.atan2(FB, 0.0, 3.0) == 0.0
    for y in (1.0, 1e-300, 1e300, 5e-324):
        assert E.atan2(FB, y, 0.0) == pio2 and E.atan2(FB, -y, 0.0) == -pio2
    assert E.atan2(FB, 1.0, 1.0) == pi / 4 and E.atan2(FB, -1.0, -1.0) == -3 * pi / 4
    assert E.asin(FB, 1.0) == pio2 and E.asin(FB, -1.0) == -pio2
    assert E.asin(FB, 0.0) == 0.0 and E.asin(FB, 1e-300) == 1e-300
    assert E.asin(FB, 0.5) == math.asin(0.5)


def test_sincos_matches_sin_and_cos():
    rng = random.Random(7)
    for x in [rng.uniform(-1e5, 1e5) for _ in range(2000)] + [0.0, 1.0, -2.0]:
        s, c = E.sincos(FB, x)
        assert s.hex() == E.sin(FB, x).hex() and c.hex() == E.cos(FB, x).hex()


def _ir_function(name, fn, arity):
    b = ir.Builder()
    params = ["x"] if arity == 1 else ["y", "x"]
    result = fn(b, *[ir.Var(p) for p in params])
    return ir.Function(name, "", params, b.body, ir.lift(result))


@pytest.mark.parametrize("name,fn,arity", E.FUNCTIONS)
def test_ir_evaluator_matches_float_path(name, fn, arity):
    ev = ir.Evaluator([_ir_function(name, fn, arity)])
    _, _, gen, special = CASES[name]
    args = special + gen(random.Random(99), N_IR)
    for a in args:
        got, want = ev.call(name, list(a)), fn(FB, *a)
        assert got.hex() == want.hex(), f"{name}{a}: IR {got!r} != float {want!r}"


def test_float_path_leaves_builder_empty():
    assert FB.body == [] and FB.local_names == []
