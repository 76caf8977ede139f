"""benchmarks/run.py --quick runs and reports every figure, each positive (no timing limits)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _numbers(tree, path=""):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(tree, (int, float)) and not isinstance(tree, bool):
        yield path, tree


def test_quick_benchmark_reports_every_figure(tmp_path):
    out = tmp_path / "bench.json"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--json",
                    str(out)], check=True, cwd=ROOT, timeout=300, capture_output=True)
    r = json.loads(out.read_text())
    for tag in ("plain", "passes"):
        c = r["core"][tag]
        for key in ("derivative_ns", "folded_derivative_ns", "substep_ns", "floor_ns"):
            assert c[key] > 0, (tag, key)
        assert set(c["sample_us"]) == {"1", "10", "100"}
        assert c["ops"]["flops"] > 0
    assert set(r["rates"]) == {"muladd_independent_gflops", "muladd_dependent_gflops",
                               "div_ns", "sqrt_ns"}
    for way in ("", "_direct"):
        assert r["fmu"]["us_per_step" + way] > 0 and 0 <= r["fmu"]["overhead_fraction" + way] < 1
    assert set(r["batch"]) == {"1", "100", "10000"}
    assert r["numpy"]["substep_us"] > 0 and r["numpy"]["speedup"] > 0
    for key in ("scipy_us_per_sim_s", "core_us_per_sim_s", "speedup", "scipy_rtol"):
        assert r["scipy"][key] > 0, key
    assert r["scipy"]["scipy_error_m"] <= 1e-4 and r["scipy"]["core_error_m"] <= 1e-4
    for name in ("c", "python"):
        assert r["targets"][name]["ms_per_1000_samples"] > 0, name
    for name, t in r["targets"].items():
        assert "ms_per_1000_samples" in t or t["status"], name
    bad = [(p, v) for p, v in _numbers(r) if not v > 0 and not p.startswith(".machine")
           and "overhead" not in p and not p.endswith(("compare", "neg"))]
    assert not bad, bad
