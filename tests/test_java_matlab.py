"""Java and MATLAB specifics: how selects, min/max and loops print (MATLAB has no conditional
expression, Java has definite assignment), checked by running the printed code against the IR's
own evaluator on signed zeros and branch edges; and the public API of each generated block."""
from __future__ import annotations

import math
import struct
import subprocess
from pathlib import Path

import pytest

from generators import ir
from generators.ir import Builder, Function, Var
from generators.targets import java, matlab
from tests.support import built_harness

POINTS = [-2.0, -1.0, -0.0, 0.0, 0.5, 1.5, 3.0, 1e-300, math.nan]
PAIRS = [(a, c) for a in POINTS for c in POINTS]


def probe() -> Function:
    """A scalar function using every construct that needs care: nested selects (else-if chains,
    a select inside arithmetic and inside a condition), min/max of expressions, and/or/not,
    a loop over a carried local and a local first assigned inside the loop."""
    b = Builder()
    a, c = Var("a"), Var("c")
    lo = b.let("lo", ir.fmin(a, c))
    hi = b.let("hi", ir.fmax(a * 2.0, c - 1.0))
    s = b.let("s", ir.select(ir.both(a > 0.0, ir.ne(c, 0.0)), lo / c,
                             ir.select(a < -1.0, hi, ir.select(ir.eq(a, c), 0.25, -lo))))
    acc = b.var("acc", 0.0)

    def step():
        inc = b.let("inc", ir.select(ir.either(acc > 1.0, ir.Logic("not", (c < a,))), a, 1.0))
        b.set(acc, acc + inc * 0.5)
    b.loop(ir.fmax(ir.select(a > c, 3.0, 2.0), 1.0), step)
    value = s + 0.5 * ir.select(ir.select(a <= c, lo, hi) > 0.0, acc, -acc) \
        + ir.sqrt(ir.fabs(a))
    # 1/zero shows which signed zero min/max picked (IR: a < b ? a : b, not MATLAB's min)
    result = ir.select(ir.eq(lo, 0.0), 1.0 / lo, ir.select(ir.eq(hi, 0.0), 1.0 / hi, value))
    f = Function("probe", "printer probe", ["a", "c"], b.body, result)
    f.locals = ir.locals_of(f.body)
    return f


def expected() -> list:
    f = probe()
    return [ir.Evaluator([f]).call("probe", [a, c]) for a, c in PAIRS]


def bits(v: float) -> bytes:
    """The double's bits, every NaN alike (no language promises a NaN's sign or payload)."""
    return b"nan" if math.isnan(v) else struct.pack("<d", v)


def module_of(f: Function) -> ir.Module:
    return ir.Module([f], [], [], True, {})


def test_matlab_prints_selects_as_exact_if_else(tmp_path: Path):
    f = probe()
    p = matlab.MatlabPrinter(module_of(f))
    name = p.function_name(f.name)
    body = p.function_body(f, "result")
    assert "?" not in body and " min(" not in body and " max(" not in body
    (tmp_path / f"{name}.m").write_text(f"function result = {name}(a, c)\n{body}\nend\n")
    calls = "".join(f"fprintf('%.17g\\n', {name}({matlab_literal(a)}, {matlab_literal(c)}));\n"
                    for a, c in PAIRS)
    (tmp_path / "run_probe.m").write_text(calls)
    run = subprocess.run(matlab.OCTAVE + ["--path", str(tmp_path), str(tmp_path / "run_probe.m")],
                         check=True, capture_output=True, text=True, timeout=120)
    got = [float(v) for v in run.stdout.split()]
    assert [bits(v) for v in got] == [bits(v) for v in expected()]


def test_java_prints_selects_and_declarations(tmp_path: Path):
    f = probe()
    p = java.JavaPrinter(module_of(f))
    calls = "".join(f"        System.out.println(Double.toString({p.function_name(f.name)}"
                    f"({java_literal(a)}, {java_literal(c)})));\n" for a, c in PAIRS)
    source = (
        "final class Probe {\n"
        "    private static double min(double a, double b) { return a < b ? a : b; }\n"
        "    private static double max(double a, double b) { return a > b ? a : b; }\n"
        f"    private static double {p.function_name(f.name)}(double a, double c) {{\n"
        f"{p.function_body(f)}\n        return {p.expr(f.result)};\n    }}\n"
        f"    public static void main(String[] args) {{\n{calls}    }}\n}}\n")
    (tmp_path / "Probe.java").write_text(source)
    subprocess.run(java.JAVAC + ["-d", str(tmp_path), str(tmp_path / "Probe.java")], check=True,
                   capture_output=True, text=True)
    run = subprocess.run(["java", "-cp", str(tmp_path), "Probe"], check=True,
                         capture_output=True, text=True, timeout=120)
    got = [float(v) for v in run.stdout.split()]
    assert [bits(v) for v in got] == [bits(v) for v in expected()]


def matlab_literal(v: float) -> str:
    return "NaN" if math.isnan(v) else ir.literal(v)


def java_literal(v: float) -> str:
    return "Double.NaN" if math.isnan(v) else ir.literal(v)


def test_java_block_api(tmp_path: Path):
    argv = built_harness("java", {})
    classes = argv[argv.index("-cp") + 1]
    (tmp_path / "Api.java").write_text(
        "final class Api {\n"
        "    public static void main(String[] args) {\n"
        "        eom6dof.Block block = new eom6dof.Block();\n"
        "        double[] x = block.state();\n"
        "        x[14] = -1.0;\n"
        "        System.out.println(block.state()[14] != -1.0);\n"
        "        System.out.println(block.outputs(new double[7]).length);\n"
        "        System.out.println(block.derivatives(new double[7]).length);\n"
        "        try {\n"
        "            block.update(new double[6], 0.01);\n"
        "        } catch (IllegalArgumentException e) {\n"
        "            System.out.println(e.getMessage());\n"
        "        }\n"
        "    }\n"
        "}\n")
    subprocess.run(java.JAVAC + ["-cp", classes, "-d", str(tmp_path), str(tmp_path / "Api.java")],
                   check=True, capture_output=True, text=True)
    run = subprocess.run(["java", "-cp", f"{classes}:{tmp_path}", "Api"], check=True,
                         capture_output=True, text=True, timeout=120)
    assert run.stdout.splitlines() == [
        "true", "55", "15", "u must hold the 7 inputs F1 F2 F3 M1 M2 M3 m_dot, got 6 values"]


def test_matlab_block_api():
    folder = Path(built_harness("matlab", {})[-1]).parent
    code = ("block = eom6dof_init(); y = eom6dof_outputs(block, zeros(1, 7)); "
            "xdot = eom6dof_derivatives(block, zeros(7, 1)); "
            "printf('%d %d %d\\n', size(block.x, 1), numel(y), numel(xdot)); "
            "try, eom6dof_update(block, [1 2 3], 0.01); catch err, disp(err.identifier); end")
    run = subprocess.run(matlab.OCTAVE + ["--path", str(folder), "--eval", code], check=True,
                         capture_output=True, text=True, timeout=120)
    assert run.stdout.splitlines() == ["15 55 15", "eom6dof:inputs"]


@pytest.mark.parametrize("target", [java, matlab])
def test_runtime_parameters_are_refused(target):
    from generators.model import config
    from generators.pipeline import build_module
    with pytest.raises(ValueError, match="folded parameters only"):
        target.render(build_module(config.complete({})[0], folded=False))


def test_java_methods_fit_the_jit(tmp_path):
    """HotSpot does not compile a method over 8000 bytes of bytecode (DontCompileHugeMethods):
    the RK4 stages run as a loop so that update stays well under it."""
    import re
    import subprocess
    from generators.generate import generate
    from generators.pipeline import build_module
    folder = generate("java", build_module({}), tmp_path / "src")
    subprocess.run(["javac", "-d", str(tmp_path / "classes"), *map(str, (folder / "eom6dof").glob("*.java"))],
                   check=True)
    listing = subprocess.run(["javap", "-c", "-p", "-cp", str(tmp_path / "classes"), "eom6dof.Block"],
                             check=True, capture_output=True, text=True).stdout
    sizes, method = {}, None
    for line in listing.splitlines():
        if re.match(r"^  \S.*\(.*\);$", line):
            method = line.strip()
        m = re.match(r"^\s+(\d+): ", line)
        if m and method:
            sizes[method] = int(m.group(1))
    assert sizes and max(sizes.values()) < 8000, sorted(sizes.items(), key=lambda kv: -kv[1])[:3]
