"""Test support: run IEC 61131-3 Structured Text with Python doubles, over blark's typed tree.

No ST runtime is packaged, so the tests execute the generated code here. Only the subset the st
printer emits is understood, and anything else is rejected with an STError naming the
construct (never guessed):

- POUs: FUNCTION (VAR_INPUT, VAR) and FUNCTION_BLOCK (VAR_INPUT, VAR_OUTPUT, VAR, VAR_TEMP);
  the block is called from Python (``Program(text).instance(name)``), not from ST.
- Types: LREAL (a Python float, IEEE double), DINT (a Python int, range-checked), BOOL, and
  ARRAY[lo..hi(, lo..hi)] OF LREAL with bounds-checked subscripts, written out or named by a
  ``TYPE name : ARRAY[..] OF LREAL; END_TYPE`` (one per TYPE block, as blark parses it). No
  implicit conversions: an operator's operands must have one type.
- What matiec (iec2c) rejects or miscompiles is refused too: a real literal outside the
  single-precision range (matiec reads literals with strtof), an ARRAY in a FUNCTION_BLOCK's
  VAR_TEMP (matiec emits invalid C for it), and an array port (VAR_INPUT, VAR_OUTPUT) whose
  type is written out instead of named (matiec matches array types by name, so no caller's
  variable could be passed to it without iec2c's -l flag).
- Statements: assignment, IF/ELSIF/ELSE, FOR with a DINT counter (positive step).
- Expressions: literals, variables, array elements, + - * / (IEEE division), unary -, the six
  comparisons, AND OR XOR NOT, calls of the program's functions (positional or formal
  arguments) and of the standard functions SQRT, ABS and LREAL_TO_DINT (whole numbers only).

The compile step turns every node into a Python closure once, so running is fast enough for
hundreds of samples.
"""
from __future__ import annotations

import math
from fractions import Fraction

from blark import parse_source_code
from blark import transform as tf

DINT_RANGE = (-2 ** 31, 2 ** 31 - 1)
# The magnitudes a real literal may have besides 0: single precision's normal range, which
# matiec's strtof reading of a literal accepts without overflow or underflow.
SINGLE_RANGE = (Fraction(2) ** -126, Fraction(float.fromhex("0x1.fffffep+127")))
DEFAULTS = {"LREAL": 0.0, "DINT": 0, "BOOL": False}
NUMERIC = {"LREAL", "DINT"}


class STError(Exception):
    """Code outside the interpreter's subset, or a run-time fault (bounds, DINT range)."""


def _reject(node, what="construct"):
    raise STError(f"unsupported {what}: {type(node).__name__} {str(node)[:60]!r}")


def _dint(v: int) -> int:
    if not DINT_RANGE[0] <= v <= DINT_RANGE[1]:
        raise STError(f"DINT overflow: {v}")
    return v


def _divide(a, b):
    try:
        return a / b
    except ZeroDivisionError:
        if a != a or a == 0.0:
            return math.nan
        return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _sqrt(x):
    return math.sqrt(x) if x >= 0.0 or x != x else math.nan


def _lreal_to_dint(x):
    if x != x or x != math.floor(x):
        raise STError(f"LREAL_TO_DINT of {x!r}: only whole numbers are supported")
    return _dint(int(x))


STANDARD = {"SQRT": (_sqrt, "LREAL", "LREAL"), "ABS": (abs, "LREAL", "LREAL"),
            "LREAL_TO_DINT": (_lreal_to_dint, "LREAL", "DINT")}

ARITHMETIC = {"+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b}
COMPARE = {"<": lambda a, b: a < b, "<=": lambda a, b: a <= b, ">": lambda a, b: a > b,
           ">=": lambda a, b: a >= b, "=": lambda a, b: a == b, "<>": lambda a, b: a != b}
LOGIC = {"AND": lambda a, b: a and b, "OR": lambda a, b: a or b, "XOR": lambda a, b: a != b}


class Slot:
    """A declared variable: frame index, elementary type, array dimensions, section."""

    def __init__(self, index, type_, dims, section):
        self.index, self.type, self.dims, self.section = index, type_, dims, section

    @property
    def size(self):
        return math.prod(hi - lo + 1 for lo, hi in self.dims)

    def flat(self, subscripts):
        k = 0
        for s, (lo, hi) in zip(subscripts, self.dims):
            if not lo <= s <= hi:
                raise STError(f"subscript {s} outside {lo}..{hi}")
            k = k * (hi - lo + 1) + (s - lo)
        return k


SECTIONS = {
    "FUNCTION": {tf.InputDeclarations: "input", tf.FunctionVariableDeclarations: "local"},
    "FUNCTION_BLOCK": {tf.InputDeclarations: "input", tf.OutputDeclarations: "output",
                       tf.VariableDeclarations: "static", tf.TemporaryVariableDeclarations: "temp"},
}


class Pou:
    """One compiled FUNCTION or FUNCTION_BLOCK."""

    def __init__(self, program, node, kind):
        self.program, self.kind = program, kind
        self.name = str(node.name)
        self.slots: dict = {}
        self.inputs: list = []
        self.template: list = []
        self.result_type = None
        if kind == "FUNCTION":
            self.result_type = _return_type(node.return_type)
            self._declare(self.name, self.result_type, (), "result", None)
        for block in node.declarations:
            section = SECTIONS[kind].get(type(block))
            if section is None:
                _reject(block, f"declaration section in a {kind}")
            if getattr(block, "attrs", None) is not None:
                _reject(block, "variable attributes (CONSTANT, RETAIN, ...)")
            for item in block.items:
                self._declaration(item, section)
        self.node = node
        self.body = None

    # ------------------------------------------------------------ declarations
    def _declare(self, name, type_, dims, section, init):
        key = name.lower()
        if key in self.slots:
            raise STError(f"{self.name}: {name} declared twice")
        slot = Slot(len(self.template), type_, dims, section)
        self.slots[key] = slot
        self.template.append([0.0] * slot.size if dims else DEFAULTS[type_] if init is None
                             else init)
        if section == "input":
            self.inputs.append(key)

    def _declaration(self, item, section):
        if isinstance(item, tf.VariableOneInitDeclaration):
            spec = item.init.spec
            if not isinstance(spec, tf.SimpleSpecification):
                _reject(spec, "type")
            type_ = str(spec.type).upper()
            dims = ()
            if type_ in self.program.types:
                dims = self.program.types[type_]
                type_ = "LREAL"
                if item.init.value is not None:
                    _reject(item.init, "array initialisation")
                init = None
            elif type_ not in DEFAULTS:
                raise STError(f"unsupported type {type_}")
            else:
                init = None if item.init.value is None else _constant(item.init.value, type_)
        elif isinstance(item, tf.ArrayVariableInitDeclaration):
            if section in ("input", "output"):
                names = ", ".join(str(v.variable.name) for v in item.variables)
                raise STError(f"{self.name}: anonymous ARRAY type on {section} {names}: matiec "
                              "matches array types by name, so declare a TYPE and use it")
            dims, type_, init = _array_dims(item.init), "LREAL", None
        else:
            _reject(item, "declaration")
        for v in item.variables:
            if v.location is not None:
                _reject(v, "located variable (AT %...)")
            if dims and section == "temp":
                raise STError(f"{self.name}: ARRAY {v.variable.name} in a FUNCTION_BLOCK's "
                              "VAR_TEMP (matiec emits invalid C for it): declare it in VAR")
            self._declare(str(v.variable.name), type_, tuple(dims), section, init)

    # ------------------------------------------------------------ compile
    def compile(self):
        self.body = self._statements(self.node.body)
        self.copies = [s.index for s in self.slots.values() if s.dims]
        self.input_slots = [self.slots[n].index for n in self.inputs]

    def fresh_frame(self):
        frame = list(self.template)
        for i in self.copies:
            frame[i] = list(frame[i])
        return frame

    def call(self, args):
        frame = self.fresh_frame()
        for slot, value in zip(self.input_slots, args):
            frame[slot] = value
        for s in self.body:
            s(frame)
        return frame[0]

    def _statements(self, node) -> list:
        if node is None:
            return []
        if not isinstance(node, tf.StatementList):
            _reject(node, "statement list")
        return [self._statement(s) for s in node.statements]

    def _statement(self, s):
        if isinstance(s, tf.AssignmentStatement):
            return self._assignment(s)
        if isinstance(s, tf.IfStatement):
            return self._if(s)
        if isinstance(s, tf.ForStatement):
            return self._for(s)
        _reject(s, "statement")

    def _assignment(self, s):
        if len(s.variables) != 1:
            _reject(s, "chained assignment")
        value, vtype = self._expr(s.expression)
        target = s.variables[0]
        slot, index = self._lvalue(target)
        if slot.type != vtype:
            raise STError(f"{self.name}: cannot assign {vtype} to {slot.type} {target}")
        if slot.section == "input":
            raise STError(f"{self.name}: assignment to input {target}")
        i = slot.index
        if index is None:
            def run(f):
                f[i] = value(f)
        elif isinstance(index, int):
            def run(f):
                f[i][index] = value(f)
        else:
            def run(f):
                f[i][index(f)] = value(f)
        return run

    def _if(self, s):
        branches = [(s.if_expression, s.statements)] + [(e.if_expression, e.statements)
                                                        for e in s.else_ifs]
        compiled = [(self._condition(c), self._statements(b)) for c, b in branches]
        otherwise = self._statements(s.else_clause.statements) if s.else_clause else []

        def run(f):
            for cond, body in compiled:
                if cond(f):
                    for st in body:
                        st(f)
                    return
            for st in otherwise:
                st(f)
        return run

    def _for(self, s):
        slot, index = self._lvalue(s.control)
        if index is not None or slot.type != "DINT":
            raise STError(f"{self.name}: FOR counter {s.control} must be a DINT variable")
        start, stop = self._dint_expr(s.from_), self._dint_expr(s.to)
        step = self._dint_expr(s.step) if s.step is not None else (lambda f: 1)
        body, i = self._statements(s.statements), slot.index

        def run(f):
            k, last, by = start(f), stop(f), step(f)
            if by <= 0:
                raise STError(f"FOR step {by}: only positive steps are supported")
            while k <= last:
                f[i] = k
                for st in body:
                    st(f)
                k = _dint(k + by)
            f[i] = k
        return run

    def _dint_expr(self, e):
        fn, t = self._expr(e)
        if t != "DINT":
            raise STError(f"{self.name}: {e} is {t}, DINT expected")
        return fn

    def _condition(self, e):
        fn, t = self._expr(e)
        if t != "BOOL":
            raise STError(f"{self.name}: condition {e} is {t}, BOOL expected")
        return fn

    def _lvalue(self, v):
        """(slot, None | constant flat index | index closure) of a variable or element."""
        if isinstance(v, tf.SimpleVariable) and not v.dereferenced:
            slot = self._slot(v.name)
            if slot.dims:
                raise STError(f"{self.name}: whole-array use of {v.name} is not supported")
            return slot, None
        if isinstance(v, tf.MultiElementVariable) and not v.dereferenced \
                and isinstance(v.name, tf.SimpleVariable) and len(v.elements) == 1 \
                and isinstance(v.elements[0], tf.SubscriptList) \
                and not v.elements[0].dereferenced:
            slot = self._slot(v.name.name)
            subs = v.elements[0].subscripts
            if len(subs) != len(slot.dims):
                raise STError(f"{self.name}: {v} needs {len(slot.dims)} subscripts")
            if all(isinstance(x, tf.Integer) for x in subs):
                return slot, slot.flat([_constant(x, "DINT") for x in subs])
            parts = [self._dint_expr(x) for x in subs]
            return slot, lambda f: slot.flat([p(f) for p in parts])
        _reject(v, "variable access")

    def _slot(self, name):
        slot = self.slots.get(str(name).lower())
        if slot is None:
            raise STError(f"{self.name}: undeclared variable {name}")
        return slot

    # ------------------------------------------------------------ expressions
    def _expr(self, e):
        """(closure frame -> value, type) of an expression."""
        if isinstance(e, (tf.Real, tf.Integer, tf.Boolean)):
            t = {tf.Real: "LREAL", tf.Integer: "DINT", tf.Boolean: "BOOL"}[type(e)]
            value = _constant(e, t)
            return (lambda f: value), t
        if isinstance(e, tf.ParenthesizedExpression):
            return self._expr(e.expr)
        if isinstance(e, (tf.SimpleVariable, tf.MultiElementVariable)):
            slot, index = self._lvalue(e)
            i = slot.index
            if index is None:
                return (lambda f: f[i]), slot.type
            if isinstance(index, int):
                return (lambda f: f[i][index]), slot.type
            return (lambda f: f[i][index(f)]), slot.type
        if isinstance(e, tf.UnaryOperation):
            return self._unary(e)
        if isinstance(e, tf.BinaryOperation):
            return self._binary(e)
        if isinstance(e, tf.FunctionCall):
            return self._call(e)
        _reject(e, "expression")

    def _unary(self, e):
        op = str(e.op).upper()
        x, t = self._expr(e.expr)
        if op == "-" and t == "LREAL":
            return (lambda f: -x(f)), t
        if op == "-" and t == "DINT":
            return (lambda f: _dint(-x(f))), t
        if op == "NOT" and t == "BOOL":
            return (lambda f: not x(f)), t
        raise STError(f"{self.name}: unsupported unary {op} on {t}")

    def _binary(self, e):
        op = str(e.op).upper()
        a, ta = self._expr(e.left)
        b, tb = self._expr(e.right)
        if ta != tb:
            raise STError(f"{self.name}: {op} of {ta} and {tb} (no implicit conversion)")
        if op in COMPARE and ta in NUMERIC:
            fn = COMPARE[op]
            return (lambda f: fn(a(f), b(f))), "BOOL"
        if op in LOGIC and ta == "BOOL":
            fn = LOGIC[op]
            return (lambda f: fn(a(f), b(f))), "BOOL"
        if op == "/" and ta == "LREAL":
            return (lambda f: _divide(a(f), b(f))), ta
        if op in ARITHMETIC and ta == "LREAL":
            if op == "+":
                return (lambda f: a(f) + b(f)), ta
            if op == "-":
                return (lambda f: a(f) - b(f)), ta
            return (lambda f: a(f) * b(f)), ta
        if op in ARITHMETIC and ta == "DINT":
            fn = ARITHMETIC[op]
            return (lambda f: _dint(fn(a(f), b(f)))), ta
        raise STError(f"{self.name}: unsupported operator {op} on {ta}")

    def _call(self, e):
        if not isinstance(e.name, tf.SimpleVariable) or e.dereferenced:
            _reject(e, "call")
        name = str(e.name.name)
        params = e.parameters
        if any(not isinstance(p, tf.InputParameterAssignment) for p in params):
            _reject(e, "call parameter (only inputs)")
        if name.upper() in STANDARD:
            fn, tin, tout = STANDARD[name.upper()]
            if len(params) != 1 or params[0].name is not None:
                raise STError(f"{self.name}: {name} takes one positional argument")
            x, t = self._expr(params[0].value)
            if t != tin:
                raise STError(f"{self.name}: {name} of {t} ({tin} expected)")
            return (lambda f: fn(x(f))), tout
        callee = self.program.pous.get(name.lower())
        if callee is None or callee.kind != "FUNCTION":
            raise STError(f"{self.name}: call of unknown or non-FUNCTION {name} "
                          "(function-block calls and other standard functions are unsupported)")
        args = self._arguments(callee, params)
        return (lambda f: callee.call([a(f) for a in args])), callee.result_type

    def _arguments(self, callee, params):
        formal = [p.name is not None for p in params]
        if any(formal) and not all(formal):
            raise STError(f"{self.name}: call of {callee.name} mixes formal and positional")
        if all(formal) and params:
            given = {str(p.name.name).lower(): p.value for p in params}
            if sorted(given) != sorted(callee.inputs):
                raise STError(f"{self.name}: {callee.name} takes {callee.inputs}, "
                              f"got {list(given)}")
            values = [given[n] for n in callee.inputs]
        else:
            if len(params) != len(callee.inputs):
                raise STError(f"{self.name}: {callee.name} takes {len(callee.inputs)} arguments")
            values = [p.value for p in params]
        out = []
        for n, v in zip(callee.inputs, values):
            fn, t = self._expr(v)
            if t != callee.slots[n].type or callee.slots[n].dims:
                raise STError(f"{self.name}: argument {n} of {callee.name} is {t}")
            out.append(fn)
        return out


def _array_dims(init) -> tuple:
    """((lo, hi), ...) of an ARRAY[..] OF LREAL specification without initial values."""
    if init.indirection is not None or init.value is not None:
        _reject(init, "array initialisation")
    spec = init.spec
    base = spec.type
    if not isinstance(base, tf.DataType) or base.indirection is not None \
            or str(base.type_name).upper() != "LREAL":
        _reject(base, "array element type (only LREAL)")
    dims = []
    for r in spec.subranges:
        if not isinstance(r, tf.PartialSubrange):
            _reject(r, "array range")
        dims.append((_constant(r.start, "DINT"), _constant(r.stop, "DINT")))
    return tuple(dims)


def _return_type(node):
    spec = getattr(node, "type", node)
    if isinstance(node, tf.IndirectSimpleSpecification) and (
            node.indirection is not None or node.init_parameters is not None):
        _reject(node, "return type")
    if not isinstance(spec, tf.SimpleSpecification) or str(spec.type).upper() not in DEFAULTS:
        _reject(node, "return type")
    return str(spec.type).upper()


def _constant(node, type_):
    """The value of a literal of the given type (no typed or based literals)."""
    if isinstance(node, tf.Boolean) and type_ == "BOOL":
        return str(node.value).upper() == "TRUE"
    if isinstance(node, tf.Real) and type_ == "LREAL" and node.type_name is None:
        text = str(node.value).replace("_", "")
        if not (Fraction(text) == 0 or SINGLE_RANGE[0] <= abs(Fraction(text)) <= SINGLE_RANGE[1]):
            raise STError(f"real literal {text} outside the single-precision range "
                          "(matiec reads literals with strtof): write it as a product")
        return float(text)
    if isinstance(node, tf.Integer) and type_ == "DINT" and node.type_name is None \
            and "#" not in str(node.value):
        return _dint(int(str(node.value).replace("_", "")))
    raise STError(f"unsupported literal {node} for {type_}")


class Instance:
    """A FUNCTION_BLOCK instance: set inputs, call once per cycle, read outputs and VARs."""

    def __init__(self, pou: Pou):
        self.pou = pou
        self.frame = pou.fresh_frame()
        self.temps = [(s.index, pou.template[s.index]) for s in pou.slots.values()
                      if s.section == "temp"]

    def __setitem__(self, name, value):
        slot = self.pou._slot(name)
        if slot.section != "input":
            raise STError(f"{name} is not an input of {self.pou.name}")
        if slot.dims:
            values = [float(v) for v in value]
            if len(values) != slot.size:
                raise STError(f"{name} takes {slot.size} values")
            self.frame[slot.index] = values
        else:
            self.frame[slot.index] = {"LREAL": float, "DINT": _dint, "BOOL": bool}[slot.type](value)

    def __getitem__(self, name):
        value = self.frame[self.pou._slot(name).index]
        return list(value) if isinstance(value, list) else value

    def __call__(self, **inputs):
        for k, v in inputs.items():
            self[k] = v
        f = self.frame
        for i, v in self.temps:
            f[i] = list(v) if isinstance(v, list) else v
        for s in self.pou.body:
            s(f)


class Program:
    """The POUs of one ST source text, parsed with blark and compiled."""

    def __init__(self, text: str, tree=None):
        tree = tree if tree is not None else parse(text)
        self.pous: dict = {}
        self.types: dict = {}   # upper-case name -> dims of the named ARRAY OF LREAL types
        for item in tree.items:
            if isinstance(item, tf.DataTypeDeclaration):
                self._type(item)
        for item in tree.items:
            if isinstance(item, tf.DataTypeDeclaration):
                continue
            kind = {tf.Function: "FUNCTION", tf.FunctionBlock: "FUNCTION_BLOCK"}.get(type(item))
            if kind is None:
                _reject(item, "program item (only TYPE, FUNCTION and FUNCTION_BLOCK)")
            if kind == "FUNCTION_BLOCK" and (item.extends or item.implements or item.access):
                _reject(item, "function block modifiers")
            if kind == "FUNCTION" and item.access is not None:
                _reject(item, "function modifiers")
            pou = Pou(self, item, kind)
            if pou.name.lower() in self.pous or pou.name.upper() in self.types:
                raise STError(f"{pou.name} declared twice")
            self.pous[pou.name.lower()] = pou
        for pou in self.pous.values():
            pou.compile()

    def _type(self, item):
        """A ``TYPE name : ARRAY[..] OF LREAL; END_TYPE`` (no other data types)."""
        decl = item.declaration
        if item.access is not None or not isinstance(decl, tf.ArrayTypeDeclaration):
            _reject(decl if decl is not None else item, "data type (only named ARRAY OF LREAL)")
        name = str(decl.name).upper()
        if name in self.types or name in DEFAULTS:
            raise STError(f"type {decl.name} declared twice")
        self.types[name] = _array_dims(decl.init)

    def instance(self, name: str) -> Instance:
        pou = self.pous.get(name.lower())
        if pou is None or pou.kind != "FUNCTION_BLOCK":
            raise STError(f"no FUNCTION_BLOCK {name}")
        return Instance(pou)


def parse(text: str):
    """blark's typed tree of a source text; a parse failure is an STError."""
    result = parse_source_code(text)
    if result.exception is not None:
        raise STError(f"blark cannot parse the source: {result.exception}")
    return result.transform()
