"""The batch runner gives, body for body, the doubles of separate Core runs, on every dispatch
path this CPU runs (the paths it cannot run are skipped with their names: pytest -rs)."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pyfmi_wrap import batch as batch_module
from pyfmi_wrap.batch import AUTO, PATHS, Batch, available_paths
from pyfmi_wrap.core import Core
from tests.scenarios import ASYMMETRIC_EMPTY, ASYMMETRIC_FULL

CONFIGS = [
    {"substeps": 3, "initial_body_rates": [0.1 * k, -0.2, 0.05 * k],
     "initial_velocity": [10.0 + k, 0.0, -1.0], "initial_mass": 1.2 + 0.02 * k,
     "empty_inertia": ASYMMETRIC_EMPTY, "full_inertia": ASYMMETRIC_FULL}
    for k in range(37)]
INPUTS = np.array([[0.5 * np.sin(k), 0.2, -0.1, 0.01 * k, 0.0, -0.02, -0.05 * (k % 3)]
                   for k in range(len(CONFIGS))])
# bodies whose tank empties during the run (and one that fills up and is held full)
for k, (m0, m_dot) in enumerate([(0.52, -0.9), (0.55, -2.0), (0.6, -0.4), (1.98, 0.9)]):
    CONFIGS[3 * k]["initial_mass"] = m0
    INPUTS[3 * k, 6] = m_dot


def _separate(configs, inputs, T):
    out = []
    for i, config in enumerate(configs):
        _, want = Core(config).run(T, inputs[i], outputs=False)
        out.append(want)
    return out


def _path(path):
    if path not in available_paths():
        pytest.skip(f"{PATHS[path]} does not run on this CPU")


@pytest.mark.parametrize("path", sorted(PATHS))
@pytest.mark.parametrize("chunk", [0, 8, 24])
def test_every_path_equals_separate_core_runs(path, chunk):
    _path(path)
    T = np.full(40, 0.02)
    wants = _separate(CONFIGS, INPUTS, T)
    batch = Batch(CONFIGS)
    got = batch.run(T, INPUTS, threads=2, path=path, chunk=chunk)
    for i, want in enumerate(wants):
        assert np.array_equal(got[:, i, :], want), f"body {i} differs on {PATHS[path]}"
    last = Core(CONFIGS[-1])
    last.run(T, INPUTS[-1], outputs=False)
    assert np.array_equal(batch.states[-1], last.state)
    emptied = [i for i in range(0, 12, 3) if got[-1, i, 14] in (0.5, 2.0)]
    assert len(emptied) >= 3  # the tank runs empty (or full) in the run


@pytest.mark.parametrize("n", [1, 2, 3, 5, 9])
def test_few_bodies_on_the_default_path(n):
    T = np.full(25, 0.02)
    got = Batch(CONFIGS[:n]).run(T, INPUTS[:n], path=AUTO)
    for i, want in enumerate(_separate(CONFIGS[:n], INPUTS[:n], T)):
        assert np.array_equal(got[:, i, :], want), f"body {i} of {n} differs"


def test_one_config_many_bodies_and_continuing():
    batch = Batch({"substeps": 2}, n=5)
    batch.run(np.full(10, 0.01), [1.0, 0, 0, 0, 0.01, 0, 0], states=False)
    x = batch.run(np.full(10, 0.01), [1.0, 0, 0, 0, 0.01, 0, 0])
    core = Core({"substeps": 2})
    _, want = core.run(np.full(20, 0.01), [1.0, 0, 0, 0, 0.01, 0, 0], outputs=False)
    assert all(np.array_equal(x[:, i, :], want[10:]) for i in range(5))


@pytest.mark.parametrize("path", sorted(PATHS))
def test_bodies_with_different_substeps_and_sample_times(path):
    _path(path)
    configs = [{"substeps": 1 + k % 3, "sample_time": 0.0 if k % 2 else 0.03,
                "initial_body_rates": [0.3, 0.1 * k, -0.2]} for k in range(11)]
    T = np.full(15, 0.02)
    got = Batch(configs).run(T, [0.1, 0.0, 0.2, 0.0, 0.01, 0.0, -0.1], path=path)
    for i, config in enumerate(configs):
        _, want = Core(config).run(T, [0.1, 0.0, 0.2, 0.0, 0.01, 0.0, -0.1], outputs=False)
        assert np.array_equal(got[:, i, :], want), f"body {i} differs"


def test_a_path_the_cpu_lacks_is_refused():
    """Every path this CPU lacks (none on an AVX-512 machine) and one that no CPU has."""
    for path in [p for p in PATHS if p not in available_paths()] + [7]:
        with pytest.raises(ValueError, match=f"path {path} does not run on this CPU"):
            Batch({}, n=3).run([0.01], path=path)


def test_no_fused_multiply_add_in_the_library():
    """Vector lanes must round like the scalar code: no FMA contraction on any path."""
    batch_module.library()
    maps = Path("/proc/self/maps")
    if not maps.exists():
        pytest.skip("no /proc/self/maps to find the loaded library")
    found = sorted({m for m in re.findall(r"(\S*_eom_batch_\S+\.so)", maps.read_text())})
    if not found:
        pytest.skip("the batch library is not mapped")
    text = subprocess.run(["objdump", "-d", "--no-show-raw-insn", found[-1]], check=True,
                          capture_output=True, text=True).stdout
    assert "eom_update_lanes_generic" in text
    assert not re.search(r"\bv?f(n?m(add|sub)|madd|msub)\w*", text)


def test_time_varying_inputs_give_each_sample_its_own():
    configs = CONFIGS[:9]
    T = np.full(6, 0.01)
    u = np.array([[INPUTS[i] * (1.0 + 0.3 * j) for i in range(len(configs))] for j in range(6)])
    got = Batch(configs).run(T, u)
    for i, config in enumerate(configs):
        core = Core(config)
        for j in range(6):
            assert np.array_equal(got[j, i], core.state), (i, j)
            core.update(u[j, i], T[j])
    with pytest.raises(ValueError, match=r"\(samples, bodies, 7\) = \(6, 9, 7\)"):
        Batch(configs).run(T, u[:, :4])


def test_batch_simulate_gives_simulates_named_results():
    """Tables (one per body, or one for all), constants and a closed loop: body for body the
    bytes of simulate(..., backend="core"), on its time grid with its column names."""
    from pyfmi_wrap.simulate import simulate
    configs = CONFIGS[:4]
    table = np.array([(0.0, 0, 0, 9.8, 0, 0, 0, -0.01), (0.2, 1, 0, 9.8, 0.01, 0, 0, -0.02)])
    cases = [(table, [table] * 4), ([table, INPUTS[1], None, {"F": [1, 2, 3]}],
                                     [table, INPUTS[1], None, {"F": [1, 2, 3]}])]
    for batch_inputs, per_body in cases:
        got = Batch(configs).simulate(0.3, 0.01, batch_inputs)
        for i, config in enumerate(configs):
            want = simulate(config, 0.3, 0.01, per_body[i], backend="core", progress=False)
            assert got.dtype == want.dtype and got[i].tobytes() == want.tobytes(), i
    loop = Batch(configs).simulate(
        0.2, 0.01, lambda t, y: np.column_stack([np.zeros((4, 2)), 1e-3 * y[:, 8],
                                                 np.zeros((4, 3)), np.full(4, -0.01)]))
    for i, config in enumerate(configs):
        want = simulate(config, 0.2, 0.01,
                        lambda t, y: {"F": [0.0, 0.0, 1e-3 * y.LLA[2]], "m_dot": -0.01},
                        backend="core", progress=False)
        assert loop[i].tobytes() == want.tobytes(), i


def test_batch_simulate_refuses_what_it_cannot_do():
    with pytest.raises(ValueError, match="sample_time > 0"):
        Batch({"sample_time": 0.05}, n=2).simulate(0.1, 0.01)
    with pytest.raises(ValueError, match=r"one input per body \(3\), got 2"):
        Batch({}, n=3).simulate(0.1, 0.01, [None, None])
