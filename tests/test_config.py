"""Bad parameters are refused with a message naming the parameter, the value and the rule."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from generators.model import rules
from generators.model.config import ConfigError, complete
from generators.pipeline import build_module
from generators import ir
from tests.scenarios import ASYMMETRIC_EMPTY, ASYMMETRIC_FULL

BAD = [
    ({"empty_mass": 2.0}, "empty_mass = 2.0 must be < full_mass"),
    ({"empty_mass": 3.0, "full_mass": 2.0}, "empty_mass = 3.0 must be < full_mass"),
    ({"empty_mass": 0.0}, "empty_mass = 0.0 must be > 0"),
    ({"initial_mass": -1.0}, "initial_mass = -1.0 must be > 0"),
    ({"empty_inertia": [[1, 2, 3], [2, 4, 6], [0, 0, 1]]}, "empty_inertia = [[1.0, 2.0, 3.0]"),
    ({"full_inertia": [[0, 0, 0], [0, 1, 0], [0, 0, 1]]}, "full_inertia"),
    ({"flattening": 1.0}, "flattening = 1.0 must satisfy 0 <= f < 1"),
    ({"flattening": -0.1}, "flattening = -0.1"),
    ({"substeps": 0}, "substeps = 0 must be a whole number from 1 to 1000000"),
    ({"substeps": 2.5}, "substeps = 2.5 must be a whole number"),
    ({"substeps": 10**9}, "substeps = 1000000000"),
    ({"equatorial_radius": 0.0}, "equatorial_radius = 0.0 must be > 0"),
    ({"initial_velocity": [1.0, math.nan, 0.0]}, "initial_velocity[2] = nan must be finite"),
    ({"planet_rotation_rate": math.inf}, "planet_rotation_rate = inf must be finite"),
    ({"initial_location": [1.0, 2.0]}, "initial_location = [1.0, 2.0]: must be 3 numbers"),
    ({"empty_inertia": [1.0, 2.0]}, "empty_inertia"),
    ({"units": "English (Velocity in kts)"}, "knots"),
    ({"mass": 1.0}, "'mass' is not a parameter"),
    ({"initial_mass": "heavy"}, "initial_mass = 'heavy': must be a number"),
]


@pytest.mark.parametrize("values,message", BAD, ids=[m[:30] for _, m in BAD])
def test_bad_parameters_are_refused(values, message):
    with pytest.raises(ConfigError) as e:
        complete(values)
    assert message in str(e.value)
    assert "\n" not in str(e.value)


def test_accepted_with_warnings():
    config, warnings = complete({"initial_mass": 5.0})
    assert config["initial_mass"] == 5.0
    assert any("clamped" in w for w in warnings)
    _, warnings = complete({"units": "English (Velocity in ft/s)"})
    assert any("metric WGS84" in w for w in warnings)


@pytest.mark.parametrize("values,_", BAD[:14])
def test_generated_check_agrees(values, _):
    """The IR check kernel (what the FMU runs) finds the same first broken rule."""
    from generators.model.variables import PARAMETER_SCALARS, default_config, flatten_config
    config = default_config()
    config.update(values)
    flat = flatten_config(config)
    module = build_module(default_config(), folded=False)
    check = next(k for k in module.kernels if k.name == "check_parameters")
    status = ir.Evaluator(module.functions).kernel(check, p=[float(flat[n]) for n in PARAMETER_SCALARS])
    broken = rules.broken_rules(flat)
    assert status["status"][0] == rules.RULES.index(broken[0]) + 1


def test_cli_bad_config_exit_code_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"flattening": 1.5}))
    r = subprocess.run([sys.executable, "build.py", "generate", "--target", "c", "--config",
                        str(bad), "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip() == "error: flattening = 1.5 must satisfy 0 <= f < 1"
    r = subprocess.run([sys.executable, "build.py", "generate", "--target", "cobol"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "valid targets: python, c" in r.stderr
    (tmp_path / "broken.json").write_text("{")
    r = subprocess.run([sys.executable, "build.py", "generate", "--target", "c", "--config",
                        str(tmp_path / "broken.json")], capture_output=True, text=True)
    assert r.returncode == 2 and "not valid JSON" in r.stderr


def test_generation_is_deterministic(tmp_path):
    from generators.generate import generate
    config, _ = complete({"initial_mass": 1.3})
    for target in ("python", "c"):
        a = generate(target, build_module(config), tmp_path / "a" / target)
        b = generate(target, build_module(config), tmp_path / "b" / target)
        for f in a.iterdir():
            assert f.read_bytes() == (b / f.name).read_bytes()


@pytest.mark.parametrize("target,needle", [
    ("c", "switches FMA contraction off"), ("cpp", "switches FMA contraction off"),
    ("rust", "never contracts to FMA"), ("java", "strict IEEE 754"),
    ("matlab", "IEEE doubles"), ("python", "IEEE doubles"), ("st", "no fused multiply-add")])
def test_headers_say_what_generated_them_and_the_arithmetic_caveat(target, needle, tmp_path):
    from generators.generate import generate
    config, _ = complete({"initial_mass": 1.25})
    folder = generate(target, build_module(config), tmp_path)
    text = "\n".join(p.read_text() for p in sorted(folder.rglob("*")) if p.is_file())
    assert "python build.py generate --target " + target in text
    import re
    assert re.search(r'"initial_mass":\W*1\.25', text)  # the configuration, however wrapped
    assert needle in " ".join(text.split())


# --- hostile configurations (issue 15) -------------------------------------------------------

QUOTED = [
    ({"full_mass": -1.0}, "empty_mass = 0.5 must be < full_mass = -1.0"),
    ({"empty_mass": 3.0, "full_mass": 2.0}, "empty_mass = 3.0 must be < full_mass = 2.0"),
    ({"initial_location": [1.0, 2.0, "1000"]}, "initial_location[3] = '1000': must be a number"),
    ({"empty_inertia": [[1, 0, 0], [0, None, 0], [0, 0, 1]]},
     "empty_inertia[2,2] = None: must be a number"),
    ({"initial_mass": 10**400}, "initial_mass = 10000000000000000000... (401 digits): must be "
                                "a finite number"),
    ({"substeps": -10**400}, "substeps = -1000000000000000000... (402 digits): must be a "
                             "finite number"),
    ({"initial_velocity": [0, 10**5000, 0]}, "initial_velocity[2] = an integer of about 5000 "
                                             "digits: must be a finite number"),
    ({"initial_mass": "x" * 2**20}, "initial_mass = 'xxxx"),
    ({"units": "y" * 2**20}, "(1048576 characters): must be one of"),
]


@pytest.mark.parametrize("values,message", QUOTED, ids=[m[:30] for _, m in QUOTED])
def test_messages_quote_every_value_involved_shortened(values, message):
    with pytest.raises(ConfigError) as e:
        complete(values)
    assert message in str(e.value)
    assert "\n" not in str(e.value) and len(str(e.value)) < 300


def test_a_typed_config_with_a_huge_integer_is_a_config_error():
    from pyfmi_wrap import Config
    with pytest.raises(ConfigError, match=r"initial_mass = 1000.*\(401 digits\): must be a "
                                          "finite number"):
        Config(initial_mass=10**400)


def bad_file(tmp_path, content) -> str:
    path = tmp_path / "bad.json"
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    return str(path)


FILES = [
    ('{"initial_mass": 1' + "0" * 4999 + "}", "initial_mass = 10000000000000000000... (5000 "
                                              "digits): must be a finite number"),
    ('{"substeps": ' + "9" * 400 + "}", "substeps = 9999999999"),
    ('{"initial_mass": ' + "[" * 100_000 + "]" * 100_000 + "}", "is nested too deeply"),
    (b'{"units": "Metric \xff"}', "is not UTF-8 text"),
]


@pytest.mark.parametrize("content,message", FILES, ids=["5000 digits", "400 digits", "nested",
                                                         "latin-1"])
def test_hostile_config_files_are_refused_naming_the_file_or_parameter(tmp_path, content,
                                                                       message):
    from generators.model.config import load
    path = bad_file(tmp_path, content)
    with pytest.raises(ConfigError) as e:
        load(path)
    assert message in str(e.value) and "\n" not in str(e.value)
    if "too deeply" in message or "UTF-8" in message:
        assert path in str(e.value)


def test_hostile_config_files_exit_2_with_one_line(tmp_path):
    for content, message in FILES:
        path = bad_file(tmp_path, content)
        r = subprocess.run([sys.executable, "-m", "pyfmi_wrap", "simulate", "--config", path,
                            "--stop-time", "1", "--step", "0.1", "--out",
                            str(tmp_path / "r.csv")], capture_output=True, text=True)
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr[-300:]
        assert message in r.stderr and "Traceback" not in r.stderr


# --- inertia along the tank (issue 15) -------------------------------------------------------

def diag(*d):
    return [[d[i] if i == j else 0.0 for j in range(3)] for i in range(3)]


def off_diagonal(u, b):
    """[[u, b], [b, -u]] ⊕ 1: det = -u² - b²; between u and -u, at u = 0, cond₁ = 1/b."""
    return [[u, b, 0.0], [b, -u, 0.0], [0.0, 0.0, 1.0]]


ROUNDING_SINGULAR = [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9]]
INERTIA_REFUSED = [
    ({"empty_inertia": ROUNDING_SINGULAR}, "empty_inertia = [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], "
     "[0.7, 0.8, 0.9]] must be well conditioned (1-norm condition number <= 1e12)"),
    ({"full_inertia": ROUNDING_SINGULAR}, "full_inertia = [[0.1, 0.2, 0.3]"),
    ({"empty_inertia": diag(1.0, 1.0, 0.99e-12)}, "condition number <= 1e12"),
    # det I(λ) > 0 at both ends, < 0 for λ in (0.29, 0.67): only the tank's middle is singular
    ({"full_inertia": diag(-2.5, -0.5, 1.0)}, "full_inertia = [[-2.5, 0.0, 0.0], [0.0, -0.5, "
     "0.0], [0.0, 0.0, 1.0]] must keep I(l) = I_e + l (I_f - I_e) invertible along the tank "
     "(l = k/64: determinant of one sign, condition number <= 1e12) from empty_inertia = "
     "[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]"),
    # singular exactly at λ = 1/2, where I(λ) = diag(0, 0, 1) (a zero adjugate)
    ({"full_inertia": diag(-1.0, -1.0, 1.0)}, "invertible along the tank"),
    ({"empty_inertia": diag(1.0, 1.0, 1.0), "full_inertia": diag(-1.0, -1.0, -1.0)},
     "invertible along the tank"),
    # det < 0 all along and the ends well conditioned, but cond = 1e13 at λ = 1/2
    ({"empty_inertia": off_diagonal(1.0, 1e-13), "full_inertia": off_diagonal(-1.0, 1e-13)},
     "invertible along the tank"),
]


def test_a_tank_well_conditioned_enough_all_along_is_accepted():
    complete({"empty_inertia": off_diagonal(1.0, 1e-11),
              "full_inertia": off_diagonal(-1.0, 1e-11)})


@pytest.mark.parametrize("values,message", INERTIA_REFUSED,
                         ids=[m[:40] for _, m in INERTIA_REFUSED])
def test_inertia_refused_along_the_tank(values, message):
    with pytest.raises(ConfigError) as e:
        complete(values)
    assert message in str(e.value)


@pytest.mark.parametrize("values", [
    {}, {"empty_inertia": diag(1.0, 1.0, 1.01e-12)},
    {"empty_inertia": diag(1.0, 2.0, 3.0), "full_inertia": diag(2.0, 4.0, 6.0)},  # flat plates
    {"empty_inertia": diag(1e-30, 2e-30, 2e-30), "full_inertia": diag(1e-30, 3e-30, 3e-30)},
    {"empty_inertia": diag(1e90, 1e90, 1e90), "full_inertia": diag(2e90, 2e90, 2e90)},
], ids=["defaults", "cond just below 1e12", "flat plate", "tiny", "huge"])
def test_inertia_accepted_silently(values):
    assert complete(values)[1] == []


def rotated_plate():
    """A flat plate (I3 = I1 + I2) turned 30 degrees about x: on the triangle limit by rounding."""
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    r = [[1, 0, 0], [0, c, -s], [0, s, c]]
    d = [1.0, 2.0, 3.0]
    return [[sum(r[i][k] * d[k] * r[j][k] for k in range(3)) for j in range(3)]
            for i in range(3)]


def test_a_rotated_flat_plate_is_not_warned():
    assert complete({"empty_inertia": rotated_plate()})[1] == []


WARNED = [
    ({"empty_inertia": ASYMMETRIC_EMPTY, "full_inertia": ASYMMETRIC_FULL},
     ["empty_inertia", "full_inertia"], "is not symmetric"),
    ({"empty_inertia": [[1.0, 5e-324, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]},
     ["empty_inertia"], "is not symmetric"),
    ({"empty_inertia": diag(-1.0, -1.0, -1.0), "full_inertia": diag(-2.0, -2.0, -2.0)},
     ["empty_inertia", "full_inertia"], "not positive definite"),
    ({"empty_inertia": diag(1.0, -1.0, 1.0), "full_inertia": diag(2.0, -2.0, 2.0)},
     ["empty_inertia", "full_inertia"], "not positive definite"),
    ({"empty_inertia": diag(1.0, 1.0, 3.0)}, ["empty_inertia"], "break the triangle inequality"),
    ({"full_inertia": diag(1.0, 2.0, 3.0 + 1e-9)}, ["full_inertia"], "break the triangle"),
]


@pytest.mark.parametrize("values,parameters,what", WARNED, ids=[w for *_, w in WARNED])
def test_odd_inertia_is_accepted_with_a_warning(values, parameters, what):
    config, warnings = complete(values)
    said = [w for w in warnings if what in w]
    assert len(said) == len(parameters), warnings
    for parameter, w in zip(parameters, said):
        assert w.startswith(parameter + " = [[") and w.endswith(
            "; accepted, as the Simulink block accepts it")


def test_the_check_kernel_agrees_on_inertia_along_the_tank():
    from generators.model.variables import PARAMETER_SCALARS, default_config, flatten_config
    module = build_module(default_config(), folded=False)
    check = next(k for k in module.kernels if k.name == "check_parameters")
    for values, _ in INERTIA_REFUSED + [({"empty_inertia": diag(1.0, 1.0, 1.01e-12)}, "")]:
        config = default_config()
        config.update(values)
        flat = flatten_config(config)
        status = ir.Evaluator(module.functions).kernel(
            check, p=[float(flat[n]) for n in PARAMETER_SCALARS])["status"][0]
        broken = rules.broken_rules(flat)
        assert status == (rules.RULES.index(broken[0]) + 1 if broken else 0)


def test_warnings_are_data_the_check_can_be_generated_from():
    """Every warning's predicate builds IR as well as it evaluates (for a generated C check)."""
    for w in rules.WARNINGS:
        assert isinstance(w.applies(ir.Param), ir.Expr), w.text
        assert w.text.count("{}") == len(w.quoted)


def test_a_completed_config_does_not_share_the_tables_defaults():
    from generators.model.variables import default_config
    config, _ = complete({})
    config["initial_location"][0] = 45.0
    config["empty_inertia"][0][0] = 9.0
    assert default_config()["initial_location"] == [0.0, 0.0, 0.0]
    assert default_config()["empty_inertia"][0][0] == 1.0
