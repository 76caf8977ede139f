"""Structured Text target: blark parses it, tests/st_interpreter.py runs it and its doubles equal
the C target's; the PLCopen XML carries the same POUs and bodies."""
from __future__ import annotations

import json
import math
import random
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from generators.model.variables import MODEL_IDENTIFIER, OUTPUTS
from generators.targets import st
from tests import st_interpreter as sti
from tests.scenarios import SOFTWARE_SCENARIOS
from tests.support import first_difference, run_target

ROOT = Path(__file__).resolve().parent.parent
SUBSTEPS = 2   # the interpreter is slow: every scenario runs with 2 RK4 substeps, in C too
SAMPLES = 200
TC6 = "{http://www.plcopen.org/xml/tc6_0201}"
SECTIONS = {"VAR_INPUT": "inputVars", "VAR_OUTPUT": "outputVars", "VAR": "localVars",
            "VAR_TEMP": "tempVars"}


def _generate(config: dict, out: Path) -> Path:
    """The .st of `build.py generate --target st` for a config (the real command line)."""
    config_file = out / "config.json"
    config_file.write_text(json.dumps(config))
    subprocess.run([sys.executable, str(ROOT / "build.py"), "generate", "--target", "st",
                    "--config", str(config_file), "--out", str(out)], check=True, cwd=ROOT,
                   capture_output=True, text=True)
    return out / f"{MODEL_IDENTIFIER}.st"


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """Per scenario: the generated folder, the .st text and blark's tree (parsed once)."""
    out = {}
    for s in SOFTWARE_SCENARIOS:
        folder = tmp_path_factory.mktemp(f"st-{s.name}")
        text = _generate(dict(s.config, substeps=SUBSTEPS), folder).read_text()
        out[s.name] = (folder, text, sti.parse(text))
    return out


def run_block(program: sti.Program, rows) -> np.ndarray:
    """Call the block once per stimulus row: 55 outputs, then the 15 states after the call."""
    block = program.instance(MODEL_IDENTIFIER)
    out = []
    for r in rows:
        block(T_sample=r[0], F=r[1:4], M=r[4:7], m_dot=r[7])
        y = []
        for v in OUTPUTS:
            y += block[v.name] if v.shape else [block[v.name]]
        out.append(y + block["x"])
    return np.array(out)


@pytest.mark.parametrize("scenario", SOFTWARE_SCENARIOS, ids=lambda s: s.name)
def test_identical_to_c(scenario, generated, tmp_path):
    _, text, tree = generated[scenario.name]
    config = dict(scenario.config, substeps=SUBSTEPS)
    rows = scenario.rows(SAMPLES + 1)
    c = run_target("c", config, rows, tmp_path)
    got = run_block(sti.Program(text, tree), rows[:SAMPLES])
    # C writes the state before each update; the block's x after call k is C's state k + 1.
    want = np.hstack([c[:SAMPLES, :55], c[1:, 55:]])
    assert got.shape == want.shape
    assert np.array_equal(got, want), first_difference(got, want)


def test_reset_restarts_at_the_initial_state(generated):
    _, text, tree = generated[SOFTWARE_SCENARIOS[0].name]
    rows = SOFTWARE_SCENARIOS[0].rows(3)
    program = sti.Program(text, tree)
    first = run_block(program, rows[:1])
    block = program.instance(MODEL_IDENTIFIER)
    for r in rows:
        block(T_sample=r[0], F=r[1:4], M=r[4:7], m_dot=r[7])
    block(RESET=True, T_sample=rows[0][0], F=rows[0][1:4], M=rows[0][4:7], m_dot=rows[0][7])
    assert block["V_ECEF"] + block["x"] == list(first[0, :3]) + list(first[0, 55:])


def test_only_standard_functions(generated):
    """No ATAN2, FLOOR, SEL, MIN, MAX...: the interpreter knows SQRT, ABS and LREAL_TO_DINT
    only and rejects other calls, so running proves it; this says it in one place."""
    _, text, tree = generated[SOFTWARE_SCENARIOS[0].name]
    program = sti.Program(text, tree)
    assert {p.upper() for p in program.pous} == {
        MODEL_IDENTIFIER.upper(), "EOM_MIN", "EOM_MAX", "EOM_SIN", "EOM_COS", "EOM_ATAN2", "EOM_ASIN"}


def _body(text: str, node) -> str:
    return text[node.body.meta.start_pos:node.body.meta.end_pos].strip()


def _dims(spec) -> list:
    return [(int(str(r.start)), int(str(r.stop))) for r in spec.subranges]


def test_plcopen_xml_carries_the_same_pous(generated):
    folder, text, tree = generated[SOFTWARE_SCENARIOS[0].name]
    root = ET.parse(folder / f"{MODEL_IDENTIFIER}.xml").getroot()
    assert root.tag == f"{TC6}project"
    # the named array types: TC6 dataTypes in the XML, TYPE ... END_TYPE in the .st
    types = [i.declaration for i in tree.items if isinstance(i, sti.tf.DataTypeDeclaration)]
    xml_types = root.findall(f"{TC6}types/{TC6}dataTypes/{TC6}dataType")
    assert [t.get("name") for t in xml_types] == [str(t.name) for t in types] \
        == ["EOM_VEC3", "EOM_MAT33"]
    for t, x in zip(types, xml_types):
        array = x.find(f"{TC6}baseType/{TC6}array")
        assert [(int(d.get("lower")), int(d.get("upper"))) for d in array.findall(
            f"{TC6}dimension")] == _dims(t.init.spec)
        assert array.find(f"{TC6}baseType/{TC6}LREAL") is not None
    pous = {p.get("name"): p for p in root.iter(f"{TC6}pou")}
    items = [i for i in tree.items if not isinstance(i, sti.tf.DataTypeDeclaration)]
    assert list(pous) == [str(item.name) for item in items]
    for item in items:
        pou = pous[str(item.name)]
        kind = "functionBlock" if isinstance(item, sti.tf.FunctionBlock) else "function"
        assert pou.get("pouType") == kind
        body = pou.find(f"{TC6}body/{TC6}ST/{{http://www.w3.org/1999/xhtml}}p")
        assert body.text.strip() == _body(text, item)
        interface = pou.find(f"{TC6}interface")
        for block in item.declarations:
            section = str(block).split()[0]
            names = [str(v.variable.name) for d in block.items for v in d.variables]
            xml_vars = list(interface.find(f"{TC6}{SECTIONS[section]}"))
            assert [v.get("name") for v in xml_vars] == names, (item.name, section)
            # a variable of a named type refers to it (<derived name=...>) in the XML
            declared = [d.init.spec.type for d in block.items for v in d.variables]
            for v, t in zip(xml_vars, declared):
                derived = v.find(f"{TC6}type/{TC6}derived")
                named = str(t).upper() if str(t).upper().startswith("EOM_") else None
                assert (derived.get("name") if derived is not None else None) == named


def test_ports_have_named_types_and_x_next_is_a_var(generated):
    _, _, tree = generated[SOFTWARE_SCENARIOS[0].name]
    block = tree.items[-1]
    sections = {str(b).split()[0]: b for b in block.declarations}
    for section in ("VAR_INPUT", "VAR_OUTPUT"):
        for d in sections[section].items:
            assert isinstance(d, sti.tf.VariableOneInitDeclaration), (section, d)
    assert [str(d.init.spec.type) for d in sections["VAR_INPUT"].items
            if str(d.init.spec.type).startswith("EOM_")] == ["EOM_VEC3", "EOM_VEC3"]
    assert "x_next" in str(sections["VAR"])
    assert "ARRAY" not in str(sections["VAR_TEMP"])


def test_literals_follow_iec_real_literal_syntax():
    p = st.STPrinter.__new__(st.STPrinter)
    assert [p.literal(v) for v in (1e-05, 1e16, 2.5, -3.0, 6.02e23, 0.0, -0.0)] == [
        "1.0E-05", "1.0E+16", "2.5", "-3.0", "6.02E+23", "0.0", "-0.0"]


def _factors_value(text: str) -> float:
    """A printed literal or literal product evaluated as the PLC does: every factor read as a
    double (and in the single-precision range), multiplied left to right in binary64."""
    factors = text.split(" * ")
    for f in factors:
        x = abs(sti.Fraction(f))
        assert x == 0 or sti.SINGLE_RANGE[0] <= x <= sti.SINGLE_RANGE[1], (text, f)
    value = float(factors[0])
    for f in factors[1:]:
        value *= float(f)
    return value


def _random_doubles(n: int, seed: int = 21) -> list:
    """Doubles with uniformly random exponent fields (subnormals and zeros included),
    mantissas and signs: the whole binary64 range, not clustered around 1."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        bits = (rng.getrandbits(1) << 63) | (rng.randrange(2047) << 52) | rng.getrandbits(52)
        out.append(struct.unpack("<d", struct.pack("<Q", bits))[0])
    return out


EDGE_DOUBLES = [2.0 ** 512, 2.0 ** -512, 1.3407807929942597e154, 7.458340731200207e-155,
                1e300, -1e300, 1e-300, 5e-324, -5e-324, 2.0 ** -1074 * 3, 2.2250738585072014e-308,
                2.225073858507201e-308, 1.7976931348623157e308, -1.7976931348623157e308,
                float.fromhex("0x1.fffffep+127"), float.fromhex("0x1.fffffe00000001p+127"),
                2.0 ** 128, 2.0 ** -126, float.fromhex("0x1.0000000000001p-126"), 2.0 ** -127,
                1.1754943508222875e-38, 3.4028234663852886e38, 3.4e38, 3.5e38, 1.17e-38]


def _bare_printer():
    """An STPrinter for expressions alone (no module)."""
    p = st.STPrinter.__new__(st.STPrinter)
    p.scope, p._arrays = st.Scope(()), {}
    return p


def test_literal_products_are_exact_over_the_whole_range():
    """Every double prints as in-range literals whose left-to-right product is that double
    (sign of zero included); in-range doubles stay one literal."""
    p = _bare_printer()
    singles = 0
    for v in EDGE_DOUBLES + _random_doubles(20000):
        text = p.literal(v)
        got = _factors_value(text)
        assert got == v and math.copysign(1.0, got) == math.copysign(1.0, v), (v, text)
        single = " * " not in text
        singles += single
        if v == 0 or 2.0 ** -125 <= abs(v) <= 2.0 ** 127:
            assert single, (v, text)
        if 0 < abs(v) < 2.0 ** -126 or abs(v) > st.FLT_MAX:
            assert not single, (v, text)
        assert len(text.split(" * ")) <= 9
    assert 0 < singles < 20000
    assert p.literal(2.0 ** 512) == " * ".join(["4096.0"] + ["4.253529586511731E+37"] * 4)


def test_literal_products_run_exact_in_the_interpreter():
    """The same through blark and the interpreter: each value as a parenthesised operand."""
    p = _bare_printer()
    values = EDGE_DOUBLES + _random_doubles(15, seed=5)
    branches = "".join(f"{'IF' if k == 0 else 'ELSIF'} a = {k + 1}.0 THEN F1 := 1.0 * "
                       f"({p.literal(v)});\n" for k, v in enumerate(values))
    f = sti.Program(FUNCTION.format(branches + "END_IF;")).pous["f1"]
    for k, v in enumerate(values):
        assert f.call([float(k + 1)]) == v, (v, p.literal(v))


def test_literal_product_is_parenthesised_as_an_operand():
    from generators import ir
    p = _bare_printer()
    big = ir.Const(2.0 ** 512)
    assert p.expr(ir.BinOp("/", ir.Var("a"), big)) == f"a / ({p.literal(2.0 ** 512)})"
    assert p.expr(ir.Neg(big)).startswith("-(4096.0 * ")


def test_harness_is_refused_with_a_reason(tmp_path):
    from generators.targets import TargetError
    with pytest.raises(TargetError, match="st_interpreter"):
        st.TARGET.build(tmp_path)


# ---------------------------------------------------------------- the interpreter stays honest
FUNCTION = "FUNCTION F1 : LREAL\nVAR_INPUT\n    a : LREAL;\nEND_VAR\n{}\nEND_FUNCTION\n"


@pytest.mark.parametrize("body, message", [
    ("WHILE a < 1.0 DO a := a + 1.0; END_WHILE; F1 := a;", "WhileStatement"),
    ("F1 := ATAN2(a, a);", "ATAN2"),
    ("F1 := a + 1;", "no implicit conversion"),
    ("F1 := SEL(TRUE, a, a);", "SEL"),
    ("F1 := a MOD a;", "MOD"),
    ("F1 := LREAL#1.0;", "literal"),
    ("F1 := 1.3407807929942597E+154;", "single-precision range"),
    ("F1 := 7.458340731200207E-155;", "single-precision range"),
    ("F1 := 3.5E+38;", "single-precision range"),
    ("F1 := 1.17E-38;", "single-precision range"),
])
def test_interpreter_rejects_what_the_printer_never_emits(body, message):
    with pytest.raises(sti.STError, match=message):
        sti.Program(FUNCTION.format(body))


def test_interpreter_arithmetic_is_ieee():
    program = sti.Program(FUNCTION.format("F1 := a / 0.0;"))
    f = program.pous["f1"]
    assert f.call([1.0]) == float("inf") and f.call([-2.0]) == -float("inf")
    assert f.call([0.0]) != f.call([0.0])  # NaN
    loop = sti.Program(FUNCTION.format("F1 := 0.0;"
                                       "FOR k := 1 TO LREAL_TO_DINT(a) DO F1 := F1 + 0.1; END_FOR;")
                       .replace("END_VAR", "END_VAR\nVAR\n    k : DINT;\nEND_VAR", 1))
    assert loop.pous["f1"].call([3.0]) == 0.1 + 0.1 + 0.1
    with pytest.raises(sti.STError, match="whole numbers"):
        loop.pous["f1"].call([2.5])


# matiec's refusals the interpreter shares
BLOCK = """TYPE EOM_VEC3 : ARRAY[1..3] OF LREAL; END_TYPE

FUNCTION_BLOCK B1
VAR_INPUT
    {inputs}
END_VAR
VAR_OUTPUT
    y : LREAL;
END_VAR
VAR_TEMP
    {temps}
END_VAR
y := u[1] + u[3];
END_FUNCTION_BLOCK
"""


def test_interpreter_accepts_named_array_types():
    block = sti.Program(BLOCK.format(inputs="u : EOM_VEC3;", temps="t : LREAL;")).instance("B1")
    block(u=[1.0, 2.0, 3.0])
    assert block["y"] == 4.0


def test_interpreter_rejects_an_array_in_function_block_var_temp():
    for temps in ("t : ARRAY[0..2] OF LREAL;", "t : EOM_VEC3;"):
        with pytest.raises(sti.STError, match="VAR_TEMP"):
            sti.Program(BLOCK.format(inputs="u : EOM_VEC3;", temps=temps))


def test_interpreter_rejects_anonymous_array_types_on_block_ports():
    with pytest.raises(sti.STError, match="anonymous ARRAY type on input u"):
        sti.Program(BLOCK.format(inputs="u : ARRAY[1..3] OF LREAL;", temps="t : LREAL;"))
    with pytest.raises(sti.STError, match="anonymous ARRAY type on output z"):
        sti.Program(BLOCK.format(inputs="u : EOM_VEC3;", temps="t : LREAL;").replace(
            "y : LREAL;", "y : LREAL;\n    z : ARRAY[1..3] OF LREAL;"))


def test_interpreter_rejects_other_data_types():
    with pytest.raises(sti.STError, match="data type"):
        sti.Program("TYPE E : (A, B); END_TYPE\n" + FUNCTION.format("F1 := a;"))
    with pytest.raises(sti.STError, match="declared twice"):
        sti.Program("TYPE V : ARRAY[1..3] OF LREAL; END_TYPE\n"
                    "TYPE V : ARRAY[1..2] OF LREAL; END_TYPE\n" + FUNCTION.format("F1 := a;"))
