"""The JavaScript target beyond the equivalence tests: Node's version, tsc's strict check of its
JSDoc types, and the Block's refusal of a wrong input."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.support import built_harness

ROOT = Path(__file__).parent.parent
TSC = ROOT / "build" / "npm" / "node_modules" / ".bin" / "tsc"


def _folder() -> Path:
    return Path(built_harness("javascript", {})[-1]).parent


def test_node_is_18_or_newer():
    node = shutil.which("node")
    assert node, "node is not installed (.ci/setup installs Debian's nodejs)"
    major = int(subprocess.run([node, "--version"], capture_output=True, text=True,
                               check=True).stdout.strip().lstrip("v").split(".")[0])
    assert major >= 18


def test_tsc_strict_finds_no_error():
    if not TSC.exists():
        if os.environ.get("CI"):
            pytest.fail(f"{TSC} is missing (.ci/setup installs typescript with npm)")
        pytest.skip("typescript is not installed (bash .ci/setup)")
    folder = _folder()
    run = subprocess.run([str(TSC), "--allowJs", "--checkJs", "--strict", "--noEmit",
                          "--target", "es2022", "--module", "nodenext", "--moduleResolution",
                          "nodenext", "--types", "node", "--typeRoots",
                          str(TSC.parent.parent / "@types"),
                          str(folder / "eom6dof_block.mjs"), str(folder / "harness.mjs")],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr


def test_the_block_refuses_a_wrong_number_of_inputs():
    script = ("import { Block, N_OUTPUTS } from './eom6dof_block.mjs';\n"
              "const b = new Block();\n"
              "console.log(b.outputs([0, 0, 0, 0, 0, 0, 0]).length === N_OUTPUTS);\n"
              "try { b.update([1, 2, 3], 0.01); } catch (e) { console.log(e.name, e.message); }\n")
    run = subprocess.run(["node", "--input-type=module", "-e", script], cwd=_folder(),
                         capture_output=True, text=True, check=True)
    assert run.stdout.splitlines() == [
        "true", "RangeError u must hold the 7 inputs F1 F2 F3 M1 M2 M3 m_dot, got 3 values"]
