"""Config: the block's parameters as a typed, immutable, checked object.

Its fields are the variable table's parameters (names, defaults); building one runs every rule,
so a Config that exists is valid::

    cfg = Config(initial_location=[45.0, 7.0, 10000.0], initial_mass=1.5)
    cfg.replace(substeps=20)          # a changed copy, checked again
    Config.from_json("config.json"); Config.from_simulink("model.slx", block="m/EOM")
"""
from __future__ import annotations

import copy
import dataclasses
import inspect
import json
from pathlib import Path

from generators.model import config as configs
from generators.model.variables import PARAMETERS


def _field(p):
    kind = {"Enumeration": str, "Integer": int}.get(p.type, float if not p.shape else list)
    default = p.default
    return (p.name, kind, dataclasses.field(default_factory=lambda: copy.deepcopy(default),
                                            metadata={"description": p.description,
                                                      "simulink": p.simulink, "rule": p.rule}))


def _check(self):
    checked, warnings = configs.complete(dataclasses.asdict(self))
    for name, value in checked.items():
        object.__setattr__(self, name, value)  # coerced: numbers as floats, matrices nested
    object.__setattr__(self, "_warnings", tuple(warnings))


def _as_dict(self) -> dict:
    """Parameter values by FMU name (the JSON config shape)."""
    return {f.name: copy.deepcopy(getattr(self, f.name)) for f in dataclasses.fields(self)}


def _replace(self, **changes) -> "Config":
    return dataclasses.replace(self, **changes)


def _warnings(self) -> tuple:
    """What was accepted but is worth saying (the initial-mass clamp, English in metres, an
    inertia that is not symmetric or not physical)."""
    return self._warnings


def _from_json(cls, path) -> "Config":
    config, _ = configs.load(path)
    return cls(**config)


def _from_simulink(cls, model_file, block: str | None = None) -> "Config":
    """The configuration of one instance of the Aerospace Blockset block in a .slx or .mdl."""
    from generators.simulink.importer import import_block
    _, imported = import_block(model_file, block)
    return cls(**imported.values)


def _to_json(self, path) -> None:
    Path(path).write_text(json.dumps(self.as_dict(), indent=2) + "\n")


Config = dataclasses.make_dataclass(
    "Config", [_field(p) for p in PARAMETERS], frozen=True,
    namespace={"__post_init__": _check, "as_dict": _as_dict, "replace": _replace,
               "warnings": property(_warnings), "from_json": classmethod(_from_json),
               "from_simulink": classmethod(_from_simulink), "to_json": _to_json,
               "__doc__": "The block's parameters, checked on construction "
                          "(ConfigError names a broken rule). Fields: "
                          + ", ".join(p.name for p in PARAMETERS) + "."})
Config.__module__ = __name__
_dataclass_init = Config.__init__


def _init(self, *args, **values):
    """The dataclass's __init__, an unknown name refused as the dict path refuses it
    (ConfigError with the nearest parameter), not as a TypeError."""
    unknown = sorted(set(values) - {f.name for f in dataclasses.fields(Config)}, key=str)
    if unknown:
        raise configs._unknown(unknown)
    _dataclass_init(self, *args, **values)


_init.__signature__ = inspect.signature(_dataclass_init)
Config.__init__ = _init
