"""The block's kernels, written against the IR: initialize, derivatives, outputs, update, and
the parameter check of the runtime mode. generators/pipeline.py turns them into a module."""
from __future__ import annotations

from generators import ir
from generators.ir import Array, ArgRef, Builder, Function, Kernel, Param, Var
from generators.model import elementary, equations as eq, rules
from generators.model.variables import (INPUT_SCALARS, OUTPUT_SCALARS, PARAMETER_SCALARS,
                                        STATE_SCALARS)

N_STATES, N_INPUTS, N_OUTPUTS = len(STATE_SCALARS), len(INPUT_SCALARS), len(OUTPUT_SCALARS)


def elementary_functions() -> list:
    out = []
    for name, build, arity in elementary.FUNCTIONS:
        b = Builder()
        params = ["x"] if arity == 1 else ["y", "x"]
        result = ir.lift(build(b, *[Var(p) for p in params]))
        out.append(Function(name, f"{name} of our own, identical doubles in every language",
                            params, b.body, result, b.local_names))
    return out


def _arrays(*specs):
    names = {"x": STATE_SCALARS, "u": INPUT_SCALARS, "y": OUTPUT_SCALARS,
             "xdot": [f"d/dt {n}" for n in STATE_SCALARS], "x_next": STATE_SCALARS}
    sizes = {"x": N_STATES, "u": N_INPUTS, "y": N_OUTPUTS, "xdot": N_STATES, "x_next": N_STATES}
    return [Array(n, sizes[n], out, tuple(names[n])) for n, out in specs]


def _kernel(name, doc, arrays, build):
    b = Builder()
    refs = {a.name: [ArgRef(a.name, i) for i in range(a.size)] for a in arrays if not a.output}
    results = build(b, refs)
    out = next(a for a in arrays if a.output)
    for i, e in enumerate(results):
        b.store(ArgRef(out.name, i), e)
    return Kernel(name, doc, arrays, b.body)


def block_kernels() -> list:
    planet, mass = eq.Planet(), eq.MassProperties()
    T = Array("T", 1, False, ("T",), scalar=True)
    return [
        _kernel("initialize", "The state at the start time.", _arrays(("x", True)),
                lambda b, r: eq.initial_state(b, planet, mass)),
        _kernel("derivatives", "The state derivative from the state and the inputs.",
                _arrays(("x", False), ("u", False), ("xdot", True)),
                lambda b, r: eq.derivatives(b, planet, mass, r["x"], r["u"])[0]),
        _kernel("outputs", "The 55 outputs from the state and the inputs.",
                _arrays(("x", False), ("u", False), ("y", True)),
                lambda b, r: eq.outputs(b, planet, mass, r["x"], r["u"])),
        _kernel("update", "One sample: the state after a sample of length T (or sample_time "
                "when it is > 0) with the inputs held.",
                _arrays(("x", False), ("u", False)) + [T] + _arrays(("x_next", True)),
                lambda b, r: eq.update(b, planet, mass, r["x"], r["u"], ArgRef("T", 0))),
    ]


def check_kernel() -> Kernel:
    """status[0] = 1-based index of the first broken rule in rules.RULES, or 0."""
    b = Builder()
    status = 0.0
    for k in reversed(range(len(rules.RULES))):
        ok = rules.RULES[k].holds(Param)
        status = ir.select(ok, status, float(k + 1))
    b.store(ArgRef("status", 0), status)
    return Kernel("check_parameters", "Index (1-based) of the first broken parameter rule, or 0.",
                  [Array("status", 1, True, ("status",))], b.body)


def rule_texts() -> list:
    """What each status of check_parameters means (the messages the FMU glue prints)."""
    index = {n: i for i, n in enumerate(PARAMETER_SCALARS)}
    return [ir.RuleText(r.parameter, index.get(r.scalar, -1), r.text) for r in rules.RULES]
