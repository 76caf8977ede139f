"""Rust target: one module eom6dof_block.rs (a struct Block over [f64; N] arrays, std only) and a
harness crate that links it as a library."""
from __future__ import annotations

import subprocess
from pathlib import Path

from generators import ir
from generators.ir import Select, Var
from generators.targets.printer import PREC
from generators.targets.scopes import DeclaringPrinter, render_folded
from generators.targets.target import Target

TEMPLATES = Path(__file__).parent / "templates"
RUSTFLAGS = ["--edition", "2021", "-O", "-D", "warnings"]
# std::f64::consts by value: clippy refuses (approx_constant) a literal spelling one of them
CONSTS = {float(v): n for n, v in [
    ("PI", "3.141592653589793"), ("TAU", "6.283185307179586"), ("FRAC_PI_2", "1.5707963267948966"),
    ("FRAC_PI_3", "1.0471975511965979"), ("FRAC_PI_4", "0.7853981633974483"),
    ("FRAC_PI_6", "0.5235987755982989"), ("FRAC_PI_8", "0.39269908169872414"),
    ("FRAC_1_PI", "0.3183098861837907"), ("FRAC_2_PI", "0.6366197723675814"),
    ("FRAC_2_SQRT_PI", "1.1283791670955126"), ("SQRT_2", "1.4142135623730951"),
    ("FRAC_1_SQRT_2", "0.7071067811865476"), ("E", "2.718281828459045"),
    ("LOG2_E", "1.4426950408889634"), ("LOG2_10", "3.321928094887362"),
    ("LOG10_E", "0.4342944819032518"), ("LOG10_2", "0.3010299956639812"),
    ("LN_2", "0.6931471805599453"), ("LN_10", "2.302585092994046")]}


class RustPrinter(DeclaringPrinter):
    natives = {"sqrt": "f64::sqrt", "abs": "f64::abs", "min": "eom_min", "max": "eom_max"}

    def declaration(self, name, mutable):
        return f"let {'mut ' if mutable else ''}{name}"

    def literal(self, v):
        name = CONSTS.get(abs(v))
        if name:
            return f"{'-' if v < 0 else ''}std::f64::consts::{name}"
        # Rust reads 1e-5 and 1e16 as f64 literals; drop repr's '+' and exponent zeros
        text = ir.literal(v)
        if "e" in text:
            mantissa, exponent = text.split("e")
            text = f"{mantissa}e{int(exponent)}"
        return text

    def arg(self, array, ref):
        if array is not None and array.scalar:
            return self.scalar_name(array)
        return f"{ref.array}[{ref.index}]"

    def scalar_name(self, array: ir.Array) -> str:
        return array.name.lower()  # Rust locals are snake case (the sample length T is t)

    def print_Select(self, e):
        # braces delimit the branches, so they need no parentheses; as an operand the whole
        # if-expression is parenthesised (it has the lowest precedence)
        return self.if_else(e), PREC["select"]

    def if_else(self, e: Select) -> str:
        text = f"if {self._expr(e.cond)[0]} {{ {self._expr(e.if_true)[0]} }} else "
        if isinstance(e.if_false, Select):
            return text + self.if_else(e.if_false)
        return text + f"{{ {self._expr(e.if_false)[0]} }}"

    def loop_open(self, count, depth):
        return f"for _ in 0..{count} {{"

    def print_Assign(self, s, level):
        e = s.expr
        if (id(s) not in self._declare and isinstance(s.target, Var) and isinstance(e, ir.BinOp)
                and isinstance(e.left, Var) and e.left.name == s.target.name):
            # a = a + x as a += x (clippy's assign_op_pattern; the same operation)
            return [f"{self.indent * level}{self.var(s.target.name)} {e.op}= "
                    f"{self.expr(e.right)};"]
        return super().print_Assign(s, level)

    def parameters(self, k: ir.Kernel) -> str:
        read = self.arrays_read(k)
        out = []
        for a in k.arrays:
            if a.output:
                continue
            name = self.scalar_name(a) if a.scalar else a.name
            name = name if a.name in read else "_" + name
            out.append(f"{name}: f64" if a.scalar else f"{name}: &[f64; {a.size}]")
        return ", ".join(out)


def render(module) -> dict:
    return render_folded(module, RustPrinter(module), TARGET, TEMPLATES,
                         ("eom6dof_block.rs", "harness.rs"))


def compile_commands(folder: Path) -> list:
    """rustc builds the module as a library crate, then the harness crate against it."""
    folder = Path(folder)
    lib = folder / "libeom6dof_block.rlib"
    return [["rustc", *RUSTFLAGS, "--crate-type", "rlib", "--crate-name", "eom6dof_block",
             "-o", str(lib), str(folder / "eom6dof_block.rs")],
            ["rustc", *RUSTFLAGS, "--extern", f"eom6dof_block={lib}", "-o",
             str(folder / "harness"), str(folder / "harness.rs")]]


def harness(folder: Path) -> list:
    for argv in compile_commands(folder):
        done = subprocess.run(argv, capture_output=True, text=True)
        if done.returncode:
            raise RuntimeError(f"{' '.join(argv)} failed:\n{done.stderr}")
    return [str(Path(folder) / "harness")]


TARGET = Target(
    "rust", "Rust (std only)", "software",
    "rustc never contracts to FMA or uses fast-math unless asked; nothing to set.",
    "eom6dof_block.rs (struct Block), harness.rs", render, harness)
