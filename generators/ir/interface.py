"""What a module's kernels read and write, by name: the module's interface.

Printers, templates, the HDL port tables, the FMU generator and the Python API read names,
sizes, units and descriptions from here instead of knowing the block: a kernel array ``u``,
``x``, ``y`` or ``p`` is laid out as its groups, in order.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


def scalar_names(name: str, shape: tuple) -> list:
    """The structured names of a group's elements: x, x[1].., x[1,1].. (matrices row-major)."""
    if not shape:
        return [name]
    if len(shape) == 1:
        return [f"{name}[{i + 1}]" for i in range(shape[0])]
    return [f"{name}[{i + 1},{j + 1}]" for i in range(shape[0]) for j in range(shape[1])]


@dataclass(frozen=True)
class Group:
    """A named run of an array's elements: a port, a state or a parameter (matrices
    row-major)."""
    name: str
    shape: tuple      # () a scalar, (n,) a vector, (3, 3) a matrix
    offset: int       # index of its first element in the array
    units: tuple      # each element's unit in the configuration's unit system ("" none)
    description: str

    @property
    def size(self) -> int:
        return math.prod(self.shape) if self.shape else 1

    def scalar_names(self) -> list:
        return scalar_names(self.name, self.shape)


@dataclass(frozen=True)
class Quote:
    """A value a message quotes: a parameter scalar, or a whole matrix parameter (count 9),
    from the record's index first on."""
    name: str
    first: int
    count: int


@dataclass(frozen=True)
class RuleText:
    """What status k of the check_parameters kernel means: the parameter, the record index of
    the value it quotes (-1: the whole parameter), the rule, and the other values it compares
    against (a text ends naming the last of them: "must be < full_mass")."""
    parameter: str
    scalar: int
    text: str
    others: tuple = ()


@dataclass(frozen=True)
class WarningText:
    """What element k of the check_warnings kernel's result means: the message, with a "{}"
    for each quoted value, and the unit systems it applies in (those starting with units)."""
    parameter: str
    text: str
    quotes: tuple
    units: str = ""


@dataclass(frozen=True)
class Interface:
    identifier: str   # the model identifier (file and type names)
    title: str        # the block's name
    inputs: tuple     # groups of u
    states: tuple     # groups of x
    outputs: tuple    # groups of y
    parameters: tuple  # groups of the parameter record p (runtime mode)
    rules: tuple = ()  # RuleText of each check_parameters status, 1-based
    warnings: tuple = ()  # WarningText of each check_warnings element

    @staticmethod
    def scalars(groups) -> list:
        return [n for g in groups for n in g.scalar_names()]

    @staticmethod
    def size(groups) -> int:
        return sum(g.size for g in groups)

    @property
    def sizes(self) -> dict:
        """Elements of each kernel array: u, x, y, p."""
        return {"u": self.size(self.inputs), "x": self.size(self.states),
                "y": self.size(self.outputs), "p": self.size(self.parameters)}
