"""Every speed figure of the block, measured in one run on this machine: a table and a JSON file.

    python benchmarks/run.py [--quick] [--json PATH] [--repeats N] [--stop-time S] [--bodies N..]

The C core as generated (runtime mode: the FMU's, cffi's and the batch runner's; folded mode:
the exported code's), with and without generators/optimize.py's passes, against this machine's
scalar rates; the FMU through fmpy; the batch runner; numpy and scipy on the same scenario; the
other software targets' harnesses.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import baselines, ccore, software  # noqa: E402

SUBSTEPS = (1, 10, 100)


def measure(args) -> dict:
    q = args.quick
    reps = 20_000 if q else 400_000
    out: dict = {"machine": {"cpus": os.cpu_count(), "load_average": list(os.getloadavg())}}
    rates_exe = ccore.timing_binary({}, folded=False, passes=True)
    rates = ccore.machine_rates(rates_exe, 2_000_000 if q else 50_000_000)
    out["rates"] = rates
    core: dict = {}
    for passes in (False, True):
        tag = "passes" if passes else "plain"
        exe = ccore.timing_binary({}, folded=False, passes=passes)
        per = {m: ccore.time_runtime(exe, {"substeps": m}, reps) for m in SUBSTEPS}
        folded = ccore.time_folded(ccore.timing_binary({}, folded=True, passes=passes), reps)
        ops = ccore.derivative_operations({}, passes)
        core[tag] = {
            "derivative_ns": per[100]["derivatives_ns"],
            "folded_derivative_ns": folded["derivatives_ns"],
            "substep_ns": per[100]["update_ns"] / 100,
            "folded_substep_ns": folded["update_ns"] / 100,
            "sample_us": {str(m): per[m]["sample_ns"] / 1e3 for m in SUBSTEPS},
            "update_us": {str(m): per[m]["update_ns"] / 1e3 for m in SUBSTEPS},
            "ops": ops, "floor_ns": ccore.floor_ns(ops, rates)}
    out["core"] = core
    fmu = software.fmu_step_us({"substeps": 100}, 300 if q else 5000, args.repeats)
    if "us_per_step" in fmu:
        sample = core["passes"]["sample_us"]["100"]
        for way in ("", "_direct"):
            us = fmu["us_per_step" + way]
            fmu["overhead_fraction" + way] = max(us - sample, 0.0) / us
    out["fmu"] = fmu
    out["batch"] = software.batch_rates(args.bodies, 10, 1_000_000 if q else 50_000_000,
                                        os.cpu_count() or 1)
    numpy_us = baselines.numpy_substep_us(20 if q else 300, args.repeats)
    out["numpy"] = {"substep_us": numpy_us,
                    "speedup": 1e3 * numpy_us / core["passes"]["substep_ns"]}
    out["scipy"] = baselines.equal_accuracy(args.stop_time or (10.0 if q else 100.0), 1e-4,
                                            args.repeats)
    m = args.target_substeps
    scale = max(1, m // 10)  # fewer samples where each costs more
    samples = {"default": 200, "python": 20, "matlab": 5} if q else \
        {"default": max(200, 2000 // scale), "python": max(20, 200 // scale),
         "matlab": max(5, 20 // scale), "java": max(400, 4000 // scale)}
    out["targets"] = software.all_targets({"substeps": m}, samples, args.repeats,
                                          only=["c", "python"] if q else None)
    out["targets_substeps"] = m
    return out


def table(r: dict) -> str:
    lines = []
    add = lambda name, value, note="": lines.append(f"{name:<52} {value:>14} {note}")
    m, rates = r["machine"], r["rates"]
    add("machine", f"{m['cpus']} cpus", f"load {m['load_average'][0]:.2f}")
    add("scalar mul+add, independent chains", f"{rates['muladd_independent_gflops']:.2f} GFLOP/s")
    add("scalar mul+add, one dependent chain", f"{rates['muladd_dependent_gflops']:.2f} GFLOP/s")
    add("division / square root (independent)", f"{rates['div_ns']:.2f} / {rates['sqrt_ns']:.2f} ns")
    for tag, c in r["core"].items():
        o = c["ops"]
        add(f"[{tag}] ops per derivative (add mul div sqrt cmp neg)",
            f"{o['add']} {o['mul']} {o['div']} {o['sqrt']} {o['compare']} {o['neg']}")
        add(f"[{tag}] floor per derivative at those rates", f"{c['floor_ns']:.1f} ns")
        add(f"[{tag}] derivative, runtime / folded core",
            f"{c['derivative_ns']:.1f} / {c['folded_derivative_ns']:.1f} ns",
            f"({c['derivative_ns'] / c['floor_ns']:.2f}x floor)")
        add(f"[{tag}] RK4 substep, runtime / folded core",
            f"{c['substep_ns']:.1f} / {c['folded_substep_ns']:.1f} ns")
        for k, v in c["sample_us"].items():
            add(f"[{tag}] sample (outputs + update), substeps={k}", f"{v:.3f} us",
                f"(update alone {c['update_us'][k]:.3f} us)")
    f = r["fmu"]
    if "us_per_step" in f:
        add("FMU via fmpy doStep + getReal(55), substeps=100", f"{f['us_per_step']:.2f} us",
            f"overhead {100 * f['overhead_fraction']:.1f} %")
        add("FMU via direct fmi2DoStep + fmi2GetReal(55)", f"{f['us_per_step_direct']:.2f} us",
            f"overhead {100 * f['overhead_fraction_direct']:.1f} %")
    else:
        add("FMU", f["status"])
    for n, v in r["batch"].items():
        add(f"batch runner, {n} bodies", f"{v / 1e6:.2f} M body-substeps/s")
    n = r["numpy"]
    add("numpy RK4 substep (tests/reference.py)", f"{n['substep_us']:.1f} us",
        f"core is {n['speedup']:.0f}x faster")
    s = r["scipy"]
    add(f"scipy RK45 at rtol {s['scipy_rtol']:.0e}, per simulated s", f"{s['scipy_us_per_sim_s']:.0f} us",
        f"(error {s['scipy_error_m']:.1e} m)")
    add(f"C core at {s['core_substeps']} substeps of 0.1 s, per simulated s",
        f"{s['core_us_per_sim_s']:.1f} us", f"(error {s['core_error_m']:.1e} m)")
    add(f"  equal accuracy ({s['tolerance_m']:g} m after {s['stop_time_s']:g} s): core vs scipy",
        f"{s['speedup']:.0f}x")
    for name, t in r["targets"].items():
        add(f"target {name}, per 1,000 samples (substeps={r['targets_substeps']})",
            f"{t['ms_per_1000_samples']:.2f} ms" if "ms_per_1000_samples" in t else t["status"])
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small counts (CI): about a minute")
    ap.add_argument("--target-substeps", type=int, default=None,
                    help="substeps of the per-target timings (default 100; 1 with --quick)")
    ap.add_argument("--json", default="build/benchmarks/results.json", help="output JSON path")
    ap.add_argument("--repeats", type=int, default=None, help="best of N for Python timings")
    ap.add_argument("--stop-time", type=float, default=None,
                    help="simulated seconds of the equal-accuracy scenario (default 100, quick 10)")
    ap.add_argument("--bodies", type=int, nargs="+", default=[1, 100, 10_000],
                    help="batch sizes")
    args = ap.parse_args(argv)
    args.repeats = args.repeats or (1 if args.quick else 3)
    args.target_substeps = args.target_substeps or (1 if args.quick else 100)
    result = measure(args)
    print(table(result))
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2))
    print(f"\nwritten: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
