"""C++ and Rust targets beyond bit-equality with C (tests/test_equivalence.py): literals read
back as the same doubles, generation is deterministic, the Rust module is clippy-clean."""
from __future__ import annotations

import math
import shutil
import struct
import subprocess

import pytest

from generators.pipeline import build_module
from generators.model.variables import default_config
from generators.targets import cpp, rust

# signed zeros, exponent forms, subnormals, extremes, std::f64::consts values and their negatives
TRICKY = [-0.0, 0.0, 1e-05, 1e16, 1e22, 1e23, 1.2345678901234568e+17, 5e-324,
          2.2250738585072014e-308, 1.7976931348623157e308, 0.1, -2.5, math.pi, -math.pi,
          math.tau, math.pi / 2, 0.7071067811865476, 6755399441055744.0, -6.077100506303966e-11]


def bits(v: float) -> str:
    return struct.pack(">d", v).hex()


def run(argv, **kw):
    done = subprocess.run(argv, capture_output=True, text=True, **kw)
    assert done.returncode == 0, f"{' '.join(map(str, argv))}:\n{done.stderr}"
    return done.stdout


def test_rust_literals_read_back(tmp_path):
    p = rust.RustPrinter(None)
    src = tmp_path / "lits.rs"
    src.write_text("fn main() {\n    for v in [" + ", ".join(p.literal(v) for v in TRICKY)
                   + "] {\n        println!(\"{:016x}\", f64::to_bits(v));\n    }\n}\n")
    run(["rustc", "--edition", "2021", "-o", str(tmp_path / "lits"), str(src)])
    assert run([str(tmp_path / "lits")]).split() == [bits(v) for v in TRICKY]


def test_cpp_literals_read_back(tmp_path):
    p = cpp.CppPrinter(None)
    src = tmp_path / "lits.cpp"
    src.write_text("#include <cstdint>\n#include <cstdio>\n#include <cstring>\nint main()\n{\n"
                   "    const double values[] = {" + ", ".join(p.literal(v) for v in TRICKY)
                   + "};\n    for (const double v : values) {\n        std::uint64_t b;\n"
                   "        std::memcpy(&b, &v, sizeof b);\n"
                   "        std::printf(\"%016llx\\n\", static_cast<unsigned long long>(b));\n"
                   "    }\n}\n")
    run(["g++", *cpp.CXXFLAGS, "-o", str(tmp_path / "lits"), str(src)])
    assert run([str(tmp_path / "lits")]).split() == [bits(v) for v in TRICKY]


@pytest.mark.parametrize("target", [cpp, rust], ids=["cpp", "rust"])
def test_generation_is_deterministic(target):
    config = dict(default_config(), substeps=7)
    assert target.render(build_module(config)) == target.render(build_module(config))


def test_rust_is_clippy_clean(tmp_path):
    clippy = shutil.which("clippy-driver")
    if clippy is None:
        pytest.skip("clippy-driver is not installed")
    for name, text in rust.render(build_module(default_config())).items():
        (tmp_path / name).write_text(text)
    library, harness = rust.compile_commands(tmp_path)
    run(library)  # the harness check needs the compiled library
    for argv in (library, harness):
        run([clippy] + argv[1:])  # default lints, -D warnings


def test_local_used_outside_its_first_block_is_refused():
    from generators.ir import Assign, Const, Loop, Var
    from generators.targets.scopes import placements
    inner = Var("inner")
    body = [Loop(Const(3.0), [Assign(inner, Const(1.0))]), Assign(Var("after"), inner + 1.0)]
    printer = rust.RustPrinter(build_module(default_config()))
    with pytest.raises(ValueError, match="'inner' is used before or outside the block"):
        printer.body(body, [], where="test")
    carried = Var("carried")
    places = placements([Assign(carried, Const(0.0)),
                         Loop(Const(3.0), [Assign(carried, carried + 1.0)])])
    assert places["carried"].mutable and places["carried"].inline
