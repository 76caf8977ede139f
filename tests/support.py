"""Test support: generate a target, run its harness on a stimulus, read the outputs back."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from generators import targets
from generators.generate import BUILD, generate
from generators.model import config as configs

CACHE = BUILD / "test-targets"


def write_stimulus(path: Path, rows) -> Path:
    with open(path, "w") as f:
        f.write("# T F1 F2 F3 M1 M2 M3 m_dot\n")
        for r in rows:
            f.write(" ".join(repr(float(v)) for v in r) + "\n")
    return path


def read_outputs(path: Path) -> np.ndarray:
    rows = [[float(v) for v in line.split()] for line in open(path) if line.strip()]
    return np.array(rows, dtype=float).reshape(len(rows), 70)


def _generator_hash() -> str:
    h = hashlib.sha256()
    for path in sorted((Path(__file__).parent.parent / "generators").rglob("*")):
        if path.is_file() and path.suffix in (".py", ".jinja"):
            h.update(path.read_bytes())
    return h.hexdigest()


GENERATOR_HASH = _generator_hash()


def built_harness(target: str, values: dict) -> list:
    """Generate and build a target's harness once per (target, config, generator source);
    returns its argv."""
    config, _ = configs.complete(values)
    key = hashlib.sha256((json.dumps(config, sort_keys=True) + GENERATOR_HASH).encode())
    key = key.hexdigest()[:16]
    folder = CACHE / target / key
    stamp = folder / ".argv.json"
    if stamp.exists():
        return json.loads(stamp.read_text())
    generate(target, config, folder)
    argv = targets.load(target).harness(folder)
    stamp.write_text(json.dumps(argv))
    return argv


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
