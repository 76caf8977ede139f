"""The intermediate representation: expressions, statements, functions and kernels.

Every value is an IEEE double. Integers (loop counts, the substep count) are doubles holding
whole numbers. Nothing here knows about a language: printers walk these nodes.

Evaluation order is the tree's order: ``a + b + c`` is ``(a + b) + c`` and no pass reassociates.
Constant folding only replaces a subtree whose leaves are all constants by the double that the
same operations give, so folded and runtime code compute identical doubles.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence, Union

Number = Union[int, float]


# ---------------------------------------------------------------- expressions
class Expr:
    """Base of every expression node; operators build new nodes."""

    __slots__ = ()

    def __add__(self, o): return BinOp("+", self, lift(o))
    def __radd__(self, o): return BinOp("+", lift(o), self)
    def __sub__(self, o): return BinOp("-", self, lift(o))
    def __rsub__(self, o): return BinOp("-", lift(o), self)
    def __mul__(self, o): return BinOp("*", self, lift(o))
    def __rmul__(self, o): return BinOp("*", lift(o), self)
    def __truediv__(self, o): return BinOp("/", self, lift(o))
    def __rtruediv__(self, o): return BinOp("/", lift(o), self)
    def __neg__(self): return Neg(self)
    def __pos__(self): return self
    def __lt__(self, o): return Compare("<", self, lift(o))
    def __le__(self, o): return Compare("<=", self, lift(o))
    def __gt__(self, o): return Compare(">", self, lift(o))
    def __ge__(self, o): return Compare(">=", self, lift(o))
    # == and != stay Python's identity so nodes can live in dicts; use eq()/ne().
    __hash__ = object.__hash__


@dataclass(frozen=True, eq=False)
class Const(Expr):
    value: float

    def __post_init__(self):
        object.__setattr__(self, "value", float(self.value))


@dataclass(frozen=True, eq=False)
class Param(Expr):
    """A parameter by its FMU scalar name; folded to a constant or read from a record."""
    name: str


@dataclass(frozen=True, eq=False)
class Var(Expr):
    """A scalar local of the enclosing kernel or function."""
    name: str


@dataclass(frozen=True, eq=False)
class ArgRef(Expr):
    """Element ``index`` of the kernel's array argument ``array``."""
    array: str
    index: int


@dataclass(frozen=True, eq=False)
class BinOp(Expr):
    op: str
    left: Expr
    right: Expr


@dataclass(frozen=True, eq=False)
class Neg(Expr):
    operand: Expr


@dataclass(frozen=True, eq=False)
class Compare(Expr):
    op: str  # < <= > >= == !=
    left: Expr
    right: Expr


@dataclass(frozen=True, eq=False)
class Logic(Expr):
    op: str  # and, or, not
    operands: tuple


@dataclass(frozen=True, eq=False)
class Select(Expr):
    """``cond ? if_true : if_false``; only the chosen branch need be evaluated."""
    cond: Expr
    if_true: Expr
    if_false: Expr


@dataclass(frozen=True, eq=False)
class Call(Expr):
    """A call of a native function (``NATIVE``) or of a Function of the module."""
    func: str
    args: tuple


NATIVE = {"sqrt": 1, "abs": 1, "min": 2, "max": 2}


def lift(v) -> Expr:
    if isinstance(v, Expr):
        return v
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return Const(v)
    raise TypeError(f"cannot use {v!r} in an expression")


# Polymorphic helpers: on floats they compute, on nodes they build. The elementary functions
# and the model are written against these so that the same source runs as plain Python.
def _is_num(*vs):
    return all(isinstance(v, (int, float, bool)) for v in vs)


def select(cond, a, b):
    if isinstance(cond, bool):
        return a if cond else b
    return Select(lift(cond), lift(a), lift(b))


def sqrt(x):
    return math.sqrt(x) if _is_num(x) else Call("sqrt", (lift(x),))


def fabs(x):
    return abs(float(x)) if _is_num(x) else Call("abs", (lift(x),))


def fmin(a, b):
    # C fmin/Java Math.min agree with this for non-NaN operands; printers emit a select.
    return (a if a < b else b) if _is_num(a, b) else Call("min", (lift(a), lift(b)))


def fmax(a, b):
    return (a if a > b else b) if _is_num(a, b) else Call("max", (lift(a), lift(b)))


def eq(a, b):
    return a == b if _is_num(a, b) else Compare("==", lift(a), lift(b))


def ne(a, b):
    return a != b if _is_num(a, b) else Compare("!=", lift(a), lift(b))


def both(a, b):
    return (a and b) if _is_num(a, b) else Logic("and", (lift_bool(a), lift_bool(b)))


def either(a, b):
    return (a or b) if _is_num(a, b) else Logic("or", (lift_bool(a), lift_bool(b)))


def lift_bool(v):
    if isinstance(v, bool):
        return Compare("==", Const(1.0), Const(1.0 if v else 0.0))
    return v


# ---------------------------------------------------------------- statements
@dataclass
class Assign:
    """``target = expr``; target is a Var (local) or an ArgRef of an output array."""
    target: Union[Var, ArgRef]
    expr: Expr


@dataclass
class Loop:
    """Run ``body`` ``count`` times (count a whole-number expression, evaluated once).

    Loop-carried scalars are ordinary locals assigned before the loop and reassigned in it."""
    count: Expr
    body: list


Stmt = Union[Assign, Loop]


@dataclass
class Array:
    name: str
    size: int
    output: bool = False
    names: tuple = ()  # scalar names for documentation and harnesses
    scalar: bool = False  # a size-1 input passed by value (the sample length T)


@dataclass
class Kernel:
    """A procedure over fixed-size real arrays (inputs read, outputs written)."""
    name: str
    doc: str
    arrays: list
    body: list
    locals: list = field(default_factory=list)


@dataclass
class Function:
    """A scalar function of scalars with one result; its body may use locals and loops."""
    name: str
    doc: str
    params: list
    body: list
    result: Expr
    locals: list = field(default_factory=list)


@dataclass
class Module:
    """Everything a printer needs: scalar functions, kernels, parameter names."""
    functions: list
    kernels: list
    params: list           # scalar parameter names in record order (runtime mode)
    folded: bool
    config: dict           # the parameter values (for file headers)
    derived: list = field(default_factory=list)  # runtime mode: (name, expr) of derived constants


# ---------------------------------------------------------------- builder
class Builder:
    """Collects statements and fresh local names for one kernel or function body."""

    def __init__(self):
        self.stack = [[]]
        self.local_names = []
        # kernel array names stay free for the arrays
        self._taken = {"x", "u", "y", "t", "p", "d", "xdot", "x_next", "status"}

    def _fresh(self, name):
        # unique case-insensitively: VHDL and Structured Text ignore case
        base, k = name, 1
        while name.lower() in self._taken:
            k += 1
            name = f"{base}_{k}"
        self._taken.add(name.lower())
        self.local_names.append(name)
        return name

    def let(self, name, expr) -> Var:
        """Bind expr to a new local and return it (floats pass through unchanged)."""
        if _is_num(expr):
            return expr
        v = Var(self._fresh(name))
        self.stack[-1].append(Assign(v, lift(expr)))
        return v

    def lets(self, name, exprs) -> list:
        return [self.let(f"{name}{i + 1}", e) for i, e in enumerate(exprs)]

    def var(self, name, init) -> Var:
        """A mutable local (loop-carried): always a local, even for a constant initial value."""
        v = Var(self._fresh(name))
        self.stack[-1].append(Assign(v, lift(init)))
        return v

    def set(self, var: Var, expr):
        self.stack[-1].append(Assign(var, lift(expr)))

    def store(self, ref: ArgRef, expr):
        self.stack[-1].append(Assign(ref, lift(expr)))

    def loop(self, count, body: Callable[[], None]):
        self.stack.append([])
        body()
        stmts = self.stack.pop()
        self.stack[-1].append(Loop(lift(count), stmts))

    @property
    def body(self):
        assert len(self.stack) == 1
        return self.stack[0]


# ---------------------------------------------------------------- traversal
def children(e: Expr) -> tuple:
    if isinstance(e, BinOp) or isinstance(e, Compare):
        return (e.left, e.right)
    if isinstance(e, Neg):
        return (e.operand,)
    if isinstance(e, Logic) or isinstance(e, Call):
        return e.operands if isinstance(e, Logic) else e.args
    if isinstance(e, Select):
        return (e.cond, e.if_true, e.if_false)
    return ()


def rebuild(e: Expr, kids: Sequence[Expr]) -> Expr:
    if isinstance(e, BinOp):
        return BinOp(e.op, *kids)
    if isinstance(e, Compare):
        return Compare(e.op, *kids)
    if isinstance(e, Neg):
        return Neg(*kids)
    if isinstance(e, Logic):
        return Logic(e.op, tuple(kids))
    if isinstance(e, Call):
        return Call(e.func, tuple(kids))
    if isinstance(e, Select):
        return Select(*kids)
    return e


def map_expr(e: Expr, fn: Callable[[Expr], Expr | None], memo=None) -> Expr:
    """Rewrite bottom-up; fn returns a replacement node or None to keep the rebuilt one."""
    memo = {} if memo is None else memo
    hit = memo.get(id(e))
    if hit is not None:
        return hit[1]
    kids = children(e)
    new_kids = [map_expr(k, fn, memo) for k in kids]
    node = e if all(a is b for a, b in zip(kids, new_kids)) else rebuild(e, new_kids)
    out = fn(node)
    out = node if out is None else out
    memo[id(e)] = (e, out)
    return out


def map_body(body: list, fn, memo=None) -> list:
    memo = {} if memo is None else memo
    out = []
    for s in body:
        if isinstance(s, Assign):
            out.append(Assign(s.target, map_expr(s.expr, fn, memo)))
        else:
            out.append(Loop(map_expr(s.count, fn, memo), map_body(s.body, fn, memo)))
    return out


def walk_body(body: list) -> Iterable[Expr]:
    """Every expression root of a body, loops included."""
    for s in body:
        if isinstance(s, Assign):
            yield s.expr
        else:
            yield s.count
            yield from walk_body(s.body)


def walk_expr(e: Expr, seen=None) -> Iterable[Expr]:
    seen = set() if seen is None else seen
    stack = [e]
    while stack:
        n = stack.pop()
        if id(n) in seen:
            continue
        seen.add(id(n))
        yield n
        stack.extend(children(n))


def calls_in(body: list, result: Expr | None = None) -> set:
    names, seen = set(), set()
    roots = list(walk_body(body)) + ([result] if result is not None else [])
    for r in roots:
        for n in walk_expr(r, seen):
            if isinstance(n, Call) and n.func not in NATIVE:
                names.add(n.func)
    return names


# ---------------------------------------------------------------- evaluation (Python doubles)
def _divide(a, b):
    """IEEE division (Python raises on a zero divisor)."""
    if b != 0:
        return a / b
    if a != a or a == 0:
        return math.inf - math.inf  # the hardware's default NaN, as compiled code gives
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


_BIN = {"+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b,
        "/": _divide}
_CMP = {"<": lambda a, b: a < b, "<=": lambda a, b: a <= b, ">": lambda a, b: a > b,
        ">=": lambda a, b: a >= b, "==": lambda a, b: a == b, "!=": lambda a, b: a != b}


def _native(name, args):
    if name == "sqrt":
        return math.sqrt(args[0]) if args[0] >= 0 else math.inf - math.inf
    if name == "abs":
        return abs(args[0])
    if name == "min":
        return args[0] if args[0] < args[1] else args[1]
    return args[0] if args[0] > args[1] else args[1]


class Evaluator:
    """Interprets IR with Python floats: the generator's constant folder and a test oracle."""

    def __init__(self, functions: Sequence[Function], params: dict | None = None):
        self.functions = {f.name: f for f in functions}
        self.params = params or {}

    def expr(self, e: Expr, env: dict):
        if isinstance(e, Const):
            return e.value
        if isinstance(e, Var):
            return env[e.name]
        if isinstance(e, Param):
            return float(self.params[e.name])
        if isinstance(e, ArgRef):
            return env[e.array][e.index]
        if isinstance(e, BinOp):
            return _BIN[e.op](self.expr(e.left, env), self.expr(e.right, env))
        if isinstance(e, Neg):
            return -self.expr(e.operand, env)
        if isinstance(e, Compare):
            return _CMP[e.op](self.expr(e.left, env), self.expr(e.right, env))
        if isinstance(e, Logic):
            vals = [self.expr(o, env) for o in e.operands]
            return (vals[0] and vals[1]) if e.op == "and" else (vals[0] or vals[1]) \
                if e.op == "or" else (not vals[0])
        if isinstance(e, Select):
            return self.expr(e.if_true if self.expr(e.cond, env) else e.if_false, env)
        if isinstance(e, Call):
            args = [self.expr(a, env) for a in e.args]
            if e.func in NATIVE:
                return _native(e.func, args)
            return self.call(e.func, args)
        raise TypeError(f"cannot evaluate {type(e).__name__}")

    def body(self, body: list, env: dict):
        for s in body:
            if isinstance(s, Assign):
                v = self.expr(s.expr, env)
                if isinstance(s.target, Var):
                    env[s.target.name] = v
                else:
                    env[s.target.array][s.target.index] = v
            else:
                for _ in range(int(self.expr(s.count, env))):
                    self.body(s.body, env)

    def call(self, name: str, args: Sequence[float]) -> float:
        f = self.functions[name]
        env = dict(zip(f.params, args))
        self.body(f.body, env)
        return self.expr(f.result, env)

    def kernel(self, k: Kernel, **arrays) -> dict:
        env = {a.name: list(arrays[a.name]) if not a.output else [math.nan] * a.size
               for a in k.arrays}
        self.body(k.body, env)
        return {a.name: env[a.name] for a in k.arrays if a.output}


# ---------------------------------------------------------------- passes
def fold_params(body: list, values: dict) -> list:
    """Folded mode: every Param becomes the constant of its value."""
    return map_body(body, lambda n: Const(float(values[n.name])) if isinstance(n, Param) else None)


def fold_constants(body: list, evaluator: Evaluator) -> list:
    """Replace every subtree whose leaves are constants by its value (same IEEE operations)."""
    def fold(n):
        kids = children(n)
        if not kids or not all(isinstance(k, Const) for k in kids):
            return None
        if isinstance(n, (Compare, Logic)):
            return None  # booleans stay nodes; a Select over a constant condition folds below
        if isinstance(n, Select):
            return None
        return Const(evaluator.expr(n, {}))

    def fold_select(n):
        if isinstance(n, Select) and _const_bool(n.cond) is not None:
            return n.if_true if _const_bool(n.cond) else n.if_false
        return fold(n)

    def _const_bool(c):
        if isinstance(c, (Compare, Logic)) and all(isinstance(k, Const) for k in children(c)):
            return bool(evaluator.expr(c, {}))
        return None

    return map_body(body, fold_select)


def hoist_derived(kernels: list, functions: list) -> list:
    """Runtime mode: lift every maximal parameter-only subtree that is not a bare leaf into a
    derived constant (computed once when parameters are set). Returns (name, expr) pairs and
    rewrites the kernels in place to read them as Params named ``derived:<k>``."""
    derived: list = []
    keys: dict = {}
    const_fns = {f.name for f in functions}  # pure functions of their arguments

    def param_only(n, memo):
        r = memo.get(id(n))
        if r is None:
            if isinstance(n, (Const, Param)):
                r = True
            elif isinstance(n, (Var, ArgRef)):
                r = False
            else:
                r = all(param_only(k, memo) for k in children(n)) and (
                    not isinstance(n, Call) or n.func in NATIVE or n.func in const_fns)
            memo[id(n)] = r
        return r

    def key(n):
        if isinstance(n, Const):
            return ("c", n.value.hex())
        if isinstance(n, Param):
            return ("p", n.name)
        return (type(n).__name__, getattr(n, "op", getattr(n, "func", "")),
                tuple(key(k) for k in children(n)))

    def rewrite(n, memo):
        if isinstance(n, (Const, Param, Var, ArgRef)):
            return n
        if param_only(n, memo):
            if isinstance(n, (Compare, Logic)):
                return n
            k = key(n)
            if k not in keys:
                keys[k] = f"derived:{len(derived)}"
                derived.append((keys[k], n))
            return Param(keys[k])
        kids = children(n)
        new = [rewrite(c, memo) for c in kids]
        return n if all(a is b for a, b in zip(kids, new)) else rebuild(n, new)

    def rewrite_body(body, memo):
        out = []
        for s in body:
            if isinstance(s, Assign):
                out.append(Assign(s.target, rewrite(s.expr, memo)))
            else:
                out.append(Loop(rewrite(s.count, memo), rewrite_body(s.body, memo)))
        return out

    for k in kernels:
        k.body = rewrite_body(k.body, {})
    return derived


def count_ops(body: list, functions: dict, result=None) -> dict:
    """Floating-point operations of one execution as the code is written.

    A call of one of our elementary functions counts as its body's operations; a comparison (and min/max) counts as a compare, a negation as a negation (a
    sign flip, not an add); both branches of a select count (compiled code often computes both
    and blends); a loop with a count that is not a constant is reported as an error."""
    counts = {"add": 0, "mul": 0, "div": 0, "sqrt": 0, "compare": 0, "neg": 0}
    cache: dict = {}

    def add(into, more, times=1):
        for k, v in more.items():
            into[k] += v * times

    def of_function(name):
        if name not in cache:
            f = functions[name]
            cache[name] = count_ops(f.body, functions, f.result)
        return cache[name]

    def expr(e, into):
        stack = [e]
        while stack:
            n = stack.pop()
            stack.extend(children(n))
            if isinstance(n, BinOp):
                into[{"+": "add", "-": "add", "*": "mul", "/": "div"}[n.op]] += 1
            elif isinstance(n, Neg):
                into["neg"] += 1
            elif isinstance(n, Compare):
                into["compare"] += 1
            elif isinstance(n, Call):
                if n.func == "sqrt":
                    into["sqrt"] += 1
                elif n.func in ("min", "max"):
                    into["compare"] += 1
                elif n.func == "abs":
                    into["neg"] += 1
                else:
                    add(into, of_function(n.func))

    def run(b, into):
        for s in b:
            if isinstance(s, Assign):
                expr(s.expr, into)
            else:
                if not isinstance(s.count, Const):
                    raise ValueError("a loop count is not a constant: count a folded module")
                inner = dict.fromkeys(into, 0)
                run(s.body, inner)
                add(into, inner, int(s.count.value))

    run(body, counts)
    if result is not None:
        expr(result, counts)
    counts["flops"] = counts["add"] + counts["mul"] + counts["div"] + counts["sqrt"]
    return counts


def assignment_counts(body: list) -> dict:
    """How many assignments each local has in body, loops included (each counted once)."""
    counts: dict = {}

    def count(b):
        for s in b:
            if isinstance(s, Assign):
                if isinstance(s.target, Var):
                    counts[s.target.name] = counts.get(s.target.name, 0) + 1
            else:
                count(s.body)
    count(body)
    return counts


def locals_of(body: list, result: Expr | None = None) -> list:
    """Local names in first-assignment order."""
    names, seen = [], set()
    def run(b):
        for s in b:
            if isinstance(s, Assign):
                if isinstance(s.target, Var) and s.target.name not in seen:
                    seen.add(s.target.name)
                    names.append(s.target.name)
            else:
                run(s.body)
    run(body)
    return names


def literal(v: float) -> str:
    """The shortest decimal that reads back as the same double in every language."""
    if math.isnan(v) or math.isinf(v):
        raise ValueError(f"non-finite constant {v!r} in generated code")
    r = repr(float(v))
    return r
