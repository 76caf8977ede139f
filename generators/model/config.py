"""Configurations: parameter values by FMU variable name (the JSON shape), checked completely.

A bad configuration raises ConfigError whose message names the parameter, the value and the
rule; accepted oddities (the initial-mass clamp, an English planet in metres) are warnings.
"""
from __future__ import annotations

import json
import math
import reprlib
from pathlib import Path

from generators.model import rules
from generators.model.variables import (BY_NAME, PARAMETERS, UNIT_SYSTEMS, default_config,
                                        flatten_config)


SHOWN = 80  # characters of a value an error message quotes: a 1 MiB value is not a message


class ConfigError(ValueError):
    """A configuration that breaks a rule; the message is one readable line."""


def _integer(v: int) -> str:
    try:
        text = str(v)
    except ValueError:  # more digits than Python converts to text (4300)
        return f"an integer of about {round(v.bit_length() * math.log10(2))} digits"
    return text if len(text) <= SHOWN else f"{text[:20]}... ({len(text)} digits)"


class _Short(reprlib.Repr):
    """repr bounded before it is built: nesting, list lengths, and integers of any size."""

    def __init__(self):
        super().__init__()
        self.maxlevel, self.maxlist, self.maxdict = 3, 9, 4
        self.maxstring = self.maxother = SHOWN

    def repr_int(self, x, level):
        return _integer(x)


_SHORT = _Short()


def shown(value) -> str:
    """A value as a message quotes it: repr (control characters escaped, so a name cannot
    drive the terminal), at most about SHOWN characters, with the full length when cut."""
    if isinstance(value, int) and not isinstance(value, bool):
        return _integer(value)
    if isinstance(value, str):
        if len(value) <= SHOWN:
            return repr(value)
        return f"{value[:SHOWN]!r}... ({len(value)} characters)"
    text = _SHORT.repr(value)
    return text if len(text) <= SHOWN else f"{text[:SHOWN]}..."


def _shape_error(p, value):
    want = {(): "a number", (3,): "3 numbers", (3, 3): "a 3x3 matrix (3 rows of 3 numbers)"}
    return ConfigError(f"{p.name} = {value!r}: must be {want[p.shape]}")


def _number(p, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _shape_error(p, value)
    return float(value)


def _coerce(p, value):
    if p.type == "Enumeration":
        if value not in UNIT_SYSTEMS:
            raise ConfigError(f"units = {value!r}: must be one of {', '.join(UNIT_SYSTEMS)}"
                              + (" (the knots system is not offered)" if "kts" in str(value)
                                 else ""))
        return value
    if not p.shape:
        v = _number(p, value)
        return int(v) if p.type == "Integer" and v.is_integer() else v
    try:
        rows = list(value)
    except TypeError:
        raise _shape_error(p, value) from None
    if len(p.shape) == 1:
        if len(rows) != 3:
            raise _shape_error(p, value)
        return [_number(p, v) for v in rows]
    if len(rows) == 9 and all(isinstance(v, (int, float)) for v in rows):
        rows = [rows[0:3], rows[3:6], rows[6:9]]  # row-major flat form
    if len(rows) != 3 or any(not isinstance(r, (list, tuple)) or len(r) != 3 for r in rows):
        raise _shape_error(p, value)
    return [[_number(p, v) for v in r] for r in rows]


def _fmt(v):
    return repr(v) if not isinstance(v, float) or math.isfinite(v) else str(v)


def complete(values: dict | None = None) -> tuple[dict, list]:
    """Defaults overlaid with ``values``, coerced and checked: (config, warnings)."""
    values = dict(values or {})
    unknown = sorted(set(values) - {p.name for p in PARAMETERS})
    if unknown:
        hint = "; ".join(f"{n!r} is not a parameter" for n in unknown)
        raise ConfigError(f"{hint} (parameters: {', '.join(p.name for p in PARAMETERS)})")
    config = default_config()
    for name, value in values.items():
        config[name] = _coerce(BY_NAME[name], value)
    flat = flatten_config(config)
    broken = rules.broken_rules(flat)
    if broken:
        r = broken[0]
        shown = _fmt(flat[r.scalar]) if r.scalar else repr(config[r.parameter])
        raise ConfigError(f"{r.scalar or r.parameter} = {shown} {r.text}")
    return config, rules.warnings(flat, config["units"])


def load(path: str | Path | None) -> tuple[dict, list]:
    if path is None:
        return complete({})
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise ConfigError(f"cannot read config {path}: {e.strerror}") from None
    try:
        values = json.loads(text)
    except json.JSONDecodeError as e:
        raise ConfigError(f"config {path} is not valid JSON: {e.msg} at line {e.lineno}") from None
    if not isinstance(values, dict):
        raise ConfigError(f"config {path} must be a JSON object of parameter values")
    return complete(values)
