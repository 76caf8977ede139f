"""plot(result): ground track, altitude, Euler angles, body rates, fuel status, 3-D ECEF path."""
from __future__ import annotations

import numpy as np


def _cols(result, name, n):
    return np.column_stack([result[f"{name}[{k + 1}]"] for k in range(n)])


def plot(result: np.ndarray, title: str = "EOM 6DOF Simple Variable Mass ECEF Quaternion"):
    """One figure with six panels of a simulate() result; returns the matplotlib Figure."""
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, no global state
    t = result["time"]
    lla = _cols(result, "LLA", 3)
    fig = Figure(figsize=(13, 8), layout="constrained")
    fig.suptitle(title)
    ax = fig.add_subplot(2, 3, 1)
    ax.plot(lla[:, 1], lla[:, 0])
    ax.set(xlabel="longitude (deg)", ylabel="latitude (deg)", title="ground track")
    ax = fig.add_subplot(2, 3, 2)
    ax.plot(t, lla[:, 2])
    ax.set(xlabel="time (s)", ylabel="altitude", title="altitude")
    ax = fig.add_subplot(2, 3, 3)
    ax.plot(t, _cols(result, "Euler", 3), label=["phi", "theta", "psi"])
    ax.set(xlabel="time (s)", ylabel="rad", title="Euler angles")
    ax.legend()
    ax = fig.add_subplot(2, 3, 4)
    ax.plot(t, _cols(result, "wb_rel", 3), label=["p", "q", "r"])
    ax.set(xlabel="time (s)", ylabel="rad/s", title="body rates relative to NED")
    ax.legend()
    ax = fig.add_subplot(2, 3, 5)
    ax.step(t, result["Fuel"], where="post")
    ax.set(xlabel="time (s)", ylabel="Fuel", title="tank status (+1 full, -1 empty)",
           ylim=(-1.2, 1.2))
    ax = fig.add_subplot(2, 3, 6, projection="3d")
    x = _cols(result, "X_ECEF", 3)
    ax.plot(x[:, 0], x[:, 1], x[:, 2])
    ax.set(xlabel="x", ylabel="y", zlabel="z", title="ECEF trajectory")
    return fig


def save_plots(result: np.ndarray, folder) -> list:
    """Write the overview figure as a PNG into folder; returns the paths."""
    from pathlib import Path
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "overview.png"
    plot(result).savefig(path, dpi=90)
    return [path]
