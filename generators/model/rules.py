"""The parameter rules of MATH.md, written once as predicates over parameters.

Each rule is a predicate that builds IR (printed into the FMU glue's check) or, given floats,
evaluates directly (the generator's and the Python API's check). A rule names the parameter,
the scalar whose value the message quotes, and the text of the rule.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from generators import ir
from generators.model.variables import NUMERIC_PARAMETERS

MAX_SUBSTEPS = 1_000_000  # a sample must end: more substeps than this is a typo, not a model
ROUND = 6755399441055744.0  # 1.5·2^52: (v + ROUND) - ROUND rounds a double to an integer


@dataclass(frozen=True)
class Rule:
    parameter: str
    scalar: str  # the scalar whose value the message quotes; "" quotes the whole parameter
    text: str
    holds: Callable  # (get: scalar name -> value) -> bool or IR condition
    # the other scalars (or whole matrix parameters) the rule compares against, whose values a
    # message adds; a text ends with the name of the last one ("must be < full_mass")
    others: tuple = ()


def _finite(v):
    return ir.eq(v - v, 0.0)  # NaN and ±Inf give NaN


def _det(get, name):
    a = [[get(f"{name}[{i + 1},{j + 1}]") for j in range(3)] for i in range(3)]
    return (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))


def _rules() -> list:
    rules = [Rule(p.name, n, "must be finite", lambda g, n=n: _finite(g(n)))
             for p in NUMERIC_PARAMETERS for n in p.scalar_names()]
    rules += [
        Rule("initial_mass", "initial_mass", "must be > 0", lambda g: g("initial_mass") > 0.0),
        Rule("empty_mass", "empty_mass", "must be > 0", lambda g: g("empty_mass") > 0.0),
        Rule("empty_mass", "empty_mass", "must be < full_mass",
             lambda g: g("empty_mass") < g("full_mass"), ("full_mass",)),
        Rule("empty_inertia", "", "must be invertible (determinant != 0)",
             lambda g: ir.ne(_det(g, "empty_inertia"), 0.0)),
        Rule("full_inertia", "", "must be invertible (determinant != 0)",
             lambda g: ir.ne(_det(g, "full_inertia"), 0.0)),
        Rule("equatorial_radius", "equatorial_radius", "must be > 0",
             lambda g: g("equatorial_radius") > 0.0),
        Rule("flattening", "flattening", "must satisfy 0 <= f < 1",
             lambda g: ir.both(g("flattening") >= 0.0, g("flattening") < 1.0)),
        Rule("substeps", "substeps", f"must be a whole number from 1 to {MAX_SUBSTEPS}",
             lambda g: ir.both(ir.both(g("substeps") >= 1.0, g("substeps") <= MAX_SUBSTEPS),
                               ir.eq((g("substeps") + ROUND) - ROUND, g("substeps")))),
    ]
    return rules


RULES = _rules()


def broken_rules(values: dict) -> list:
    """The rules a flat {scalar name: float} parameter set breaks, in table order."""
    out = []
    for r in RULES:
        try:
            ok = r.holds(lambda n: float(values[n]))
        except (ArithmeticError, ValueError):
            ok = False
        if not ok:
            out.append(r)
    return out


def warnings(values: dict, units: str) -> list:
    """Accepted but worth saying: the mass clamp, an English planet still in metres."""
    out = []
    m0, me, mf = values["initial_mass"], values["empty_mass"], values["full_mass"]
    if not me <= m0 <= mf:
        out.append(f"initial_mass = {m0!r} is outside [empty_mass, full_mass] = "
                   f"[{me!r}, {mf!r}]; it is clamped into it")
    if units.startswith("English") and values["equatorial_radius"] == 6378137.0:
        out.append("units is English but equatorial_radius is still the metric WGS84 value "
                   "6378137 (m); give R in ft (20925646.325 ft)")
    return out
