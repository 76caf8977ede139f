"""Our configuration as the block's dialog values (mask parameters), and back.

Import takes what it can be sure of and reports the rest: one ``CannotImport`` lists every
mask value without an exact counterpart, rather than guessing one.
"""
from __future__ import annotations

from dataclasses import dataclass

from generators.model.config import complete, shown
from generators.model.variables import BY_NAME, UNIT_SYSTEMS
from generators.simulink import FOOT, MAPPED, PINNED, UNMAPPED, WGS84_PLANET
from generators.simulink.matlab_literals import LiteralError, WorkspaceName, evaluate, literal


class CannotImport(ValueError):
    """Mask values with no exact counterpart; the message lists each of them."""


@dataclass(frozen=True)
class Imported:
    values: dict   # our parameter values, mapped parameters only (the JSON config shape)
    notes: list    # what the user should know: substituted values, rule warnings


def mask_values(config: dict) -> list:
    """(mask parameter, value text) for a complete config: the pinned settings first (they
    decide which dialog fields exist), then every mapped parameter, numbers as exact
    MATLAB literals."""
    out = [(name, value) for name, (value, _) in PINNED.items()]
    for p, name in MAPPED:
        v = config[p.name]
        out.append((name, v if p.type == "Enumeration" else literal(v)))
    return out


def _pinned(mask: dict, problems: list) -> bool:
    """Check the pinned settings; True when ptype is 'Earth (WGS84)' (importable, noted)."""
    wgs84 = False
    for name, (want, why) in PINNED.items():
        got = mask.get(name)
        if got == want:
            continue
        if name == "ptype" and got == "Earth (WGS84)":
            wgs84 = True
        elif got is None:
            problems.append(f"{name} is missing (must be {want!r}: {why})")
        else:
            problems.append(f"{name} = {shown(got)} (only {want!r} is imported: {why})")
    return wgs84


def _units(text, problems: list):
    if text in UNIT_SYSTEMS:
        return text
    if text is None:
        problems.append("units is missing")
    elif "kts" in text:
        problems.append(f"units = {shown(text)} is not offered (knots; only "
                        f"{' or '.join(map(repr, UNIT_SYSTEMS))})")
    else:
        problems.append(f"units = {shown(text)} is not one of {', '.join(map(repr, UNIT_SYSTEMS))}")
    return None


def _shaped(p, m):
    """The evaluated matrix in our shape, or None: a vector may be a row or a column."""
    if not p.shape:
        return m.data[0] if (m.rows, m.cols) == (1, 1) else None
    if len(p.shape) == 1:
        return list(m.data) if (m.rows, m.cols) in ((1, 3), (3, 1)) else None
    return m.nested() if (m.rows, m.cols) == (3, 3) else None


def _number(p, name: str, text, problems: list):
    if text is None:
        problems.append(f"{name} is missing")
        return None
    try:
        m = evaluate(text)
    except WorkspaceName as e:
        problems.append(f"{name} = {shown(text)}: {e}")
        return None
    except LiteralError as e:
        problems.append(f"{name} = {shown(text)} cannot be evaluated ({e})")
        return None
    value = _shaped(p, m)
    if value is None:
        want = {(): "1x1", (3,): "1x3 or 3x1", (3, 3): "3x3"}[p.shape]
        problems.append(f"{name} = {shown(text)} is {m.rows}x{m.cols}, not {want}")
    return value


def _wgs84(units: str) -> tuple[dict, str]:
    values = {n: BY_NAME[n].default for n in WGS84_PLANET}
    if units != UNIT_SYSTEMS[0]:
        values["equatorial_radius"] /= FOOT
    planet = ", ".join(f"{BY_NAME[n].simulink} = {values[n]!r}" for n in WGS84_PLANET)
    return values, (f"ptype = 'Earth (WGS84)': the WGS84 planet is used ({planet}); the "
                    "block's own R, F and w_E are ignored, as Simulink ignores them")


def config_from_mask(mask: dict) -> Imported:
    """Our configuration from one block's mask values; CannotImport lists what has no exact
    counterpart, ConfigError a value that breaks a rule of the block."""
    problems, notes, values = [], [], {}
    wgs84 = _pinned(mask, problems)
    for p, name in MAPPED:
        if p.type == "Enumeration":
            values[p.name] = _units(mask.get(name), problems)
        elif not (wgs84 and p.name in WGS84_PLANET):
            values[p.name] = _number(p, name, mask.get(name), problems)
    if problems:
        raise CannotImport("; ".join(problems))
    if wgs84:
        planet, note = _wgs84(values["units"])
        values.update(planet)
        notes.append(note)
    values = {p.name: values[p.name] for p, _ in MAPPED}
    _, warnings = complete(values)
    notes += warnings
    notes.append(f"{' and '.join(p.name for p in UNMAPPED)} have no Simulink counterpart: "
                 "our defaults apply")
    return Imported(values, notes)
