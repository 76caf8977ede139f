"""The printer base: one method per IR node kind; languages override what differs.

Parentheses follow the tree exactly (a right operand of equal precedence is always
parenthesised, because floating-point + and * are not associative), so every language
evaluates the same operations in the same order.
"""
from __future__ import annotations

import json
from pathlib import Path

import jinja2

from generators import ir
from generators.ir import (ArgRef, Assign, BinOp, Call, Compare, Const, Logic, Loop, Neg, Select,
                           Var)

PREC = {"select": 1, "or": 2, "and": 3, "not": 4, "cmp": 5, "+": 6, "-": 6, "*": 7, "/": 7,
        "neg": 8, "atom": 9}

# Keywords and predefined names of every target language (compared lower-case).
RESERVED = frozenset("""
auto break case char const continue default do double else enum extern float for goto if inline
int long register restrict return short signed sizeof static struct switch typedef union unsigned
void volatile while bool class delete new namespace template this throw try catch public private
protected virtual operator friend using and or not xor final abstract boolean byte extends
implements import instanceof interface native package super synchronized throws transient
strictfp var record yield as fn impl let loop match mod move mut pub ref self crate trait type
unsafe use where dyn box in false true none def del elif except finally from global is lambda
nonlocal pass raise with assert async await end function endfunction elseif global persistent
parfor spmd otherwise classdef methods properties events pi eps inf nan i j e abs access after
alias all architecture array assert attribute begin block body buffer bus component configuration
constant disconnect downto entity exit file generate generic group guarded impure inertial inout
label library linkage literal map nand next nor null of on open others out port postponed
procedure process pure range reject rem report return rol ror select severity shared signal sla
sll sra srl subtype then to transport unaffected units until variable wait when xnor real integer
time sin cos tan sqrt exp log ln atan atan2 asin acos min max floor ceil round trunc sign always
assign begin buf bufif0 bufif1 casex casez cmos deassign defparam disable edge endcase endmodule
endprimitive endspecify endtable endtask event force forever fork highz0 highz1 initial input
join large macromodule medium module negedge nmos notif0 notif1 output parameter pmos posedge
primitive pull0 pull1 pulldown pullup rcmos realtime reg release repeat rnmos rpmos rtran
rtranif0 rtranif1 scalared small specify specparam strong0 strong1 supply0 supply1 table task
tran tranif0 tranif1 tri tri0 tri1 triand trior trireg vectored wand weak0 weak1 wire wor logic
bit shortint longint shortreal string chandle dist unique priority context export extern
program property sequence covergroup coverpoint cross bins constraint solve before randomize
rand randc local protected void modport clocking interface endinterface final always_ff
always_comb always_latch genvar localparam signed unsigned var automatic by elsif end_if end_for
end_while end_case end_var var_input var_output var_in_out var_temp function_block
end_function_block end_function program end_program lreal dint sint usint uint udint ulint lint
word dword lword date tod dt r_edge f_edge at retain non_retain on step struct end_struct
configuration resource task with of exp expt mux sel limit lt le gt ge eq ne move
""".split())

# What each language needs for its doubles to be the IEEE doubles written (file headers).
CAVEATS = {
    "c": "Compile without fast-math; the file itself switches FMA contraction off (GCC and "
         "clang pragmas), so every operation is rounded as written and the doubles equal "
         "every other target's.",
    "python": "CPython floats are IEEE doubles rounded as written; nothing to set.",
    "java": "Java 17 arithmetic is strict IEEE 754 (no FMA contraction, no extended "
            "precision); nothing to set.",
    "rust": "rustc never contracts to FMA or uses fast-math unless asked; nothing to set.",
    "matlab": "MATLAB and GNU Octave compute scalars in IEEE doubles rounded as written; "
              "nothing to set.",
    "st": "The PLC must compute LREAL as IEEE 754 binary64 with every operation rounded as "
          "written (no fused multiply-add, no fast-math optimisation).",
    "hdl": "Simulation only: the cores compute in real (IEEE doubles in Icarus, Verilator and "
           "GHDL); only the ports are Q16.16.",
}
CAVEATS["cpp"] = CAVEATS["c"]


class Printer:
    """Expression and statement printing for a C-like language."""

    indent = "    "
    comparison = {"<": "<", "<=": "<=", ">": ">", ">=": ">=", "==": "==", "!=": "!="}
    logic_ops = {"and": "&&", "or": "||", "not": "!"}
    natives = {"sqrt": "sqrt", "abs": "fabs", "min": "eom_min", "max": "eom_max"}
    statement_end = ";"

    def __init__(self, module: ir.Module):
        self.module = module

    # ------------------------------------------------------------ names
    def function_name(self, name: str) -> str:
        return f"eom_{name}"

    def var(self, name: str) -> str:
        """A local's name, suffixed where it is a word of any target language (so every
        target spells a local the same way)."""
        return name + "_v" if name.lower() in RESERVED else name

    def arg(self, array: ir.Array | None, ref: ArgRef) -> str:
        if array is not None and array.scalar:
            return ref.array
        return f"{ref.array}[{ref.index}]"

    # ------------------------------------------------------------ expressions
    def literal(self, v: float) -> str:
        return ir.literal(v)

    def call(self, func: str, args: list) -> str:
        name = self.natives.get(func) or self.function_name(func)
        return f"{name}({', '.join(args)})"

    def select(self, cond: str, a: str, b: str) -> str:
        return f"({cond} ? {a} : {b})"

    def binop(self, op: str, a: str, b: str) -> str:
        return f"{a} {op} {b}"

    def negate(self, a: str) -> str:
        return f"-{a}"

    def logic(self, op: str, args: list) -> str:
        if op == "not":
            return f"{self.logic_ops['not']}({args[0]})"
        return f" {self.logic_ops[op]} ".join(args)

    def expr(self, e: ir.Expr, arrays: dict | None = None) -> str:
        self._arrays = arrays or {}
        return self._expr(e)[0]

    def _wrap(self, e, prec, right=False):
        text, p = self._expr(e)
        if p < prec or (right and p == prec):
            return f"({text})"
        return text

    def _expr(self, e) -> tuple:
        if isinstance(e, Const):
            text = self.literal(e.value)
            return text, PREC["neg"] if text.startswith("-") else PREC["atom"]
        if isinstance(e, Var):
            return self.var(e.name), PREC["atom"]
        if isinstance(e, ArgRef):
            return self.arg(self._arrays.get(e.array), e), PREC["atom"]
        if isinstance(e, BinOp):
            p = PREC[e.op]
            return self.binop(e.op, self._wrap(e.left, p), self._wrap(e.right, p, True)), p
        if isinstance(e, Neg):
            return self.negate(self._wrap(e.operand, PREC["atom"])), PREC["neg"]
        if isinstance(e, Compare):
            p = PREC["cmp"]
            return (f"{self._wrap(e.left, p + 1)} {self.comparison[e.op]} "
                    f"{self._wrap(e.right, p + 1)}"), p
        if isinstance(e, Logic):
            # nested and/or always get parentheses (C compilers warn about mixing them)
            p = PREC[e.op]
            return self.logic(e.op, [self._wrap(o, PREC["cmp"]) for o in e.operands]), p
        if isinstance(e, Select):
            return self.select(self._wrap(e.cond, PREC["select"] + 1),
                               self._wrap(e.if_true, PREC["select"] + 1),
                               self._wrap(e.if_false, PREC["select"] + 1)), PREC["atom"]
        if isinstance(e, Call):
            return self.call(e.func, [self._expr(a)[0] for a in e.args]), PREC["atom"]
        raise TypeError(f"no printer for {type(e).__name__}")

    # ------------------------------------------------------------ statements
    def assign(self, target: str, value: str) -> str:
        return f"{target} = {value}{self.statement_end}"

    def loop_open(self, count: str, depth: int) -> str:
        i = f"i{depth}"
        return f"for (long {i} = 0; {i} < (long)({count}); ++{i}) {{"

    def loop_close(self) -> str:
        return "}"

    def target(self, t) -> str:
        return self.var(t.name) if isinstance(t, Var) else self.arg(self._arrays.get(t.array), t)

    def statements(self, body: list, arrays: dict, level: int = 1, depth: int = 0) -> list:
        lines = []
        pad = self.indent * level
        for s in body:
            if isinstance(s, Assign):
                value = self.expr(s.expr, arrays)
                lines.append(pad + self.assign(self.target(s.target), value))
            else:
                lines.append(pad + self.loop_open(self.expr(s.count, arrays), depth))
                lines += self.statements(s.body, arrays, level + 1, depth + 1)
                if self.loop_close():
                    lines.append(pad + self.loop_close())
        return lines

    def body(self, body: list, arrays: list, level: int = 1) -> str:
        return "\n".join(self.statements(body, {a.name: a for a in arrays}, level))

    def natives_used(self) -> set:
        """Native functions called anywhere in the module (helpers are emitted only if used)."""
        used, seen = set(), set()
        roots = [r for k in self.module.kernels for r in ir.walk_body(k.body)]
        roots += [r for f in self.module.functions for r in list(ir.walk_body(f.body)) + [f.result]]
        for r in roots:
            for n in ir.walk_expr(r, seen):
                if isinstance(n, Call) and n.func in ir.NATIVE:
                    used.add(n.func)
        return used

    def arrays_read(self, k: ir.Kernel) -> set:
        seen, names = set(), set()
        for r in ir.walk_body(k.body):
            for n in ir.walk_expr(r, seen):
                if isinstance(n, ArgRef):
                    names.add(n.array)
        return names

    def loop_depth(self, body: list) -> int:
        return max([1 + self.loop_depth(s.body) for s in body if isinstance(s, Loop)] or [0])


# ------------------------------------------------------------------ templates and targets
def environment(folder: Path) -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(folder)),
                              keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True,
                              undefined=jinja2.StrictUndefined)


def header_lines(module: ir.Module, target: str) -> list:
    """What generated this file, from which configuration, and how to build it."""
    if module.folded:
        mode, values = "parameters folded to constants", "Configuration: "
    else:
        mode, values = "parameters read at run time from a record", "Parameter defaults: "
    return [f"Generated by eom6dof (python build.py generate --target {target}); do not edit.",
            f"EOM 6DOF Simple Variable Mass ECEF Quaternion, {mode}.",
            values + json.dumps(module.config, sort_keys=True),
            CAVEATS.get(target, CAVEATS["hdl"])]


def wrap_comment(lines: list, prefix: str, width: int = 100) -> list:
    import textwrap
    out = []
    for line in lines:
        out += textwrap.wrap(line, width - len(prefix), break_long_words=False,
                             break_on_hyphens=False) or [""]
    return [(prefix + l).rstrip() for l in out]
