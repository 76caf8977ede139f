"""`pip install .` works: the wheel goes into a fresh venv (no system site-packages, its
dependencies installed by pip), and the installed commands, run from a folder outside the
repository, build and simulate with nothing but what the wheel carries, writing their builds
into the user's cache folder, never into site-packages.

The dependencies are pinned to the versions of the running environment (the ones the rest of
the suite is tested with); pip's cache makes a second run fast. Part of CI: never skipped.
"""
from __future__ import annotations

import csv
import math
import os
import re
import shutil
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOT_SOURCES = shutil.ignore_patterns(".git", "build", "__pycache__", "*.egg-info", "*.pyc",
                                     ".pytest_cache", ".hypothesis")
PACKAGES = ("generators", "pyfmi_wrap", "hdl_sim", "fmu_src")
DEPENDENCIES = ("numpy", "jinja2", "cffi", "fmpy", "defusedxml", "tqdm")
FMU = "EOM_6DOF_Simple_Variable_Mass_ECEF_Quaternion.fmu"

pytestmark = pytest.mark.slow


def _run(argv, cwd, env, timeout=600):
    done = subprocess.run([str(a) for a in argv], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert done.returncode == 0, f"{argv}:\n{done.stdout[-2000:]}\n{done.stderr[-4000:]}"
    return done


def _constraints(path: Path) -> Path:
    pins = []
    for name in DEPENDENCIES:
        try:
            pins.append(f"{name}=={metadata.version(name)}")
        except metadata.PackageNotFoundError:
            pass
    path.write_text("\n".join(pins) + "\n")
    return path


def _site_files(venv: Path) -> set:
    site = next(venv.glob("lib/python*/site-packages"))
    return {p.relative_to(site) for p in site.rglob("*")
            if "__pycache__" not in p.parts and p.suffix != ".pyc"}


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv folder, environment of its commands, a work folder outside the repository, the
    wheel)."""
    base = tmp_path_factory.mktemp("install")
    source = base / "source"
    shutil.copytree(ROOT, source, ignore=NOT_SOURCES)  # keeps the checkout free of build/lib
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "EOM6DOF_BUILD", "VIRTUAL_ENV", "PYTHONHOME")}
    # the user's own pip cache (XDG_CACHE_HOME, changed below, would move it): a rerun is fast
    pip_cache = env.get("PIP_CACHE_DIR") or str(
        Path(env.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "pip")
    env.update(XDG_CACHE_HOME=str(base / "cache"), PIP_CACHE_DIR=pip_cache,
               PIP_DISABLE_PIP_VERSION_CHECK="1")
    wheels = base / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", source, "--no-deps", "-q", "-w", wheels],
         base, env)
    wheel = next(wheels.glob("eom6dof-*.whl"))
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", venv], base, env)
    python = venv / "bin" / "python"
    _run([python, "-m", "pip", "install", "-q", "-c", _constraints(base / "pins.txt"), wheel],
         base, env)
    env["PATH"] = str(venv / "bin") + os.pathsep + env.get("PATH", "")
    work = base / "work"
    work.mkdir()
    return venv, env, work, wheel


def test_the_wheel_carries_every_file_the_commands_read(installed):
    """Every template and the FMU glue: what generate, fmu and testbench read as files."""
    wheel = installed[3]
    wanted = {p.relative_to(ROOT).as_posix() for folder in PACKAGES
              for p in (ROOT / folder).rglob("*")
              if p.is_file() and p.suffix in (".jinja", ".c", ".h", ".xml")}
    assert "fmu_src/fmi2Functions.c" in wanted and "hdl_sim/templates/eom_tb.v.jinja" in wanted
    with zipfile.ZipFile(wheel) as z:
        assert wanted <= set(z.namelist()), sorted(wanted - set(z.namelist()))


def test_installed_commands_run_outside_the_repository(installed):
    venv, env, work, _ = installed
    before = _site_files(venv)
    where = _run(["python", "-c", "import pyfmi_wrap, fmu_src; print(pyfmi_wrap.__file__)"],
                 work, env).stdout.strip()
    assert Path(where).resolve().is_relative_to(venv.resolve()), where
    assert not Path(where).resolve().is_relative_to(ROOT)

    version = _run(["eom6dof", "--version"], work, env).stdout.split()
    assert version == ["eom6dof", re.search(r'^version = "(.+)"', (ROOT / "pyproject.toml")
                                            .read_text(), re.MULTILINE).group(1)]

    # the FMU: a zip with its description, a binary and the sources
    _run(["eom6dof", "fmu", "--out", "fmu"], work, env)
    with zipfile.ZipFile(work / "fmu" / FMU) as z:
        members = z.namelist()
    assert "modelDescription.xml" in members
    assert "sources/fmi2Functions.c" in members
    assert any(m.startswith("binaries/linux64/") and m.endswith(".so") for m in members)

    # a simulation through the FMU backend
    _run(["eom6dof", "simulate", "--backend", "fmu", "--stop-time", "1", "--step", "0.1",
          "--out", "result.csv"], work, env)
    with open(work / "result.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) >= 10
    assert all(math.isfinite(float(v)) for row in rows for v in row.values())
    assert float(rows[-1]["time"]) == pytest.approx(1.0)
    assert abs(float(rows[-1]["LLA[1]"])) < 1e-6 and abs(float(rows[-1]["LLA[3]"])) < 10.0
    assert float(rows[-1]["Fuel"]) == 0.0

    # generated C that compiles
    _run(["eom6dof", "generate", "--target", "c", "--out", "c"], work, env)
    assert (work / "c" / "eom_core.c").stat().st_size > 10_000
    _run(["cc", "-std=c99", "-c", "eom_core.c", "-o", "eom_core.o"], work / "c", env)

    # builds and caches went to the user's cache folder, nothing into site-packages
    assert (Path(env["XDG_CACHE_HOME"]) / "eom6dof").is_dir()
    assert _site_files(venv) == before


def test_a_closed_stdout_ends_quietly(installed):
    """`eom6dof info | head -1`: the reader is gone before the command writes."""
    _, env, work, _ = installed
    proc = subprocess.Popen(["eom6dof", "info"], cwd=work, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=120) in (0, 141)
    assert "Traceback" not in err and "BrokenPipeError" not in err, err



def test_the_build_folder_is_chosen_in_order(monkeypatch, tmp_path):
    from generators import generate as g
    monkeypatch.delenv("EOM6DOF_BUILD", raising=False)
    assert g.build_folder() == ROOT / "build"  # a checkout
    monkeypatch.setenv("EOM6DOF_BUILD", str(tmp_path / "mine"))
    assert g.build_folder() == (tmp_path / "mine").resolve()
    monkeypatch.delenv("EOM6DOF_BUILD")
    monkeypatch.setattr(g, "ROOT", tmp_path / "site-packages")  # installed: no pyproject.toml
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert g.build_folder() == tmp_path / "xdg" / "eom6dof"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert g.build_folder() == Path.home() / ".cache" / "eom6dof"
    monkeypatch.setattr(sys, "platform", "darwin")
    assert g.build_folder() == Path.home() / "Library" / "Caches" / "eom6dof"
    monkeypatch.setattr(sys, "platform", "win32")
    monkeypatch.setenv("LOCALAPPDATA", str(tmp_path / "local"))
    assert g.build_folder() == tmp_path / "local" / "eom6dof"
