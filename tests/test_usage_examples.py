"""The examples of docs/generated-code.md, run against the generated code of every language:
they print the doubles the C core gives (through pyfmi_wrap.core, an independent driver)."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from generators.targets.java import JAVAC
from generators.targets.matlab import OCTAVE
from generators.targets.rust import RUSTFLAGS
from pyfmi_wrap.core import Core
from tests.support import built_harness

DOC = Path(__file__).parent.parent / "docs" / "generated-code.md"
BLOCKS = dict(re.findall(r"```(\w+)\n(.*?)```", DOC.read_text(), re.S))


def folder(target: str) -> Path:
    argv = built_harness(target, {})
    return Path(argv[-1]).parent if target in ("python", "javascript") else (
        Path(argv[argv.index("--path") + 1]) if target == "matlab" else
        Path(argv[argv.index("-cp") + 1]).parent if target == "java" else Path(argv[0]).parent)


def expected():
    core = Core({})
    u = np.zeros(7)
    u[2], u[6] = 9.8, -0.01
    for _ in range(100):
        core.update(u, 0.01)
    return core.outputs(u)[8], core.state[14]


def run(language: str, work: Path) -> list:
    code = BLOCKS[language]
    if language == "c":
        src = folder("c")
        (work / "example.c").write_text(code)
        subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-I", str(src), "-o", str(work / "ex"),
                        str(work / "example.c"), str(src / "eom_core.c"), "-lm"], check=True)
        argv = [str(work / "ex")]
    elif language == "cpp":
        src = folder("cpp")
        (work / "example.cpp").write_text(code)
        subprocess.run(["g++", "-std=c++17", "-Wall", "-Werror", "-I", str(src), "-o",
                        str(work / "ex"), str(work / "example.cpp"),
                        str(src / "eom6dof_block.cpp")], check=True)
        argv = [str(work / "ex")]
    elif language == "rust":
        src = folder("rust")
        (work / "example.rs").write_text(code)
        subprocess.run(["rustc", *RUSTFLAGS, "--extern",
                        f"eom6dof_block={src / 'libeom6dof_block.rlib'}", "-o", str(work / "ex"),
                        str(work / "example.rs")], check=True)
        argv = [str(work / "ex")]
    elif language == "java":
        classes = folder("java") / "classes"
        (work / "Example.java").write_text(code)
        subprocess.run(JAVAC + ["-cp", str(classes), "-d", str(work), str(work / "Example.java")],
                       check=True)
        argv = ["java", "-cp", f"{classes}:{work}", "Example"]
    elif language == "python":
        (work / "example.py").write_text(code)
        argv = [sys.executable, str(work / "example.py")]
        return subprocess.run(argv, check=True, capture_output=True, text=True,
                              cwd=folder("python"), env={"PYTHONPATH": str(folder("python"))}
                              ).stdout.split()
    elif language == "matlab":
        (work / "example.m").write_text(code)
        argv = OCTAVE + ["--path", str(folder("matlab")), str(work / "example.m")]
    else:
        src = folder("javascript")
        shutil.copy(src / "eom6dof_block.mjs", work / "eom6dof_block.mjs")
        (work / "example.mjs").write_text(code)
        argv = ["node", str(work / "example.mjs")]
    return subprocess.run(argv, check=True, capture_output=True, text=True,
                          timeout=300).stdout.split()


@pytest.mark.parametrize("language", ["c", "cpp", "rust", "java", "python", "matlab",
                                      "javascript"])
def test_the_example_prints_the_cores_doubles(language, tmp_path):
    altitude, mass = expected()
    printed = [float(v) for v in run(language, tmp_path)]
    assert printed == [altitude, mass], (language, printed)
    assert abs(mass - 0.99) < 1e-12 and altitude < 0.0  # 1 s of draining; pushed down
