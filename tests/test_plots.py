"""The overview figure is readable: units on every axis, plain ticks, degrees unwrapped, a
speed panel and a title saying what was simulated (checked through matplotlib's objects)."""
from __future__ import annotations

import re

import numpy as np
import pytest

from pyfmi_wrap import demo
from pyfmi_wrap.plots import plot
from pyfmi_wrap.simulate import simulate

# a spinning body near 45 N: psi crosses +-pi several times; tiny motions on large numbers
SPIN = {"initial_location": [44.99999, 7.0, 500.0], "initial_body_rates": [0.0, 0.0, 2.0],
        "initial_euler": [0.0, 0.0, 3.0], "initial_mass": 1.5, "substeps": 5}


@pytest.fixture(scope="module")
def figures():
    spin = simulate(SPIN, 10.0, 0.05, {"F": [0.0, 0.0, -9.8]}, backend="core", progress=False)
    out = [(plot(spin, config=SPIN), spin),
           (plot(demo.run(backend="core", progress=False), config=demo.CONFIG), None)]
    for fig, _ in out:
        fig.draw_without_rendering()
    return out


def _panels(fig):
    return {ax.get_title(): ax for ax in fig.axes}


def test_every_axis_has_a_unit_and_no_offset_text(figures):
    for fig, _ in figures:
        for ax in fig.axes:
            axes = [ax.xaxis, ax.yaxis] + ([ax.zaxis] if ax.name == "3d" else [])
            for axis in axes:
                label = axis.get_label().get_text()
                assert re.search(r"\(.+\)$", label), f"{ax.get_title()}: {label!r} has no unit"
                assert axis.get_offset_text().get_text() == "", (ax.get_title(), label)


def test_tick_labels_tell_the_ticks_apart_even_for_tiny_motions():
    still = simulate({}, 1.0, 0.01, backend="core", progress=False)  # 1e-18 m, 1e-12 deg
    fig = plot(still)
    fig.draw_without_rendering()
    for ax in fig.axes:
        for axis in [ax.xaxis, ax.yaxis] + ([ax.zaxis] if ax.name == "3d" else []):
            ticks = [t.get_text() for t in axis.get_ticklabels()]
            assert len(set(ticks)) == len(ticks), (ax.get_title(), ticks)
            assert axis.get_offset_text().get_text() == ""


def test_units_come_from_the_variable_table(figures):
    p = _panels(figures[0][0])
    assert p["altitude"].get_ylabel() == "altitude (m)"
    assert p["ground track"].get_xlabel() == "east of the start (m)"
    assert p["ground track"].get_ylabel() == "north of the start (m)"
    assert p["speed relative to the planet"].get_ylabel() == "speed (m/s)"
    assert p["Euler angles (unwrapped)"].get_ylabel() == "angle (deg)"
    english = dict(SPIN, units="English (Velocity in ft/s)")
    r = simulate(english, 0.2, 0.1, backend="core", progress=False)
    assert _panels(plot(r, config=english))["altitude"].get_ylabel() == "altitude (ft)"


def test_psi_is_in_degrees_and_continuous(figures):
    fig, spin = figures[0]
    lines = _panels(fig)["Euler angles (unwrapped)"].get_lines()
    psi = next(line for line in lines if "ψ" in line.get_label()).get_ydata()
    raw = spin["Euler[3]"]
    assert np.ptp(raw) > 6.0 and np.max(np.abs(np.diff(raw))) > 6.0  # the output wraps
    assert np.max(np.abs(np.diff(psi))) < 10.0                          # the panel does not
    assert psi[0] == pytest.approx(np.degrees(raw[0])) and psi[-1] > 1000.0


def test_there_is_a_speed_panel(figures):
    fig, spin = figures[0]
    lines = _panels(fig)["speed relative to the planet"].get_lines()
    speed = next(line for line in lines if line.get_label() == "speed").get_ydata()
    want = np.linalg.norm([spin[f"V_ECEF[{k}]"] for k in (1, 2, 3)], axis=0)
    assert np.allclose(speed, want) and speed[-1] == pytest.approx(9.8 / 1.5 * 10.0, rel=0.01)


def test_the_ground_track_is_metres_from_the_start(figures):
    fig, spin = figures[0]
    line = _panels(fig)["ground track"].get_lines()[0]
    east, north = line.get_xdata(), line.get_ydata()
    assert east[0] == north[0] == 0.0
    dlat = np.radians(spin["LLA[1]"][-1] - spin["LLA[1]"][0]) * 6.37e6
    assert north[-1] == pytest.approx(dlat, rel=0.01)


def test_the_title_says_what_was_simulated(figures):
    title = figures[1][0].get_suptitle()
    for part in ("45.0000° N", "7.0000° E", "10000 m", "mass 1.5 kg", "40 s"):
        assert part in title, title
    assert "500 m, mass 1.5 kg, 10 s in steps of 0.05 s" in figures[0][0].get_suptitle()


def test_a_result_without_every_output_is_refused():
    r = simulate(SPIN, 0.2, 0.1, backend="core", output=["LLA[3]"], progress=False)
    with pytest.raises(ValueError, match="plot needs every output"):
        plot(r)


def test_the_formatter_prints_each_tick_whole():
    from pyfmi_wrap.plots import PlainFormatter
    f = PlainFormatter()
    assert f.format_ticks([44.99998, 44.999985, 44.99999]) == ["44.99998", "44.999985", "44.99999"]
    assert f.format_ticks([0.0, 5000.0, 10000.0]) == ["0", "5000", "10000"]
    assert f.format_ticks([-2e-18, -1e-18, 0.0]) == ["\N{MINUS SIGN}2e\N{MINUS SIGN}18",
                                                     "\N{MINUS SIGN}1e\N{MINUS SIGN}18", "0"]
