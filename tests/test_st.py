"""Structured Text target: blark parses it, tests/st_interpreter.py runs it and its doubles equal
the C target's; the PLCopen XML carries the same POUs and bodies."""
from __future__ import annotations

import json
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


def test_plcopen_xml_carries_the_same_pous(generated):
    folder, text, tree = generated[SOFTWARE_SCENARIOS[0].name]
    root = ET.parse(folder / f"{MODEL_IDENTIFIER}.xml").getroot()
    assert root.tag == f"{TC6}project"
    pous = {p.get("name"): p for p in root.iter(f"{TC6}pou")}
    assert list(pous) == [str(item.name) for item in tree.items]
    for item in tree.items:
        pou = pous[str(item.name)]
        kind = "functionBlock" if isinstance(item, sti.tf.FunctionBlock) else "function"
        assert pou.get("pouType") == kind
        body = pou.find(f"{TC6}body/{TC6}ST/{{http://www.w3.org/1999/xhtml}}p")
        assert body.text.strip() == _body(text, item)
        interface = pou.find(f"{TC6}interface")
        for block in item.declarations:
            section = str(block).split()[0]
            names = [str(v.variable.name) for d in block.items for v in d.variables]
            xml_names = [v.get("name") for v in interface.find(f"{TC6}{SECTIONS[section]}")]
            assert xml_names == names, (item.name, section)


def test_literals_follow_iec_real_literal_syntax():
    p = st.STPrinter.__new__(st.STPrinter)
    assert [p.literal(v) for v in (1e-05, 1e16, 2.5, -3.0, 6.02e23, 1.5e-300)] == [
        "1.0E-05", "1.0E+16", "2.5", "-3.0", "6.02E+23", "1.5E-300"]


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
