"""Issue 15, the FMU items: non-finite outputs, the work of one step, restored FMU states that
are not what this FMU could have written, and the FMU's reasons through pyfmi_wrap's Block.

Runs plain and (tests/test_fmu_sanitized.py) with the binary built under ASan + UBSan.
"""
from __future__ import annotations

import ctypes
import math
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

from generators.model import variables as table
from tests.test_fmu import (HELD, INPUTS, OUTPUTS, SAMPLED, TANK, VR, Slave, same, unzipped,
                            wobbly_rows)

ROOT = Path(__file__).resolve().parent.parent

# The serialized layout of format version 2 (docs/fmu.md, "FMU state"): header, record, CRC-32.
HEADER = 8 + 4 + 64 + 40 + 6 * 4
N_P, N_X, N_U, N_Y = (len(table.PARAMETER_SCALARS), len(table.STATE_SCALARS),
                      len(table.INPUT_SCALARS), len(table.OUTPUT_SCALARS))
P = table.PARAMETER_SCALARS.index


def record_index(blob: bytes) -> dict:
    """Where each field of the record is (index of its first double)."""
    n_d = (len(blob) - HEADER - 4) // 8 - 5 - N_P - N_X - N_U - N_Y
    d = 5 + N_P
    x = d + n_d
    return dict(phase=0, start_time=1, time=2, next_hit=3, holding=4, p=5, d=d, x=x, u=x + N_X,
                held=x + N_X + N_U)


def signed(b) -> bytes:
    """The blob with its CRC-32 trailer recomputed (zlib's CRC-32 is the same public one)."""
    b = bytearray(b)
    b[-4:] = struct.pack("<I", zlib.crc32(bytes(b[:-4])))
    return bytes(b)


def edited(blob: bytes, index: int, value: float) -> bytes:
    b = bytearray(blob)
    struct.pack_into("<d", b, HEADER + 8 * index, value)
    return signed(b)


def value(blob: bytes, index: int) -> float:
    return struct.unpack_from("<d", blob, HEADER + 8 * index)[0]


def running(folder, steps=20, params=None, start_time=0.0, h=0.01):
    s = Slave(folder).start(params, start_time=start_time)
    s.run(wobbly_rows(steps, h), start_time=start_time)
    return s


def blob_of(s: Slave) -> bytes:
    state = s.fmu.getFMUstate()
    blob = bytes(s.fmu.serializeFMUstate(state))
    s.fmu.freeFMUstate(state)
    return blob


@pytest.fixture(scope="module")
def default():
    return unzipped({})


@pytest.fixture(scope="module")
def sampled():
    return unzipped(SAMPLED)


# ---------------------------------------------------------------- 1. non-finite outputs
@pytest.mark.parametrize("f1,h", [(1e170, 10.0), (1e180, 0.01), (1e300, 0.01)])
def test_a_step_to_non_finite_outputs_is_refused_and_the_state_kept(default, f1, h):
    s = Slave(default).start()
    before = s.outputs()
    s.fmu.setReal(INPUTS, [f1, 0, 0, 0, 0, 0, 0])
    text = s.refused("doStep", 0.0, h)
    assert "outputs after the step are not finite (LLA[3] = inf)" in text, text
    same(s.outputs()[HELD], before[HELD])  # the state is kept (read in the error state)
    assert "illegal call sequence" in s.refused("doStep", 0.0, h)  # the error state
    s.free()


def test_a_step_to_non_finite_held_outputs_is_refused(sampled):
    s = Slave(sampled).start()
    before = s.outputs()
    s.fmu.setReal(INPUTS, [1e180, 0, 0, 0, 0, 0, 0])
    text = s.refused("doStep", 0.0, 0.05)  # three hits: the last one publishes LLA[3] = inf
    assert "held outputs after the step are not finite (LLA[3] = inf)" in text, text
    same(s.outputs()[HELD], before[HELD])
    s.free()


def test_get_real_recomputes_the_outputs_and_refuses_non_finite_ones(default):
    s = Slave(default).start({"initial_mass": 0.6})
    u1 = [1.0, 0, 0, 0, 0, 0, 0]
    s.fmu.setReal(INPUTS, u1)
    s.fmu.doStep(0.0, 0.01)
    good = s.outputs()
    s.fmu.setReal(INPUTS, [1.7e308, 0, 0, 0, 0, 0, 0])  # Ab[1] = F[1]/m overflows
    text = s.refused("getReal", OUTPUTS)
    assert "Ab[1] = inf" in text and "not finite" in text, text
    assert s.fmu.getReal([VR["LLA[1]"]]) == [good[table.OUTPUT_SCALARS.index("LLA[1]")]]
    s.fmu.setReal(INPUTS, u1)
    same(s.outputs(), good)  # the state is untouched, and the step goes on
    s.fmu.doStep(0.01, 0.01)
    s.free()


# ---------------------------------------------------------------- 2. the work of one step
CHILD = """
import sys; sys.path.insert(0, {root!r})
from pathlib import Path
from fmpy.fmi1 import FMICallException
from tests.test_fmu import Slave
s = Slave(Path({folder!r})).start({{"substeps": 1000000, "sample_time": 1e-6}})
try:
    s.fmu.doStep(0.0, 10.0)
    print("ACCEPTED")
except FMICallException:
    print(s.text())
s.fmu.doStep(0.0, 2e-6)  # two samples of 10^6 substeps: within the cap, done
print("SPLIT OK", s.fmu.getReal([{time}]))
"""


def test_one_step_of_too_many_substeps_is_refused_with_the_numbers(default):
    code = CHILD.format(root=str(ROOT), folder=str(default), time=len(VR))
    try:  # in a child: before the cap, this step runs for days
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=120, env=os.environ)
    except subprocess.TimeoutExpired:
        pytest.fail("one fmi2DoStep of 10^7 samples x 10^6 substeps ran for minutes")
    out = run.stdout
    assert run.returncode == 0, out + run.stderr
    assert "ACCEPTED" not in out, out
    for piece in ("10000000 samples", "substeps = 1000000", "10000000000000 RK4 substeps",
                  "2147483648", "split", "at most 2147 samples"):
        assert piece in out, (piece, out)
    assert "SPLIT OK [2e-06]" in out, out


def test_the_sample_cap_still_holds(default):
    s = Slave(default).start({"substeps": 1, "sample_time": 1e-6})
    assert "more than 10000000 samples" in s.refused("doStep", 0.0, 11.0)
    s.fmu.doStep(0.0, 1e-5)  # the refusal changed nothing
    s.free()
