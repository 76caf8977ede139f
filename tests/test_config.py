"""Bad parameters are refused with a message naming the parameter, the value and the rule."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from generators.model import rules
from generators.model.config import ConfigError, complete
from generators.model.kernels import build_module
from generators import ir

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
        a = generate(target, config, tmp_path / "a" / target)
        b = generate(target, config, tmp_path / "b" / target)
        for f in a.iterdir():
            assert f.read_bytes() == (b / f.name).read_bytes()


def test_generate_all_writes_the_seven_software_targets(tmp_path):
    r = subprocess.run([sys.executable, "build.py", "generate", "--target", "all", "--out",
                        str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["python", "c", "cpp", "rust", "java", "matlab", "st"])


@pytest.mark.parametrize("target,needle", [
    ("c", "switches FMA contraction off"), ("cpp", "switches FMA contraction off"),
    ("rust", "never contracts to FMA"), ("java", "strict IEEE 754"),
    ("matlab", "IEEE doubles"), ("python", "IEEE doubles"), ("st", "no fused multiply-add")])
def test_headers_say_what_generated_them_and_the_arithmetic_caveat(target, needle, tmp_path):
    from generators.generate import generate
    config, _ = complete({"initial_mass": 1.25})
    folder = generate(target, config, tmp_path)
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
