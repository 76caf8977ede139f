"""Expected outputs: the C target run on the Q16.16-quantised inputs, quantised the same way."""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

from generators.generate import built_harness
from generators.model.variables import INPUT_SCALARS, OUTPUT_SCALARS
from hdl_sim.quantise import to_codes, to_values

def input_codes(rows) -> np.ndarray:
    """Q16.16 codes of the stimulus inputs (samples x 7; the T column is dropped)."""
    rows = np.asarray(rows, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 1 + len(INPUT_SCALARS):
        raise ValueError(f"a stimulus row is T and {len(INPUT_SCALARS)} inputs")
    return to_codes(rows[:, 1:])


def expected_codes(config: dict, T: float, codes: np.ndarray, workdir: Path) -> np.ndarray:
    """Q16.16 codes (samples x 55) of the C target's outputs for the input codes."""
    workdir.mkdir(parents=True, exist_ok=True)
    stimulus, outputs = workdir / "c-stimulus.txt", workdir / "c-outputs.txt"
    with open(stimulus, "w") as f:
        for u in to_values(codes):
            f.write(" ".join(repr(float(v)) for v in [T, *u]) + "\n")
    subprocess.run(built_harness("c", config) + [str(stimulus), str(outputs)], check=True,
                   capture_output=True, text=True)
    y = np.loadtxt(outputs, ndmin=2)[:, :len(OUTPUT_SCALARS)]
    return to_codes(y)
