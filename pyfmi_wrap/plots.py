"""plot(result): ground track, altitude, speed, 3-D path, Euler angles, body rates, acceleration
and fuel status of a simulate() result, every axis with its unit (from the variable table) and
plain tick labels (no offset notation: positions are drawn relative to the start)."""
from __future__ import annotations

import numpy as np

from generators.model.variables import BLOCK_NAME, BY_NAME, OUTPUT_SCALARS, UNIT_SYSTEMS, unit_of


def _cols(result, name, n):
    return np.column_stack([result[f"{name}[{k + 1}]"] for k in range(n)])


def _unit(name: str, k: int, units: str) -> str:
    return unit_of(BY_NAME[name], k, units)


def _plain(ax, axes="xy"):
    """Tick labels that read alone: no offset text (1e-5+4.49999e1), no 1e6 multiplier."""
    for name in axes:
        getattr(ax, f"{name}axis").set_major_formatter(PlainFormatter())


def PlainFormatter():
    """Each tick as a number of its own, with the fewest digits that tell the ticks apart
    (0.0025, 44.99999, 10000; 2e-20 beyond), never an offset or a common multiplier."""
    from matplotlib.ticker import Formatter

    class _Plain(Formatter):
        digits, fixed, zero = 6, True, 0.0

        def set_locs(self, locs):
            ticks = list(locs)
            span = (max(ticks) - min(ticks)) if len(ticks) > 1 else 0.0
            self.zero = abs(span) * 1e-9
            big = max((abs(v) for v in ticks if abs(v) > self.zero), default=1.0)
            self.fixed = 1e-4 <= big < 1e7  # 0.0025, 44.99999, 10000; else 2e-20, 6.4e+06
            for digits in range(0 if self.fixed else 1, 18):
                self.digits = digits
                labels = [self(v) for v in ticks]
                if len(set(labels)) == len(labels):
                    break

        def __call__(self, x, pos=None):
            if abs(x) <= self.zero:
                return "0"
            if self.fixed:
                text = f"{x:.{self.digits}f}"
                text = text.rstrip("0").rstrip(".") if "." in text else text
            else:
                text = f"{x:.{self.digits}g}"
            return text.replace("-", "\N{MINUS SIGN}")

        def format_ticks(self, values):
            self.set_locs(values)
            return [self(v, i) for i, v in enumerate(values)]

    return _Plain()


def local_ned(result) -> np.ndarray:
    """(n, 3) north, east, down from the start point: the ECEF displacement in the start's
    NED axes (DCM_ef, ECEF to NED, at the first row)."""
    x = _cols(result, "X_ECEF", 3)
    dcm_ef = np.array([[result[f"DCM_ef[{i},{j}]"][0] for j in (1, 2, 3)] for i in (1, 2, 3)])
    return (x - x[0]) @ dcm_ef.T


def describe(result, config=None) -> str:
    """What was simulated: the start location, the mass (with a config), the duration."""
    units = (config or {}).get("units", UNIT_SYSTEMS[0])
    lat, lon, h = (float(result[f"LLA[{k}]"][0]) for k in (1, 2, 3))
    t = result["time"]
    where = (f"from {abs(lat):.4f}° {'N' if lat >= 0 else 'S'}, {abs(lon):.4f}° "
             f"{'E' if lon >= 0 else 'W'}, {h:.6g} {_unit('LLA', 2, units)}")
    parts = [where]
    if config is not None:
        parts.append(f"mass {float(config['initial_mass']):g} {unit_of(BY_NAME['initial_mass'], 0, units)}")
    step = t[1] - t[0] if len(t) > 1 else 0.0
    parts.append(f"{t[-1] - t[0]:g} s" + (f" in steps of {step:.6g} s" if step else ""))
    return ", ".join(parts)


def plot(result: np.ndarray, title: str | None = None, config=None):
    """One figure with eight panels of a simulate() result; returns the matplotlib Figure.

    config (a dict or Config, optional): its unit system labels the axes and its initial
    mass goes into the title; title: the figure's title (default: the block's name and
    what was simulated)."""
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, no global state
    if hasattr(config, "as_dict"):
        config = config.as_dict()
    missing = [n for n in ("time", *OUTPUT_SCALARS) if n not in (result.dtype.names or ())]
    if missing:
        raise ValueError(f"plot needs every output of simulate(); the result lacks "
                         f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}")
    units = (config or {}).get("units", UNIT_SYSTEMS[0])
    length, speed = _unit("X_ECEF", 0, units), _unit("V_ECEF", 0, units)
    t = result["time"]
    ned = local_ned(result)
    fig = Figure(figsize=(16, 8.5), layout="constrained")
    fig.suptitle(title or f"{BLOCK_NAME}\n{describe(result, config)}")

    ax = fig.add_subplot(2, 4, 1)
    ax.plot(ned[:, 1], ned[:, 0])
    ax.plot(ned[:1, 1], ned[:1, 0], "o", label="start")
    ax.set(xlabel=f"east of the start ({length})", ylabel=f"north of the start ({length})",
           title="ground track")
    ax.legend()

    ax = fig.add_subplot(2, 4, 2)
    ax.plot(t, result["LLA[3]"])
    ax.set(xlabel="time (s)", ylabel=f"altitude ({_unit('LLA', 2, units)})", title="altitude")

    ax = fig.add_subplot(2, 4, 3)
    v = _cols(result, "V_ECEF", 3)
    v_ned = np.einsum("kij,kj->ki", _dcm(result, "DCM_ef"), v)  # ECEF to NED
    ax.plot(t, np.linalg.norm(v, axis=1), label="speed")
    ax.plot(t, np.hypot(v_ned[:, 0], v_ned[:, 1]), label="horizontal")
    ax.plot(t, -v_ned[:, 2], label="climb rate")
    ax.set(xlabel="time (s)", ylabel=f"speed ({speed})",
           title="speed relative to the planet")
    ax.legend()

    ax = fig.add_subplot(2, 4, 4, projection="3d")
    d = _cols(result, "X_ECEF", 3)
    d = d - d[0]
    ax.plot(d[:, 0], d[:, 1], d[:, 2])
    ax.set(xlabel=f"Δx ({length})", ylabel=f"Δy ({length})", zlabel=f"Δz ({length})",
           title="ECEF path from the start")
    _plain(ax, "xyz")
    ax.locator_params(nbins=3)          # fewer, so that the labels do not collide
    ax.set_box_aspect(None, zoom=0.8)   # room for the z label

    ax = fig.add_subplot(2, 4, 5)
    euler = np.degrees(np.unwrap(_cols(result, "Euler", 3), axis=0))
    ax.plot(t, euler, label=["φ (roll)", "θ (pitch)", "ψ (yaw)"])
    ax.set(xlabel="time (s)", ylabel="angle (deg)", title="Euler angles (unwrapped)")
    ax.legend()

    ax = fig.add_subplot(2, 4, 6)
    ax.plot(t, np.degrees(_cols(result, "wb_rel", 3)), label=["p", "q", "r"])
    ax.set(xlabel="time (s)", ylabel="rate (deg/s)", title="body rates relative to NED")
    ax.legend()

    ax = fig.add_subplot(2, 4, 7)
    ax.plot(t, _cols(result, "Ab", 3), label=["u'", "v'", "w'"])
    ax.set(xlabel="time (s)", ylabel=f"acceleration ({_unit('Ab', 0, units)})",
           title="body acceleration (Vb')")
    ax.legend()

    ax = fig.add_subplot(2, 4, 8)
    ax.step(t, result["Fuel"], where="post")
    ax.set(xlabel="time (s)", ylabel="status (+1 full, -1 empty)", title="fuel tank",
           ylim=(-1.2, 1.2), yticks=[-1, 0, 1])

    for ax in fig.axes:
        if ax.name != "3d":
            _plain(ax)
    return fig


def _dcm(result, name) -> np.ndarray:
    """(n, 3, 3) of a matrix output."""
    return np.stack([np.column_stack([result[f"{name}[{i},{j}]"] for j in (1, 2, 3)])
                     for i in (1, 2, 3)], axis=1)


def save_plots(result: np.ndarray, folder, config=None) -> list:
    """Write the overview figure as a PNG into folder; returns the paths."""
    from pathlib import Path
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "overview.png"
    plot(result, config=config).savefig(path, dpi=90)
    return [path]
