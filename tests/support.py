"""Test support: generate a target, run its harness on a stimulus, read the outputs back."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from generators import generate


def write_stimulus(path: Path, rows) -> Path:
    with open(path, "w") as f:
        f.write("# T F1 F2 F3 M1 M2 M3 m_dot\n")
        for r in rows:
            f.write(" ".join(repr(float(v)) for v in r) + "\n")
    return path


def read_outputs(path: Path) -> np.ndarray:
    rows = [[float(v) for v in line.split()] for line in open(path) if line.strip()]
    return np.array(rows, dtype=float).reshape(len(rows), 70)


def built_harness(target: str, values: dict) -> list:
    """The harness argv of a target for a config given by parameter values (defaults filled)."""
    return generate.built_harness(target, values)


def run_target(target: str, values: dict, rows, workdir: Path, timeout=900) -> np.ndarray:
    """Outputs (samples x 70: 55 outputs then 15 states) of a target's harness."""
    import subprocess
    argv = built_harness(target, values)
    stim = write_stimulus(Path(workdir) / f"{target}-stimulus.txt", rows)
    out = Path(workdir) / f"{target}-outputs.txt"
    subprocess.run(argv + [str(stim), str(out)], check=True, timeout=timeout,
                   capture_output=True, text=True)
    return read_outputs(out)


def first_difference(a: np.ndarray, b: np.ndarray) -> str:
    """Where two output arrays first differ (sample, column name), for assertion messages."""
    from generators.model.variables import OUTPUT_SCALARS, STATE_SCALARS
    names = OUTPUT_SCALARS + STATE_SCALARS
    if a.shape != b.shape:
        return f"shapes differ: {a.shape} vs {b.shape}"
    diff = np.argwhere(~((a == b) | (np.isnan(a) & np.isnan(b))))
    if not len(diff):
        return "identical"
    i, j = diff[0]
    return (f"{len(diff)} values differ; first at sample {i}, {names[j]}: "
            f"{a[i, j]!r} vs {b[i, j]!r}")
