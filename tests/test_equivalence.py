"""Every software target gives the C target's doubles, bit for bit, on the standard scenarios."""
from __future__ import annotations

import numpy as np
import pytest

from generators import targets
from tests.scenarios import SOFTWARE_SCENARIOS
from tests.support import first_difference, run_target



@pytest.fixture(scope="module")
def c_outputs(tmp_path_factory):
    work = tmp_path_factory.mktemp("c")
    return {s.name: run_target("c", s.config, s.rows(), work) for s in SOFTWARE_SCENARIOS}


@pytest.mark.parametrize("scenario", SOFTWARE_SCENARIOS, ids=lambda s: s.name)
@pytest.mark.parametrize("target", [t for t in targets.of_kind("software") if t != "c"])
def test_identical_to_c(target, scenario, c_outputs, tmp_path):
    n = targets.load(target).samples or scenario.samples  # interpreted targets run less
    got = run_target(target, scenario.config, scenario.rows(n), tmp_path)
    want = c_outputs[scenario.name][:n]
    assert got.shape == want.shape
    assert np.array_equal(got, want), first_difference(got, want)


@pytest.mark.parametrize("compiler,std,sources", [
    ("gcc", "-std=gnu99", ["harness.c", "eom_core.c"]),
    ("g++", "-std=gnu++17", ["harness.cpp", "eom6dof_block.cpp"])])
def test_fma_contracting_flags_change_nothing(compiler, std, sources, c_outputs, tmp_path):
    """The generated C and C++ switch contraction off themselves: built in GNU mode for this
    machine (FMA where it has it) with contraction asked for, they still give C's doubles."""
    from tests.scenarios import TANK_EMPTYING
    from tests.support import built_harness, read_outputs, write_stimulus
    import subprocess
    from pathlib import Path
    target = "c" if compiler == "gcc" else "cpp"
    folder = Path(built_harness(target, TANK_EMPTYING.config)[0]).parent
    exe = tmp_path / "fast"
    subprocess.run([compiler, std, "-O2", "-march=native", "-ffp-contract=fast", "-o", str(exe),
                    *[str(folder / s) for s in sources], "-lm"], check=True)
    stim = write_stimulus(tmp_path / "stim.txt", TANK_EMPTYING.rows())
    subprocess.run([str(exe), str(stim), str(tmp_path / "out.txt")], check=True)
    got, want = read_outputs(tmp_path / "out.txt"), c_outputs["tank_emptying"]
    assert np.array_equal(got, want), first_difference(got, want)
