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
