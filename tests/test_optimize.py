"""The speed passes (generators/optimize.py, the sin/cos fusion) pass by pass, and the whole
optimised module against the unoptimised one: the passes do no algebra, so the doubles are
the same."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest

from generators import ir
from generators.ir import ArgRef, Assign, Call, Const, If, Loop, Select, Var
from generators.model.config import complete
from generators.pipeline import build_module, fuse_sin_cos
from generators.optimize import eliminate_common_subexpressions as cse
from generators.targets import c as c_target
from tests.scenarios import SOFTWARE_SCENARIOS
from tests.support import first_difference, read_outputs, write_stimulus

a, b, c = (ArgRef("x", k) for k in range(3))
y0, y1, y2 = (ArgRef("y", k) for k in range(3))


def run(body, x, outputs=3, functions=()):
    env = {"x": list(x), "y": [0.0] * outputs}
    ir.Evaluator(list(functions)).body(body, env)
    return env["y"]


def assigned(body):
    return [s.target.name for s in ir.walk_statements(body)
            if isinstance(s, Assign) and isinstance(s.target, Var)]


def test_a_repeated_subtree_is_computed_once():
    body = [Assign(y0, (a * b) + c), Assign(y1, (a * b) - c), Assign(y2, c - a * b)]
    out = cse(body, set())
    assert assigned(out) == ["common_1"]
    assert sum(1 for r in ir.walk_body(out) for n in ir.walk_expr(r)
               if isinstance(n, ir.BinOp) and n.op == "*") == 1
    assert run(out, [1.5, -2.25, 0.1]) == run(body, [1.5, -2.25, 0.1])


def test_operand_order_is_kept_apart():
    """a*b and b*a are different operations to this pass (no algebra)."""
    body = [Assign(y0, a * b), Assign(y1, b * a)]
    assert assigned(cse(body, set())) == []


def test_a_reassigned_local_is_a_new_value():
    t = Var("t")
    body = [Assign(t, a), Assign(y0, t * t), Assign(t, b), Assign(y1, t * t)]
    out = cse(body, {"t"})
    assert assigned(out) == ["t", "t"]
    assert run(out, [3.0, 5.0, 0.0]) == [9.0, 25.0, 0.0]


def test_a_subtree_under_a_branch_is_not_computed_unconditionally():
    body = [Assign(y0, Select(c > 0.0, a / b, Const(0.0))), Assign(y1, a / b)]
    out = cse(body, set())
    assert assigned(out) == []
    assert isinstance(out[0].expr, Select)
    assert run(out, [1.0, 0.0, -1.0]) == run(body, [1.0, 0.0, -1.0])


def test_a_loop_reuses_values_it_does_not_change_and_recomputes_those_it_does():
    s, k, t = Var("s"), Var("k"), Var("t")
    body = [Assign(k, a * b), Assign(s, Const(0.0)),
            Loop(Const(3.0), [Assign(s, s + a * b), Assign(t, s * s), Assign(y0, s * s)]),
            Assign(y1, s * s)]
    out = cse(body, {"s", "k", "t"})
    loop = next(st for st in out if isinstance(st, Loop))
    assert isinstance(loop.body[0].expr.right, Var) and loop.body[0].expr.right.name == "k"
    assert not (isinstance(out[-1].expr, Var) and out[-1].expr.name == "t")  # s changed after t
    assert run(out, [2.0, 3.0, 0.0]) == run(body, [2.0, 3.0, 0.0])


def test_an_if_is_a_barrier_with_both_arms_optimised():
    v = Var("v")
    body = [Assign(v, a * b),
            If(c > 0.0, [Assign(y0, (a + b) * (a + b))], [Assign(v, v + 1.0), Assign(y0, v)]),
            Assign(y1, v * 2.0)]
    out = cse(body, {"v"})
    assert isinstance(out[1], If) and assigned(out[1].then) == ["common_1"]
    for x in ([1.0, 2.0, 1.0], [1.0, 2.0, -1.0]):
        assert run(out, x) == run(body, x)


def test_copies_are_propagated():
    u, w = Var("u"), Var("w")
    body = [Assign(u, a + b), Assign(w, u), Assign(y0, w * c)]
    out = cse(body, {"u", "w"})
    assert assigned(out) == ["u"]
    assert run(out, [1.0, 2.0, 3.0]) == [9.0, 0.0, 0.0]


def test_sin_and_cos_of_one_angle_share_a_reduction():
    m = build_module(complete({})[0], optimize=False)
    functions = {f.name: f for f in m.functions}
    s, co = Var("s"), Var("co")
    body = [Assign(co, Call("cos", (a,))), Assign(s, Call("sin", (a,))),
            Assign(y0, s), Assign(y1, co)]
    fused = fuse_sin_cos(body)
    assert not ir.calls_in(fused)
    assert ir.count_ops(fused, functions)["flops"] < ir.count_ops(body, functions)["flops"]
    for x in (0.3, -2.5, 1e4, 1.5707963267948966):
        assert run(fused, [x, 0, 0]) == run(body, [x, 0, 0], functions=m.functions)
    other = [Assign(s, Call("sin", (a,))), Assign(co, Call("cos", (b,)))]
    assert fuse_sin_cos(other) == other


def _harness(module, folder):
    folder.mkdir()
    for name, text in c_target.render(module).items():
        (folder / name).write_text(text)
    return c_target.TARGET.build(folder)


@pytest.mark.parametrize("scenario", SOFTWARE_SCENARIOS, ids=lambda s: s.name)
def test_optimised_and_unoptimised_modules_give_identical_doubles(scenario, tmp_path):
    config = complete(scenario.config)[0]
    stimulus = write_stimulus(tmp_path / "stimulus.txt", scenario.rows())
    got = {}
    for optimize in (False, True):
        argv = _harness(build_module(config, optimize=optimize), tmp_path / str(optimize))
        out = tmp_path / f"out-{optimize}.txt"
        subprocess.run(argv + [str(stimulus), str(out)], check=True, timeout=300)
        got[optimize] = read_outputs(out)
    assert np.array_equal(got[True], got[False]), first_difference(got[True], got[False])
