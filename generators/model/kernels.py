"""Assemble the block's kernels into an IR module, in folded or runtime parameter mode.

folded:  parameter values become constants; every parameter-only subtree is computed now (the
         initial state included), as the exported code wants.
runtime: parameters are read from a record ``p`` (FMU scalar order); parameter-only subtrees
         are hoisted into a record ``d`` of derived constants filled once by ``prepare``, and
         ``check_parameters`` reports the first broken rule, as the FMU needs.
Both modes run the same operations on the same values, so they give the same doubles.
"""
from __future__ import annotations

from generators import ir
from generators.ir import Array, ArgRef, Assign, Builder, Function, Kernel, Module, Param, Var
from generators.model import elementary, equations as eq, rules
from generators.optimize import optimize_module
from generators.model.variables import (INPUT_SCALARS, OUTPUT_SCALARS, PARAMETER_SCALARS,
                                        STATE_SCALARS, default_config, flatten_config)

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


# ------------------------------------------------------------------ passes
def _propagate_constants(body: list, evaluator) -> list:
    """Substitute locals assigned exactly once with a constant, then fold; repeat."""
    while True:
        body = ir.fold_constants(body, evaluator)
        counts = ir.assignment_counts(body)
        consts = {s.target.name: s.expr for s in body
                  if isinstance(s, Assign) and isinstance(s.target, Var)
                  and isinstance(s.expr, ir.Const) and counts[s.target.name] == 1}
        if not consts:
            return body
        body = [s for s in body if not (isinstance(s, Assign) and isinstance(s.target, Var)
                                        and s.target.name in consts)]
        body = ir.map_body(body, lambda n: consts.get(n.name) if isinstance(n, Var) else None)


def _drop_unread(body: list, result=None) -> list:
    """Remove assignments to locals that nothing reads (repeat until stable)."""
    while True:
        read = set()
        roots = list(ir.walk_body(body)) + ([result] if result is not None else [])
        seen: set = set()
        for r in roots:
            for n in ir.walk_expr(r, seen):
                if isinstance(n, Var):
                    read.add(n.name)

        def unread(s, exprs, bodies):
            dead = isinstance(s, Assign) and isinstance(s.target, Var) and s.target.name not in read
            return [] if dead else None
        new = ir.map_statements(body, unread)
        if sum(1 for _ in ir.walk_statements(new)) == sum(1 for _ in ir.walk_statements(body)):
            return new
        body = new


def fuse_sin_cos(body: list) -> list:
    """Adjacent ``s = sin(v); c = cos(v)`` (either order) of the same local or argument become
    elementary.sincos inlined: one argument reduction, bit-identical to the two calls."""
    taken = {n.lower() for n in ir.locals_of(body)}

    def pair(first, second):
        if not all(isinstance(s, Assign) and isinstance(s.target, Var) for s in (first, second)):
            return None
        calls = [s.expr for s in (first, second)]
        if not all(isinstance(c, ir.Call) and len(c.args) == 1 for c in calls):
            return None
        if {c.func for c in calls} != {"sin", "cos"}:
            return None
        a, b = (c.args[0] for c in calls)
        same = (isinstance(a, Var) and isinstance(b, Var) and a.name == b.name
                and a.name != first.target.name) or (
            isinstance(a, ArgRef) and isinstance(b, ArgRef) and (a.array, a.index) == (b.array, b.index))
        return a if same else None

    def fuse(block):
        out, k = [], 0
        while k < len(block):
            arg = pair(block[k], block[k + 1]) if k + 1 < len(block) else None
            if arg is None:
                out.append(block[k])
                k += 1
                continue
            b = Builder()
            b._taken |= taken
            s, c = elementary.sincos(b, arg)
            taken.update(n.lower() for n in b.local_names)
            by_func = {block[k].expr.func: block[k], block[k + 1].expr.func: block[k + 1]}
            out += b.body + [Assign(by_func["sin"].target, s), Assign(by_func["cos"].target, c)]
            k += 2
        return out

    return ir.map_blocks(body, fuse)


def _finish(k: Kernel):
    k.body = _drop_unread(k.body)
    k.locals = ir.locals_of(k.body)


def build_module(config: dict, folded: bool = True, optimize: bool = True) -> Module:
    """The IR module for a complete, validated config (by variable name, as JSON).

    optimize=False skips the speed passes (generators/optimize.py; for measuring them)."""
    values = flatten_config(config)
    functions = elementary_functions()
    finish = (lambda m: _speed(m, functions)) if optimize else (lambda m: m)
    evaluator = ir.Evaluator(functions, values)
    kernels = block_kernels()
    for f in functions:
        f.locals = ir.locals_of(f.body)
    if folded:
        init = next(k for k in kernels if k.name == "initialize")
        x0 = evaluator.kernel(init)["x"]
        init.body = [Assign(ArgRef("x", i), ir.Const(v)) for i, v in enumerate(x0)]
        for k in kernels:
            if k is not init:
                k.body = _propagate_constants(ir.fold_params(k.body, values), evaluator)
        for k in kernels:
            _finish(k)
        return finish(Module(_used(functions, kernels), kernels, [], True, config))
    derived = ir.hoist_derived(kernels, functions)
    kernels.append(check_kernel())
    index = {n: i for i, n in enumerate(PARAMETER_SCALARS)}
    dindex = {n: i for i, (n, _) in enumerate(derived)}

    def to_record(n):
        if isinstance(n, Param):
            return ArgRef("d", dindex[n.name]) if n.name in dindex else ArgRef("p", index[n.name])
        return None
    prepare = Kernel("prepare", "Derived constants of the parameters, computed once.",
                     [Array("d", len(derived), True, tuple(n for n, _ in derived))],
                     [Assign(ArgRef("d", i), e) for i, (_, e) in enumerate(derived)])
    kernels.insert(0, prepare)
    p = Array("p", len(PARAMETER_SCALARS), False, tuple(PARAMETER_SCALARS))
    d = Array("d", len(derived), False, tuple(n for n, _ in derived))
    for k in kernels:
        k.body = ir.map_body(k.body, to_record)
        reads_d = k.name not in ("prepare", "check_parameters")
        k.arrays = [p] + ([d] if reads_d else []) + k.arrays
        _finish(k)
    # the runtime module does not depend on the values: it carries the defaults for its header
    return finish(Module(_used(functions, kernels), kernels, list(PARAMETER_SCALARS), False,
                         default_config(), derived))


def _speed(module: Module, functions: list) -> Module:
    """The speed passes: common subexpressions, then one reduction for each sin/cos pair."""
    optimize_module(module)
    for k in module.kernels:
        k.body = fuse_sin_cos(k.body)
        k.locals = ir.locals_of(k.body)
    module.functions = _used(functions, module.kernels)
    return module


def _used(functions, kernels) -> list:
    """The functions the kernels call, in definition order."""
    used = set()
    for k in kernels:
        used |= ir.calls_in(k.body)
    changed = True
    while changed:
        changed = False
        for f in functions:
            if f.name in used:
                extra = ir.calls_in(f.body, f.result) - used
                if extra:
                    used |= extra
                    changed = True
    return [f for f in functions if f.name in used]
