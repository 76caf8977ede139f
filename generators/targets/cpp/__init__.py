"""C++ target: eom6dof_block.hpp / .cpp (C++17, class eom6dof::Block over std::array) and a
harness."""
from __future__ import annotations

import subprocess
from pathlib import Path

from generators import ir
from generators.targets.c import CAVEAT
from generators.targets.scopes import DeclaringPrinter, render_folded
from generators.targets.target import Target

TEMPLATES = Path(__file__).parent / "templates"
CXXFLAGS = ["-std=c++17", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra",
            "-Wpedantic", "-Werror"]


class CppPrinter(DeclaringPrinter):
    natives = {"sqrt": "std::sqrt", "abs": "std::fabs", "min": "eom_min", "max": "eom_max"}

    def declaration(self, name, mutable):
        return f"{'' if mutable else 'const '}double {name}"

    def loop_open(self, count, depth):
        i = f"i{depth}"
        return f"for (long {i} = 0; {i} < {count}; ++{i}) {{"

    def signature(self, k: ir.Kernel, scope: str = "") -> str:
        read = self.arrays_read(k)
        args = []
        for a in k.arrays:
            if a.output:
                continue
            name = a.name if a.name in read else f"/*{a.name}*/"
            args.append(f"double {name}" if a.scalar
                        else f"const std::array<double, {a.size}>& {name}")
        out = self.result(k)
        return f"std::array<double, {out.size}> {scope}{k.name}({', '.join(args)})"


def render(module) -> dict:
    return render_folded(module, CppPrinter(module), TARGET, TEMPLATES,
                         ("eom6dof_block.hpp", "eom6dof_block.cpp", "harness.cpp"))


def compile_command(folder: Path) -> list:
    folder = Path(folder)
    return ["g++", *CXXFLAGS, "-o", str(folder / "harness"), str(folder / "harness.cpp"),
            str(folder / "eom6dof_block.cpp")]


def harness(folder: Path) -> list:
    argv = compile_command(folder)
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"{' '.join(argv)} failed:\n{done.stderr}")
    return [str(Path(folder) / "harness")]


TARGET = Target("cpp", "C++17", "software", CAVEAT,
                "eom6dof_block.hpp, eom6dof_block.cpp (class eom6dof::Block), harness.cpp",
                render, harness)
