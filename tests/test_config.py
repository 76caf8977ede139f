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
