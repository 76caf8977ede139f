"""JavaScript target: one ES module (Node 18+, browsers) with the kernels and a class Block,
typed with JSDoc so that ``tsc --checkJs --strict`` checks it, and a Node harness.

JavaScript numbers are IEEE doubles and every operation is rounded as written, so with the
IR's own elementary functions the module computes the C target's doubles.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from generators.targets.printer import Printer, environment, header_lines, layout, wrap_comment
from generators.targets.target import Target

TEMPLATES = Path(__file__).parent / "templates"
# words of JavaScript that the shared reserved list does not hold
JS_RESERVED = frozenset("arguments await debugger eval export infinity typeof undefined "
                        "with".split())


class JavaScriptPrinter(Printer):
    comparison = dict(Printer.comparison, **{"==": "===", "!=": "!=="})
    natives = {"sqrt": "Math.sqrt", "abs": "Math.abs", "min": "eom_min", "max": "eom_max"}

    def var(self, name: str) -> str:
        name = super().var(name)
        return name + "_v" if name.lower() in JS_RESERVED else name

    def loop_open(self, count: str, depth: int) -> str:
        i, n = f"i{depth}", f"n{depth}"  # the count is evaluated once, as the IR says
        return f"for (let {i} = 0, {n} = {count}; {i} < {n}; ++{i}) {{"


def render(module) -> dict:
    if not module.folded:
        raise ValueError("the javascript target exports folded parameters only")
    p = JavaScriptPrinter(module)
    env = environment(TEMPLATES)
    ctx = dict(module=module, p=p, header=wrap_comment(header_lines(module, TARGET), "// "),
               natives=p.natives_used(), sizes=module.interface.sizes, layout=layout(module),
               names={k: module.interface.scalars(g) for k, g in layout(module).items()})
    return {name: env.get_template(name + ".jinja").render(**ctx)
            for name in ("eom6dof_block.mjs", "harness.mjs")}


def harness(folder: Path) -> list:
    node = shutil.which("node")
    if node is None:
        raise OSError("node (Node.js 18 or newer) is not installed")
    subprocess.run([node, "--check", str(Path(folder) / "eom6dof_block.mjs")], check=True,
                   capture_output=True, text=True)
    return [node, str(Path(folder) / "harness.mjs")]


TARGET = Target(
    "javascript", "JavaScript (ES2020 module, Node 18+)", "software",
    "JavaScript numbers are IEEE doubles rounded as written (no FMA, no extended precision); "
    "nothing to set.", "eom6dof_block.mjs (functions and class Block), harness.mjs", render,
    harness)
