"""Our own sin, cos, atan2 and asin, written once for every target language.

Each function takes an ``ir.Builder`` and its arguments. On Python floats it computes the value
(``b.let`` passes floats through); on IR nodes it builds the expression tree that the printers
emit. Only ``+ - * /``, negation, comparisons, ``ir.eq/ne/both/either/select`` and
``ir.sqrt/fabs/fmin/fmax`` are used, so every language that rounds IEEE doubles to nearest
without contracting ``a*b + c`` into an FMA computes the same bits. No libm is involved.
Requirements on the targets: binary64 arithmetic rounded to nearest, no FMA contraction (C/C++
need ``-ffp-contract=off``, which GCC does not default to), no x87 extended precision, no
fast-math reassociation. NaN and infinite arguments are outside the contract.

Accuracy (measured against glibc through Python's ``math``, see tests/test_elementary.py):
at most 1 ulp everywhere in the working ranges

* sin, cos: |x| <= 1e5 (the reduction stays exact while |n| < 2^20, i.e. |x| < 1.6e6, and
  spot checks there are still within 1 ulp; far beyond that the results are garbage);
* atan2: any finite y, x (ratios down to underflow and up to overflow, both signs, the axes;
  atan2(0, 0) = 0; the sign of a zero result and of a zero argument are not modelled);
* asin: [-1, 1]. An argument outside [-1, 1] is clamped (returns +-pi/2) instead of NaN.

Techniques (published formulas; code and coefficients our own):

* sin/cos: n = round(x * 2/pi) by the magic-number trick, Cody-Waite reduction with pi/2 split
  into three 33-bit doubles P1, P2, P3 (n*Pk exact for |n| < 2^20) and a 53-bit tail P4; the
  partial differences are accumulated with exact TwoSum steps into a double-double (rh, rl),
  |rh| <= pi/4. Kernels: sin r = r + r^3 S(r^2) + rl (1 - r^2/2) and
  cos r = w + (((1 - w) - z/2 - zl/2) + z^2 C(z) - rh rl) with z + zl = rh^2 exactly (Dekker)
  and w = 1 - z/2 (its rounding error (1 - w) - z/2 is recovered exactly). The quadrant
  m = n - 4 round(n/4) in -2..2 picks the result. ``sincos`` gives both from one reduction
  (bit-identical to sin and cos; use it where both are needed).
* atan2: t = min/max of |y|, |x| in [0, 1] as a double-double (the division remainder is
  computed exactly with Dekker's product after scaling by 2^(+-512)). For t <= 7/32 the kernel
  atan v = v + v^3 A(v^2) is used directly; otherwise c = round(16 t)/16 and
  atan t = atan c + atan u, u = (t - c)/(1 + t c) with |u| <= 1/32, atan c stored as hi + lo
  (the denominator 1 + t c is formed exactly by splitting t). The quadrant is fixed with pi/2
  or pi as hi + lo through an exact Fast2Sum.
* asin: |x| <= 1/2: asin x = x + x^3 B(x^2); above: asin x = pi/2 - 2 asin s, s = sqrt((1-x)/2)
  with s split into a 26-bit head and a correction, (w - df^2)/(s + df).

The polynomial coefficients, the splits of pi/2 and pi and the atan table were produced by
``generators/model/fit_elementary.py`` (weighted least squares on Chebyshev nodes at 300 bits,
coefficients rounded to doubles one at a time with refits; degrees are the smallest that reach
a fit error below 2^-57 of the result); its printout is pasted below.
"""
from __future__ import annotations

from generators import ir

# ---------------------------------------------------------------- constants
MAGIC = 6755399441055744.0          # 1.5 * 2^52: (t + MAGIC) - MAGIC rounds |t| < 2^51 to nearest
SPLIT = 134217729.0                  # 2^27 + 1: Veltkamp splitter (26-bit heads)

INV_PIO2 = 0.6366197723675814        # 2/pi
# pi/2 = P1 + P2 + P3 + P4 (to ~2^-155); P1..P3 have 33 significant bits.
PIO2_1 = 1.5707963267341256
PIO2_2 = 6.077100506303966e-11
PIO2_3 = 2.0222662487111665e-21
PIO2_4 = 8.4784276603689e-32

PIO2_HI = 1.5707963267948966
PIO2_LO = 6.123233995736766e-17
PI_HI = 3.141592653589793
PI_LO = 1.2246467991473532e-16

# sin r = r + r^3 * S(r^2), |r| <= pi/4 (fit error 2^-57.9 of the result)
SIN = (
    -0.1666666666666663,
    0.00833333333332192,
    -0.00019841269829461232,
    2.7557313583614524e-06,
    -2.5050742587556343e-08,
    1.589596194788121e-10,
)

# cos r = 1 - r^2/2 + r^4 * C(r^2), |r| <= pi/4 (fit error 2^-63.8)
COS = (
    0.04166666666666659,
    -0.0013888888888872349,
    2.4801587288469665e-05,
    -2.75573140815319e-07,
    2.0875688860509677e-09,
    -1.1357969664917328e-11,
)

# atan v = v + v^3 * A(v^2), |v| <= 7/32 (fit error 2^-60.9 of the result)
ATAN = (
    -0.3333333333333323,
    0.19999999999931303,
    -0.14285714269809757,
    0.11111109325788972,
    -0.09090797903999515,
    0.0768825545746737,
    -0.06580321005004769,
    0.0487411388667012,
)

# asin v = v + v^3 * B(v^2), |v| <= 1/2 (fit error 2^-59.8 of the result)
ASIN = (
    0.16666666666666757,
    0.07499999999971792,
    0.04464285717359249,
    0.0303819427587141,
    0.022372213519528936,
    0.017351638714397925,
    0.013980498610070365,
    0.011401549996406437,
    0.010765491205053643,
    0.0037619687896042024,
    0.02157292878367737,
    -0.02080981246775407,
    0.032511041925434414,
)

# (hi, lo) of atan(k/16) for k = 4..16
ATAN_TABLE = (
    (0.24497866312686414, 1.0698755618734451e-17),
    (0.3028848683749714, -1.1010827903001369e-17),
    (0.35877067027057225, -2.4623815582638635e-17),
    (0.4124104415973873, -1.587652227770689e-17),
    (0.4636476090008061, 2.2698777452961687e-17),
    (0.5123894603107377, -2.5462781472855804e-17),
    (0.5585993153435624, -5.4556305485916264e-18),
    (0.6022873461349642, 2.950430737228402e-17),
    (0.6435011087932844, 1.5834785051444286e-17),
    (0.6823165548747481, 6.943223671560008e-18),
    (0.7188299996216245, -2.1478388444456983e-17),
    (0.7531512809621944, -2.4256934659182068e-17),
    (0.7853981633974483, 3.061616997868383e-17),
)
ATAN_K0 = 4

TWO_P512 = 2.0 ** 512
TWO_M512 = 2.0 ** -512
TWO_M60 = 2.0 ** -60


# ---------------------------------------------------------------- helpers
def _horner(z, coeffs):
    """c0 + z*(c1 + z*(c2 + ...)), innermost first (a Python loop over constants only)."""
    acc = coeffs[-1]
    for c in reversed(coeffs[:-1]):
        acc = c + z * acc
    return acc


def _round(t):
    """Nearest whole number (ties to even) for |t| < 2^51."""
    return (t + MAGIC) - MAGIC


def _pick(k, table, lo, hi):
    """table[k - lo] for whole-number k in lo..hi, as a balanced tree of selects."""
    if lo == hi:
        return table[0]
    mid = (lo + hi) // 2
    n = mid - lo + 1
    return ir.select(k < mid + 0.5, _pick(k, table[:n], lo, mid),
                     _pick(k, table[n:], mid + 1, hi))


def _reduce(b, x):
    """x = n*pi/2 + (rh + rl) with |rh| <= pi/4 (+ a few ulps when n*2/pi rounds across a
    half); returns (m, rh, rl) where m = n - 4*round(n/4) is in -2..2 (n mod 4)."""
    n = b.let("rd_n", _round(x * INV_PIO2))
    m = b.let("rd_m", n - 4.0 * _round(n * 0.25))
    a = b.let("rd_a", x - n * PIO2_1)                   # exact
    w2 = b.let("rd_w2", n * PIO2_2)                     # exact
    s1 = b.let("rd_s1", a - w2)                         # TwoSum: s1 + e1 = a - w2
    v1 = b.let("rd_v1", s1 - a)
    e1 = b.let("rd_e1", (a - (s1 - v1)) - (w2 + v1))
    w3 = b.let("rd_w3", n * PIO2_3)                     # exact
    s2 = b.let("rd_s2", s1 - w3)                        # TwoSum: s2 + e2 = s1 - w3
    v2 = b.let("rd_v2", s2 - s1)
    e2 = b.let("rd_e2", (s1 - (s2 - v2)) - (w3 + v2))
    tail = b.let("rd_t", (e1 + e2) - n * PIO2_4)
    rh = b.let("rd_rh", s2 + tail)                      # Fast2Sum
    rl = b.let("rd_rl", (s2 - rh) + tail)
    return m, rh, rl


def _kernels(b, x):
    """(m, sin r, cos r) for the reduced argument r of x."""
    m, rh, rl = _reduce(b, x)
    z = b.let("sc_z", rh * rh)
    s = b.let("sc_s", rh + (z * rh * _horner(z, SIN) + rl * (1.0 - 0.5 * z)))
    g = b.let("sc_g", rh * SPLIT)                       # Dekker: z + zl = rh*rh exactly
    h = b.let("sc_h", g - (g - rh))
    lo = b.let("sc_l", rh - h)
    zl = b.let("sc_zl", ((h * h - z) + 2.0 * h * lo) + lo * lo)
    hz = b.let("sc_hz", 0.5 * z)
    w = b.let("sc_w", 1.0 - hz)                         # (1 - w) - hz: w's rounding error
    c = b.let("sc_c", w + ((((1.0 - w) - hz) - 0.5 * zl)
                           + (z * z * _horner(z, COS) - rh * rl)))
    return m, s, c


# ---------------------------------------------------------------- functions
def sin(b, x):
    m, s, c = _kernels(b, x)
    return ir.select(ir.eq(m, 0.0), s,
                     ir.select(ir.eq(m, 1.0), c,
                               ir.select(ir.eq(m, -1.0), -c, -s)))


def cos(b, x):
    m, s, c = _kernels(b, x)
    return ir.select(ir.eq(m, 0.0), c,
                     ir.select(ir.eq(m, 1.0), -s,
                               ir.select(ir.eq(m, -1.0), s, -c)))


def sincos(b, x):
    """(sin x, cos x) sharing one reduction: bit-identical to sin(b, x), cos(b, x)."""
    m, s, c = _kernels(b, x)
    q0, q1, qm = ir.eq(m, 0.0), ir.eq(m, 1.0), ir.eq(m, -1.0)
    return (ir.select(q0, s, ir.select(q1, c, ir.select(qm, -c, -s))),
            ir.select(q0, c, ir.select(q1, -s, ir.select(qm, s, -c))))


def _atan_pos(b, t, tl):
    """atan(t + tl) for 0 <= t <= 1, |tl| <= ulp(t), as (s, tail): a double and a small tail."""
    k = b.let("at_k", _round(t * 16.0))
    direct = k < ATAN_K0 - 0.5                          # t <= 7/32: no table step
    c = b.let("at_c", k * 0.0625)
    t1 = b.let("at_t1", (t + 32.0) - 32.0)              # t on a 2^-47 grid: t1*c, 1 + t1*c exact
    t2 = b.let("at_t2", t - t1)
    dh = b.let("at_dh", 1.0 + t1 * c)
    dl = b.let("at_dl", (t2 + tl) * c)
    u = b.let("at_u", (t - c) / dh)                     # t - c exact (Sterbenz); |u| <= 1/32
    uc = b.let("at_uc", (tl - u * dl) / dh)             # u + uc = (t + tl - c)/(1 + (t + tl)c)
    v = b.let("at_v", ir.select(direct, t, u))
    vc = b.let("at_vc", ir.select(direct, tl, uc))
    his = [h for h, _ in ATAN_TABLE]
    los = [lo for _, lo in ATAN_TABLE]
    ahi = b.let("at_ah", ir.select(direct, 0.0, _pick(k, his, ATAN_K0, 16)))
    alo = b.let("at_al", ir.select(direct, 0.0, _pick(k, los, ATAN_K0, 16)))
    z = b.let("at_z", v * v)
    p = b.let("at_p", v * z * _horner(z, ATAN))
    s = b.let("at_s", ahi + v)                          # Fast2Sum: |ahi| >= |v| or ahi = 0
    e = b.let("at_e", (ahi - s) + v)
    tail = b.let("at_tail", e + (alo + ((vc - vc * z) + p)))
    return s, tail


def atan2(b, y, x):
    ax = b.let("at2_ax", ir.fabs(x))
    ay = b.let("at2_ay", ir.fabs(y))
    swap = ay > ax
    big = b.let("at2_big", ir.fmax(ax, ay))
    small = b.let("at2_small", ir.fmin(ax, ay))
    bg = b.let("at2_bg", ir.select(ir.eq(big, 0.0), 1.0, big))
    t = b.let("at2_t", small / bg)
    # The remainder small - t*bg, exactly (Dekker's product), on operands scaled by a power of
    # two into a range where the splitting neither overflows nor underflows; it is only used
    # when t >= 2^-60 (below, atan t = t to far beyond double precision).
    sc = b.let("at2_sc", ir.select(bg > TWO_P512, TWO_M512,
                                   ir.select(bg < TWO_M512, TWO_P512, 1.0)))
    bs = b.let("at2_bs", bg * sc)
    ss = b.let("at2_ss", small * sc)
    g1 = b.let("at2_g1", t * SPLIT)
    th = b.let("at2_th", g1 - (g1 - t))
    tlo = b.let("at2_tlo", t - th)
    g2 = b.let("at2_g2", bs * SPLIT)
    bh = b.let("at2_bh", g2 - (g2 - bs))
    bl = b.let("at2_bl", bs - bh)
    pr = b.let("at2_p", t * bs)
    pe = b.let("at2_pe", ((th * bh - pr) + th * bl + tlo * bh) + tlo * bl)
    tl = b.let("at2_tl", ir.select(t >= TWO_M60, ((ss - pr) - pe) / bs, 0.0))
    s, tail = _atan_pos(b, t, tl)
    # result = K + sg*(s + tail): K = 0 (x >= 0, |y| <= |x|), pi (x < 0), pi/2 (|y| > |x|)
    neg_x = x < 0.0
    khi = b.let("at2_kh", ir.select(swap, PIO2_HI, ir.select(neg_x, PI_HI, 0.0)))
    klo = b.let("at2_kl", ir.select(swap, PIO2_LO, ir.select(neg_x, PI_LO, 0.0)))
    sg = b.let("at2_sg", ir.select(swap, ir.select(neg_x, 1.0, -1.0),
                                   ir.select(neg_x, -1.0, 1.0)))
    qs = b.let("at2_qs", sg * s)
    qt = b.let("at2_qt", sg * tail)
    s2 = b.let("at2_s2", khi + qs)                      # Fast2Sum: |khi| >= |qs| or khi = 0
    e2 = b.let("at2_e2", (khi - s2) + qs)
    r = b.let("at2_r", s2 + (e2 + (klo + qt)))
    return ir.select(y < 0.0, -r, r)


def asin(b, x):
    ax = b.let("as_ax", ir.fmin(ir.fabs(x), 1.0))
    big = ax > 0.5
    w = b.let("as_w", (1.0 - ax) * 0.5)                 # exact for ax >= 1/2; >= 0 always
    s = b.let("as_s", ir.sqrt(w))
    v = b.let("as_v", ir.select(big, s, ax))            # |v| <= 1/2
    z = b.let("as_z", v * v)
    p = b.let("as_p", v * z * _horner(z, ASIN))         # asin v = v + p
    g = b.let("as_g", s * SPLIT)
    df = b.let("as_df", g - (g - s))                    # 26-bit head of s: df*df exact
    den = b.let("as_den", s + df)
    c = b.let("as_c", (w - df * df) / ir.select(ir.eq(den, 0.0), 1.0, den))  # sqrt w = df + c
    hi = b.let("as_hi", PIO2_HI - 2.0 * df)             # Fast2Sum
    e = b.let("as_e", (PIO2_HI - hi) - 2.0 * df)
    r = b.let("as_r", ir.select(big, hi + (e + ((PIO2_LO - 2.0 * c) - 2.0 * p)), ax + p))
    return ir.select(x < 0.0, -r, r)


FUNCTIONS = (("sin", sin, 1), ("cos", cos, 1), ("atan2", atan2, 2), ("asin", asin, 1))
