"""Q16.16 quantisation, the one definition the testbenches' expected values use.

code = floor(value * 2**16 + 0.5) in doubles (round to nearest, ties toward +infinity), then
saturated to the signed 32-bit range; NaN gives 0. The generated HDL cores' eom_q16 functions
implement the same operations (tests/test_hdl.py checks that they agree, saturation included).
"""
from __future__ import annotations

import numpy as np

from generators.targets.hdl_ports import CODE_MAX, CODE_MIN, SCALE


def to_codes(values) -> np.ndarray:
    """Q16.16 codes (int64 array) of real values."""
    v = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):
        scaled = v * SCALE
        codes = np.floor(np.clip(scaled, CODE_MIN, CODE_MAX) + 0.5)
    codes = np.where(scaled >= CODE_MAX, CODE_MAX, np.where(scaled <= CODE_MIN, CODE_MIN, codes))
    return np.where(np.isnan(v), 0, codes).astype(np.int64)


def to_values(codes) -> np.ndarray:
    """The real values of Q16.16 codes (exact)."""
    return np.asarray(codes, dtype=np.int64).astype(float) / SCALE
