"""Regression guard: the bits of every standard scenario's outputs, as committed digests.

Numbers change only on purpose. The digests say nothing about correctness (the physics tests,
the independent reference and the cross-target tests do); they make any change of the doubles
visible. A commit that changes them on purpose re-records them and says why:

    python -m tests.test_digests --record
"""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.scenarios import HDL_SCENARIOS, SOFTWARE_SCENARIOS
from tests.support import run_target

DIGESTS = Path(__file__).with_name("digests.json")
SCENARIOS = SOFTWARE_SCENARIOS + HDL_SCENARIOS


def digest(outputs: np.ndarray) -> str:
    """SHA-256 of the outputs and states as little-endian IEEE doubles, row by row."""
    return hashlib.sha256(np.ascontiguousarray(outputs, dtype="<f8").tobytes()).hexdigest()


def current(workdir: Path) -> dict:
    return {s.name: digest(run_target("c", s.config, s.rows(), workdir)) for s in SCENARIOS}


@pytest.mark.parametrize("scenario", SCENARIOS, ids=lambda s: s.name)
def test_output_bits_unchanged(scenario, tmp_path):
    recorded = json.loads(DIGESTS.read_text())
    got = digest(run_target("c", scenario.config, scenario.rows(), tmp_path))
    assert got == recorded[scenario.name], (
        f"the doubles of {scenario.name} changed: re-record (python -m tests.test_digests "
        "--record) only in a commit that changes them on purpose and says why")


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python -m tests.test_digests --record")
    import tempfile
    with tempfile.TemporaryDirectory() as work:
        DIGESTS.write_text(json.dumps(current(Path(work)), indent=2, sort_keys=True) + "\n")
    print(f"recorded {DIGESTS}")
