"""IEC 61131-3 Structured Text target: one FUNCTION_BLOCK per block plus the helper FUNCTIONs,
as a .st file and the same POUs as PLCopen XML (TC6 0201) for CODESYS, TwinCAT and Beremiz.

Only standard ST is printed (no vendor extensions): LREAL everywhere, DINT loop counters,
SQRT and ABS from the standard function set, our own sin/cos/atan2/asin/min/max as FUNCTIONs.
ST has no conditional expression, so every Select becomes an IF statement (only the chosen
branch is evaluated, as in C); a loop becomes FOR over a DINT counter.

What matiec (iec2c, the compiler of Beremiz and OpenPLC) accepts shapes the spelling:

- every real literal lies in the single-precision range (matiec reads literals with strtof):
  a double outside it is printed as an exact product of in-range literals (``literal``);
- the block's array ports have named types (``TYPE EOM_VEC3 : ARRAY[1..3] OF LREAL;
  END_TYPE``): matiec matches array types by name, so a caller's variable of the named type
  passes without iec2c's ``-l`` flag;
- no ARRAY in a FUNCTION_BLOCK's VAR_TEMP (matiec emits invalid C for it): ``x_next`` is a VAR.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from generators import ir
from generators.ir import ArgRef
from generators.targets.printer import RESERVED, Printer, environment, header_lines
from generators.targets.target import Target

TEMPLATES = Path(__file__).parent / "templates"
SAMPLE_LENGTH = "T_sample"  # the kernels' T; a bare T is the TIME literal prefix in some lexers
RESULT = " result"  # the variable a FUNCTION's result is assigned to: printed as its name

# Keywords and standard function/type names of IEC 61131-3 that a local must not take.
ST_RESERVED = RESERVED | frozenset("""
abs acos action add and array asin at atan bool by byte case concat constant cos dint div do
dword else elsif en eno end_action end_case end_for end_function end_function_block end_if
end_program end_repeat end_step end_struct end_transition end_type end_var end_while exit exp
expt false find for from function function_block if initial_step insert int left len limit ln
log lreal lword max mid min mod move mul mux not of or program real ref repeat replace return
right rol ror sel shl shr sin sint sqrt step string struct sub tan then time to transition true
trunc type udint uint ulint until usint var var_access var_config var_external var_global
var_in_out var_input var_output var_temp while word xor lint ltime date tod dt wstring char
method interface property this super null
""".split())


# The single-precision range that matiec's strtof reading of a real literal accepts.
FLT_MAX = float.fromhex("0x1.fffffep+127")
FLT_MIN = 2.0 ** -126
SCALE = 125  # a product's power-of-two factors are 2**125 or 2**-125 (both in range)


def _array_text(dims: tuple, base: str) -> str:
    ranges = ", ".join(f"{lo}..{hi}" for lo, hi in dims)
    return f"ARRAY[{ranges}] OF {base}"


@dataclass
class Declaration:
    """One variable of a POU: name, elementary type, array dimensions, initial value, comment;
    ``named``: the TYPE an array variable is declared with (empty: ARRAY[..] OF written out)."""
    name: str
    type: str
    dims: tuple = ()          # ((lower, upper), ...)
    init: str = ""
    doc: str = ""
    named: str = ""

    @property
    def type_text(self) -> str:
        if self.named:
            return self.named
        return _array_text(self.dims, self.type) if self.dims else self.type


@dataclass
class ArrayType:
    """A named array type: ``TYPE name : ARRAY[dims] OF base; END_TYPE``."""
    name: str
    dims: tuple
    base: str = "LREAL"
    doc: str = ""

    @property
    def type_text(self) -> str:
        return _array_text(self.dims, self.base)


def array_type(shape: tuple) -> ArrayType:
    """The named type of a port's shape: EOM_VEC3, EOM_MAT33 (EOM_MAT12X3 past one digit)."""
    dims = tuple((1, n) for n in shape)
    if len(shape) == 1:
        return ArrayType(f"EOM_VEC{shape[0]}", dims, doc=f"a {shape[0]}-vector")
    if len(shape) == 2:
        rows, cols = shape
        name = f"EOM_MAT{rows}{cols}" if rows < 10 and cols < 10 else f"EOM_MAT{rows}X{cols}"
        return ArrayType(name, dims, doc=f"a {rows} x {cols} matrix, [row, column]")
    raise ValueError(f"no ST array type for a port of shape {shape}")


def port_types(ports) -> list:
    """The named array types the ports use, each once, in order of first use."""
    out: dict = {}
    for v in ports:
        if v.shape:
            t = array_type(tuple(v.shape))
            out.setdefault(t.name, t)
    return list(out.values())


def single_literal(v: float) -> str:
    """IEC real_literal of a double: digits on both sides of the point, exponent after it."""
    mantissa, _, exponent = ir.literal(v).partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + (f"E{exponent}" if exponent else "")


def in_single_range(text: str) -> bool:
    """Whether a real literal's exact decimal value is 0 or within [FLT_MIN, FLT_MAX], so
    strtof reads it without overflow or underflow."""
    x = abs(Fraction(text))
    return x == 0 or Fraction(FLT_MIN) <= x <= Fraction(FLT_MAX)


def literal_factors(v: float) -> list:
    """In-range literals whose product, evaluated left to right in binary64, is exactly v.

    One literal when v's is in range. Otherwise v = m * 2**(+-125 n) with m = v scaled by
    2**(-+125 n) (exact: m is normal) and n the fewest factors that bring m's literal into
    range; m comes first, so the partial products run monotonically from m towards v and each
    is m times a power of two lying between m and v in magnitude: a double no less exact than
    v itself (for a subnormal v too), so every multiplication is exact."""
    text = single_literal(v)
    if in_single_range(text):
        return [text]
    step = SCALE if abs(v) > 1.0 else -SCALE
    factor = single_literal(2.0 ** step)
    n = 1
    while not in_single_range(single_literal(math.ldexp(v, -step * n))):
        n += 1
    factors = [single_literal(math.ldexp(v, -step * n))] + [factor] * n
    product = float(factors[0])
    for f in factors[1:]:
        product *= float(f)
    if product != v or math.copysign(1.0, product) != math.copysign(1.0, v):
        raise ValueError(f"internal: the literal product {factors} is not {v!r}")
    return factors


@dataclass
class Pou:
    """A FUNCTION or FUNCTION_BLOCK: its interface by section and its body lines."""
    name: str
    kind: str                 # FUNCTION or FUNCTION_BLOCK
    doc: str
    sections: list            # [(VAR_INPUT | VAR_OUTPUT | VAR | VAR_TEMP, [Declaration])]
    body: list = field(default_factory=list)
    return_type: str = ""

    @property
    def body_text(self) -> str:
        return "\n".join(self.body)


def identifier(name: str) -> str:
    """An IEC 61131-3 identifier: no leading, trailing or doubled underscore."""
    while "__" in name:
        name = name.replace("__", "_")
    name = name.strip("_")
    return name or "v"


class Scope:
    """Printed names of one POU, unique case-insensitively and clear of reserved words."""

    def __init__(self, taken):
        self.taken = {t.lower() for t in taken}
        self.names: dict = {}

    def name(self, original: str) -> str:
        if original not in self.names:
            self.names[original] = self.fresh(original)
        return self.names[original]

    def fresh(self, stem: str) -> str:
        base = identifier(stem)
        base = base + "_v" if base.lower() in ST_RESERVED else base
        name, k = base, 1
        while name.lower() in self.taken:
            k += 1
            name = f"{base}_{k}"
        self.taken.add(name.lower())
        return name


def _port_elements(ports) -> list:
    """Flat index -> printed element (``F[2]``, ``DCM_bi[1, 3]``, ``m_dot``), port order."""
    out = []
    for v in ports:
        if not v.shape:
            out.append(v.name)
        elif len(v.shape) == 1:
            out += [f"{v.name}[{i + 1}]" for i in range(v.shape[0])]
        else:
            out += [f"{v.name}[{i + 1}, {j + 1}]" for i in range(v.shape[0])
                    for j in range(v.shape[1])]
    return out


def _port_declarations(ports) -> list:
    """A block's ports; array ports have the named types of ``port_types``."""
    return [Declaration(v.name, "LREAL", tuple((1, n) for n in v.shape), doc=v.description,
                        named=array_type(tuple(v.shape)).name if v.shape else "")
            for v in ports]


class STPrinter(Printer):
    indent = "    "
    comparison = {"<": "<", "<=": "<=", ">": ">", ">=": ">=", "==": "=", "!=": "<>"}
    logic_ops = {"and": "AND", "or": "OR", "not": "NOT"}
    natives = {"sqrt": "SQRT", "abs": "ABS", "min": "EOM_MIN", "max": "EOM_MAX"}
    statement_end = ";"
    lowers_selects = True
    def __init__(self, module):
        super().__init__(module)
        face = module.interface
        self.block_name = face.identifier
        self.elements = {"u": _port_elements(face.inputs), "y": _port_elements(face.outputs)}
        self.scope = Scope(())
        self.counters: list = []

    # ------------------------------------------------------------ names
    def function_name(self, name: str) -> str:
        return f"EOM_{name.upper()}"

    def var(self, name: str) -> str:
        return self.scope.name(name)

    def arg(self, array, ref: ArgRef) -> str:
        if array is not None and array.scalar:
            return SAMPLE_LENGTH
        if ref.array in self.elements:
            return self.elements[ref.array][ref.index]
        return f"{ref.array}[{ref.index}]"

    # ------------------------------------------------------------ expressions
    def literal(self, v: float) -> str:
        """An IEC real_literal in the single-precision range, or the exact product of such
        literals (``literal_factors``) where v's own literal is outside it."""
        return " * ".join(literal_factors(v))

    def logic(self, op: str, args: list) -> str:
        if op == "not":  # NOT binds tighter than a comparison in ST
            return f"NOT ({args[0]})"
        return super().logic(op, args)

    # a negation is parenthesised wherever it is an operand
    def print_Neg(self, e):
        return super().print_Neg(e)[0], 0

    # ... and so is a literal product (its factors must be multiplied first, left to right)
    def print_Const(self, e):
        text, prec = super().print_Const(e)
        return text, 0 if text.startswith("-") or " * " in text else prec

    # ------------------------------------------------------------ statements
    def assign(self, target: str, value: str) -> str:
        return f"{target} := {value};"

    def if_lines(self, cond):
        return f"IF {cond} THEN", "ELSE", "END_IF;"

    def loop_open(self, count, depth):
        while len(self.counters) <= depth:
            self.counters.append(self.scope.fresh(f"pass{len(self.counters) + 1}"))
        return f"FOR {self.counters[depth]} := 1 TO LREAL_TO_DINT({count}) DO"

    def loop_close(self):
        return "END_FOR;"

    def start_pou(self, taken):
        self.scope = Scope(taken)
        self.temporaries, self.counters = [], []

    def locals(self, names: list) -> list:
        """Declarations of a POU's locals, the select temporaries and the loop counters (call
        after its body is printed)."""
        out = [Declaration(self.var(n), "LREAL") for n in names]
        out += [Declaration(self.var(n), "LREAL") for n in self.temporaries]
        return out + [Declaration(c, "DINT") for c in self.counters]

    # ------------------------------------------------------------ POUs
    def helpers(self) -> list:
        """EOM_MIN/EOM_MAX with exactly ``a < b ? a : b`` semantics (signed zeros, NaN)."""
        out = []
        for name, op in (("min", "<"), ("max", ">")):
            if name not in self.natives_used():
                continue
            fn = self.natives[name]
            out.append(Pou(fn, "FUNCTION", f"{name} as a {op} b ? a : b (IEEE order kept)",
                           [("VAR_INPUT", [Declaration("a", "LREAL"), Declaration("b", "LREAL")])],
                           [f"IF a {op} b THEN", f"    {fn} := a;", "ELSE", f"    {fn} := b;",
                            "END_IF;"], "LREAL"))
        return out

    def pou_names(self) -> list:
        face = self.module.interface
        return ([self.natives["min"], self.natives["max"], self.block_name]
                + [self.function_name(f.name) for f in self.module.functions]
                + [t.name for t in port_types(face.inputs + face.outputs)])

    def function(self, f: ir.Function) -> Pou:
        name = self.function_name(f.name)
        self.start_pou(self.pou_names())
        params = [Declaration(self.var(a), "LREAL") for a in f.params]
        self.scope.names[RESULT] = name  # a FUNCTION returns by assigning its own name
        lines = self.function_lines(f, RESULT, 0)
        return Pou(name, "FUNCTION", f.doc, [("VAR_INPUT", params), ("VAR", self.locals(f.locals))],
                   lines, "LREAL")

    def block(self) -> Pou:
        face = self.module.interface
        init, outputs, update = (self.module.kernel(n) for n in ("initialize", "outputs", "update"))
        states = face.scalars(face.states)
        inputs = [Declaration("RESET", "BOOL", doc="TRUE: restart at the initial state first"),
                  *_port_declarations(face.inputs),
                  Declaration(SAMPLE_LENGTH, "LREAL",
                              doc="Sample length in s (the configured sample_time when > 0)")]
        # x_next is a VAR, not a VAR_TEMP (matiec emits invalid C for an ARRAY in VAR_TEMP):
        # every element is written before it is read in each call, so keeping it between
        # calls changes nothing
        state = [Declaration("x", "LREAL", ((0, len(states) - 1),),
                             doc="State: " + " ".join(states)),
                 Declaration("initialized", "BOOL", init="FALSE"),
                 Declaration("x_next", "LREAL", ((0, len(states) - 1),),
                             doc="The state after this sample (written in full before read)")]
        interface = inputs + _port_declarations(face.outputs) + state
        self.start_pou(self.pou_names() + [d.name for d in interface])
        lines = ["IF RESET OR NOT initialized THEN"]
        lines += self.lines(init.body, init.arrays, 1)
        lines += ["    initialized := TRUE;", "END_IF;"]
        lines += self.lines(outputs.body, outputs.arrays, 0)
        lines += self.lines(update.body, update.arrays, 0)
        lines += [f"x[{i}] := x_next[{i}];" for i in range(len(states))]
        names = list(dict.fromkeys(outputs.locals + update.locals))
        temps = self.locals(names)
        doc = (f"{face.title}. Call once per sample: the outputs "
               "are those at the start of the sample (from the state and these inputs), then the "
               "state advances by one sample of length T with the inputs held.")
        return Pou(self.block_name, "FUNCTION_BLOCK", doc,
                   [("VAR_INPUT", inputs), ("VAR_OUTPUT", _port_declarations(face.outputs)),
                    ("VAR", state), ("VAR_TEMP", temps)], lines)

    def pous(self) -> list:
        return self.helpers() + [self.function(f) for f in self.module.functions] + [self.block()]


def comment(text: str) -> str:
    if "*)" in text or "(*" in text:
        raise ValueError(f"text cannot go into an ST comment: {text!r}")
    return f"(* {text} *)"


def render(module) -> dict:
    if not module.folded:
        raise ValueError("the st target prints folded parameters only (the exported code)")
    pous = STPrinter(module).pous()
    for pou in pous:
        if "]]>" in pou.body_text:
            raise ValueError(f"{pou.name}: body cannot go into an XML CDATA section")
    env = environment(TEMPLATES)
    env.filters["comment"] = comment
    name = module.interface.identifier
    face = module.interface
    ctx = dict(pous=pous, types=port_types(face.inputs + face.outputs),
               header=header_lines(module, TARGET), project=name)
    return {f"{name}.st": env.get_template("pous.st.jinja").render(**ctx),
            f"{name}.xml": env.get_template("pous.xml.jinja").render(**ctx)}


TARGET = Target(
    "st", "IEC 61131-3 Structured Text", "plc",
    "The PLC must compute LREAL as IEEE 754 binary64 with every operation rounded as written "
    "(no fused multiply-add, no fast-math optimisation).",
    "<model>.st (FUNCTION_BLOCK and FUNCTIONs), <model>.xml (the same POUs as PLCopen TC6 XML)",
    render, harness="no PLC runtime is packaged: the tests run the .st in a strict interpreter "
    "(tests/st_interpreter.py, docs/plc.md)")
