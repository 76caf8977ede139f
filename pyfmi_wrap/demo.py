"""The demo: a body dropped from 10 km over the rotating Earth, a draining tank, and gravity
computed from the block's own outputs (a closed loop through the FMU)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

CONFIG = {"initial_location": [45.0, 7.0, 10000.0], "initial_velocity": [0.0, 0.0, 0.0],
          "initial_euler": [0.0, 0.05, 0.3], "initial_body_rates": [0.02, -0.01, 0.03],
          "initial_mass": 1.5, "empty_mass": 0.5, "full_mass": 2.0, "substeps": 20,
          "empty_inertia": [[0.4, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.6]],
          "full_inertia": [[1.2, 0.0, 0.0], [0.0, 1.5, 0.0], [0.0, 0.0, 1.8]]}
M_DOT = -0.04          # kg/s: the tank empties after (1.5 - 0.5) / 0.04 = 25 s
STOP_TIME, STEP = 40.0, 0.05
G0 = 9.80665


def mass(t):
    return min(max(CONFIG["initial_mass"] + M_DOT * t, CONFIG["empty_mass"]),
               CONFIG["full_mass"])


def gravity_input(t, y):
    """F = m g in body axes, g pointing down the local vertical and weakening with altitude."""
    R = 6378137.0
    g = G0 * (R / (R + y.LLA[2])) ** 2
    F = mass(t) * (y.DCM_be @ np.array([0.0, 0.0, g]))
    return {"F": F, "M": [0.0, 0.0, 0.0], "m_dot": M_DOT}


def run(backend: str = "fmu", progress=None):
    from pyfmi_wrap.simulate import simulate
    return simulate(CONFIG, STOP_TIME, STEP, gravity_input, backend=backend, progress=progress)


def summary(result) -> str:
    t, h, fuel = result["time"], result["LLA[3]"], result["Fuel"]
    empty = t[np.argmax(fuel == -1.0)] if np.any(fuel == -1.0) else None
    lat, lon = result["LLA[1]"], result["LLA[2]"]
    drift = np.hypot((lat[-1] - lat[0]) * 111e3, (lon[-1] - lon[0]) * 111e3 * np.cos(np.radians(45)))
    return "\n".join([
        f"demo: dropped from {h[0]:.1f} m at 45 N 7 E, {t[-1]:.0f} s through the FMU",
        f"  altitude {h[0]:.1f} m -> {h[-1]:.1f} m (fell {h[0] - h[-1]:.1f} m)",
        f"  speed relative to the ground {np.linalg.norm([result[f'V_ECEF[{k}]'][-1] for k in (1, 2, 3)]):.1f} m/s",
        f"  ground drift from the rotating Earth (Coriolis, centrifugal) {drift:.2f} m",
        f"  tank empty at t = {empty} s (expected {(CONFIG['initial_mass'] - CONFIG['empty_mass']) / -M_DOT:g} s)",
    ])


def main(out_dir: Path, backend: str = "fmu") -> np.ndarray:
    from pyfmi_wrap.plots import save_plots
    from pyfmi_wrap.simulate import to_csv
    result = run(backend)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    to_csv(result, out_dir / "demo.csv")
    print(summary(result))
    for path in save_plots(result, out_dir, config=CONFIG):
        print(f"  plot -> {path}")
    print(f"  result -> {out_dir / 'demo.csv'}")
    return result
