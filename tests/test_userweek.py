"""Issue 17, a user's first week: fmpy's words in simulate, did-you-mean, Block.time on a grid."""
from __future__ import annotations

import numpy as np
import pytest

from generators.model.config import ConfigError, complete
from generators.model.variables import OUTPUT_SCALARS
from pyfmi_wrap.block import Block
from pyfmi_wrap.simulate import simulate

CONFIG = {"initial_location": [10.0, 20.0, 500.0], "substeps": 3}


@pytest.mark.parametrize("backend", ["core", "fmu"])
def test_block_time_is_start_plus_k_h(backend):
    with Block(CONFIG, backend=backend, start_time=2.0) as body:
        for _ in range(10):
            body.step(h=0.1)
        assert body.time == 2.0 + 10 * 0.1  # not 2.9999999999999996
        for _ in range(7):
            body.step(h=0.3)                 # a new step size counts from the time reached
        assert body.time == (2.0 + 10 * 0.1) + 7 * 0.3
        t = body.time
        body.advance(0.1, t=t)               # an explicit t sets it
        assert body.time == t + 0.1
        saved = body.get_state()
        body.step(h=0.1)
        body.set_state(saved)
        assert body.time == t + 0.1
        body.reset()
        assert body.time == 2.0
    with Block(CONFIG, backend=backend) as body:
        for _ in range(10):
            body.step(h=0.1)
        assert body.time == 1.0


def test_a_misspelt_parameter_suggests_the_nearest_name(tmp_path):
    from pyfmi_wrap import Config
    with pytest.raises(ConfigError, match=r"'inital_mass' is not a parameter \(did you mean "
                                          r"initial_mass\?\)"):
        Config(inital_mass=1)
    with pytest.raises(ConfigError, match=r"did you mean initial_mass\?"):
        complete({"inital_mass": 1})
    with pytest.raises(ConfigError, match=r"did you mean substeps\?"):
        Config().replace(substep=3)
    (tmp_path / "c.json").write_text('{"initial_locaton": [1, 2, 3]}')
    with pytest.raises(ConfigError, match=r"did you mean initial_location\?"):
        Config.from_json(tmp_path / "c.json")
    with pytest.raises(ConfigError) as e:
        complete({"wing_span": 1})
    assert "did you mean" not in str(e.value)  # nothing near: no guess


def gravity_ish(t, y):
    return {"F": [0.0, 0.0, 9.0], "m_dot": -0.01}


def test_simulate_takes_fmpys_start_values():
    r = simulate(CONFIG, 0.1, 0.05, backend="core",
                 start_values={"initial_location[3]": 1000.0, "empty_inertia[1,2]": 0.01,
                               "initial_mass": 1.5})
    assert r["LLA[3]"][0] == pytest.approx(1000.0) and r["LLA[1]"][0] == pytest.approx(10.0)
    want = simulate(dict(CONFIG, initial_location=[10.0, 20.0, 1000.0], initial_mass=1.5,
                         empty_inertia=[[1.0, 0.01, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
                    0.1, 0.05, backend="core")
    assert r.tobytes() == want.tobytes()
    with pytest.raises(ConfigError, match=r"'initial_locaton\[3\]' is not a parameter \(did "
                                          r"you mean initial_location\[3\]\?\)"):
        simulate(CONFIG, 0.1, 0.05, backend="core", start_values={"initial_locaton[3]": 1.0})
    with pytest.raises(ConfigError, match=r"'LLA\[3\]' is an input or output"):
        simulate(CONFIG, 0.1, 0.05, backend="core", start_values={"LLA[3]": 1.0})
    with pytest.raises(ConfigError, match=r"initial_location\[3\] = 'x': must be a number"):
        simulate(CONFIG, 0.1, 0.05, backend="core", start_values={"initial_location[3]": "x"})


def test_simulate_takes_fmpys_input_output_and_output_interval():
    a = simulate(CONFIG, 0.2, 0.05, backend="core", input=gravity_ish,
                 output=["LLA[3]", "V_ECEF[1]"])
    b = simulate(CONFIG, 0.2, output_interval=0.05, inputs=gravity_ish, backend="core")
    assert a.dtype.names == ("time", "LLA[3]", "V_ECEF[1]")
    assert np.array_equal(a["time"], b["time"]) and a["time"][-1] == pytest.approx(0.2)
    assert np.array_equal(a["LLA[3]"], b["LLA[3]"])
    assert simulate(CONFIG, 0.1, 0.05, backend="core", output="LLA").dtype.names == (
        "time", "LLA[1]", "LLA[2]", "LLA[3]")
    with pytest.raises(ValueError, match=r"'LLA\[4\]' is not an output \(did you mean"):
        simulate(CONFIG, 0.1, 0.05, backend="core", output=["LLA[3]", "LLA[4]"])
    with pytest.raises(ValueError, match="not both"):
        simulate(CONFIG, 0.1, 0.05, backend="core", output_interval=0.05)
    with pytest.raises(ValueError, match="not both"):
        simulate(CONFIG, 0.1, backend="core", inputs=gravity_ish, input=gravity_ish)


def test_the_default_step_is_the_fmus_default_experiment():
    assert len(simulate(CONFIG, 1.0, backend="core")) == 101
    r = simulate(dict(CONFIG, sample_time=0.25), 1.0, backend="core")
    assert r["time"].tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]


def test_an_input_table_column_that_is_not_an_input_is_refused():
    names = ("time", "F[1]", "F[2]", "F[3]", "M[1]", "M[2]", "M[3]", "m_dot")
    table = np.zeros(2, dtype=[(n, float) for n in names + ("F[4]",)])
    table["time"] = [0.0, 1.0]
    with pytest.raises(ValueError, match=r"not inputs: 'F\[4\]'"):
        simulate(CONFIG, 0.1, 0.05, table, backend="core")
    with pytest.raises(ValueError, match=r"lacks the columns M\[3\]"):
        simulate(CONFIG, 0.1, 0.05, table[[n for n in names if n != "M[3]"]], backend="core")
    with pytest.raises(ValueError, match="'Force' is not one"):
        simulate(CONFIG, 0.1, 0.05, {"Force": [1, 2, 3]}, backend="core")


def test_blocks_default_step_is_the_fmus_default_experiment():
    with Block(CONFIG, backend="core") as body:
        body.step()
        assert body.time == 0.01
    with Block(dict(CONFIG, sample_time=0.2), backend="core") as body:
        body.step()
        assert body.time == 0.2


def test_a_config_may_use_scalar_fmu_names():
    with Block({"initial_location[3]": 1000.0, "initial_location[1]": 45.0},
               backend="core") as body:
        assert body.outputs.LLA.tolist() == pytest.approx([45.0, 0.0, 1000.0])
    r = simulate({"initial_location[3]": 1000.0}, 0.1, 0.05, backend="core")
    assert r["LLA[3]"][0] == pytest.approx(1000.0)
    with pytest.raises(ConfigError, match=r"'initial_locaton\[3\]' is not a parameter \(did "
                                          r"you mean initial_location"):
        Block({"initial_locaton[3]": 1000.0}, backend="core")


def test_start_values_leave_the_variable_tables_defaults_alone():
    from generators.model.variables import default_config
    before = repr(default_config())
    simulate({}, 0.1, 0.05, backend="core", start_values={"initial_location[3]": 7.0,
                                                          "full_inertia[2,2]": 3.0})
    Block({"initial_euler[1]": 0.1}, backend="core").close()
    assert repr(default_config()) == before
