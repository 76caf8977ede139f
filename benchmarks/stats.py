"""Repeated, interleaved timings: every figure is the min and the median of several runs."""
from __future__ import annotations

import statistics
import time
from typing import Callable

REPEATS = 5  # at least this many runs of every timed variant


def summary(values) -> dict:
    values = [float(v) for v in values]
    return {"min": min(values), "median": statistics.median(values), "runs": len(values)}


def interleaved(variants: dict, repeats: int) -> dict:
    """{name: summary of seconds} of each variant (a callable of no arguments), run
    `repeats` times with the variants taken in turn inside every repeat (the order rotating
    from repeat to repeat), so that drift and other processes hit all of them alike."""
    names = list(variants)
    times: dict = {n: [] for n in names}
    for r in range(max(repeats, 1)):
        for k in range(len(names)):
            n = names[(k + r) % len(names)]
            t0 = time.perf_counter()
            variants[n]()
            times[n].append(time.perf_counter() - t0)
    return {n: summary(v) for n, v in times.items()}


def scaled(s: dict, factor: float) -> dict:
    return {"min": s["min"] * factor, "median": s["median"] * factor, "runs": s.get("runs")}


def ratio(num: dict, den: dict) -> dict:
    """num / den, best against best and median against median."""
    return {"min": num["min"] / den["min"], "median": num["median"] / den["median"]}


def best_time(fn: Callable, repeats: int) -> float:
    return interleaved({"f": fn}, repeats)["f"]["min"]
