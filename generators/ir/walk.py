"""The one walker: every pass and printer visits expressions and statements through these.

A statement is visited through its ``parts()`` (its expressions and nested bodies) and rebuilt
with ``with_parts``; an expression through ``kids()`` / ``with_kids``. An object that is not an
IR node raises TypeError: no kind falls through as another.
"""
from __future__ import annotations

from typing import Callable, Iterable

from generators.ir.nodes import NATIVE, ArgRef, Assign, Call, Expr, Loop, Stmt, Var


def children(e: Expr) -> tuple:
    if not isinstance(e, Expr):
        raise TypeError(f"not an IR expression: {e!r}")
    return e.kids()


def rebuild(e: Expr, kids) -> Expr:
    return e.with_kids(kids)


def parts(s) -> tuple:
    """(expressions, bodies) of a statement."""
    if not isinstance(s, Stmt):
        raise TypeError(f"not an IR statement: {s!r}")
    return s.parts()


def map_expr(e: Expr, fn: Callable[[Expr], Expr | None], memo=None) -> Expr:
    """Rewrite bottom-up; fn returns a replacement node or None to keep the rebuilt one."""
    memo = {} if memo is None else memo
    hit = memo.get(id(e))
    if hit is not None:
        return hit[1]
    kids = children(e)
    new_kids = [map_expr(k, fn, memo) for k in kids]
    node = e if all(a is b for a, b in zip(kids, new_kids)) else rebuild(e, new_kids)
    out = fn(node)
    out = node if out is None else out
    memo[id(e)] = (e, out)
    return out


def map_statements(body: list, fn: Callable[[Stmt, tuple, tuple], list | Stmt | None]) -> list:
    """Rebuild a body bottom-up: fn(s, exprs, bodies) sees a statement with its bodies already
    rewritten and returns a replacement (a statement or a list of them) or None to keep it."""
    out = []
    for s in body:
        exprs, bodies = parts(s)
        new_bodies = tuple(map_statements(b, fn) for b in bodies)
        node = s if all(a is b for a, b in zip(bodies, new_bodies)) else \
            s.with_parts(exprs, new_bodies)
        got = fn(node, exprs, new_bodies)
        if got is None:
            out.append(node)
        elif isinstance(got, Stmt):
            out.append(got)
        else:
            out.extend(got)
    return out


def map_blocks(body: list, fn: Callable[[list], list]) -> list:
    """fn(block) -> new block, for the body and every nested body (nested ones first): for
    rewrites that look at neighbouring statements."""
    def inner(s):
        exprs, bodies = parts(s)
        return s.with_parts(exprs, tuple(map_blocks(b, fn) for b in bodies)) if bodies else s
    return fn([inner(s) for s in body])


def map_body(body: list, fn: Callable[[Expr], Expr | None], memo=None) -> list:
    """Every expression of a body rewritten by map_expr(fn), one memo for the whole body."""
    memo = {} if memo is None else memo
    return map_statements(body, lambda s, exprs, bodies: s.with_parts(
        tuple(map_expr(e, fn, memo) for e in exprs), bodies))


def walk_statements(body: list) -> Iterable[Stmt]:
    """Every statement of a body, nested ones after the statement that holds them."""
    for s in body:
        yield s
        for b in parts(s)[1]:
            yield from walk_statements(b)


def walk_body(body: list) -> Iterable[Expr]:
    """Every expression root of a body, nested bodies included."""
    for s in walk_statements(body):
        yield from parts(s)[0]


def walk_expr(e: Expr, seen=None) -> Iterable[Expr]:
    seen = set() if seen is None else seen
    stack = [e]
    while stack:
        n = stack.pop()
        if id(n) in seen:
            continue
        seen.add(id(n))
        yield n
        stack.extend(children(n))


def vars_read(e: Expr) -> set:
    return {n.name for n in walk_expr(e) if isinstance(n, Var)}


def slot(target) -> object:
    """What an assignment writes: a local's name or (array, index)."""
    return target.name if isinstance(target, Var) else (target.array, target.index)


def assigned_slots(body: list) -> set:
    return {slot(s.target) for s in walk_statements(body) if isinstance(s, Assign)}


def calls_in(body: list, result: Expr | None = None) -> set:
    """Names of the module Functions a body (and a function's result) calls."""
    names, seen = set(), set()
    roots = list(walk_body(body)) + ([result] if result is not None else [])
    for r in roots:
        for n in walk_expr(r, seen):
            if isinstance(n, Call) and n.func not in NATIVE:
                names.add(n.func)
    return names


def natives_in(roots: Iterable[Expr]) -> set:
    used, seen = set(), set()
    for r in roots:
        for n in walk_expr(r, seen):
            if isinstance(n, Call) and n.func in NATIVE:
                used.add(n.func)
    return used


def arrays_read(body: list) -> set:
    seen, names = set(), set()
    for r in walk_body(body):
        for n in walk_expr(r, seen):
            if isinstance(n, ArgRef):
                names.add(n.array)
    return names


def assignment_counts(body: list) -> dict:
    """How many assignments each local has in body, nested bodies included (each once)."""
    counts: dict = {}
    for s in walk_statements(body):
        if isinstance(s, Assign) and isinstance(s.target, Var):
            counts[s.target.name] = counts.get(s.target.name, 0) + 1
    return counts


def locals_of(body: list) -> list:
    """Local names in first-assignment order."""
    return list(dict.fromkeys(s.target.name for s in walk_statements(body)
                              if isinstance(s, Assign) and isinstance(s.target, Var)))


def loop_depth(body: list) -> int:
    """How deeply loops nest in a body (the loop counters a printer declares)."""
    deepest = 0
    for s in body:
        inner = max([loop_depth(b) for b in parts(s)[1]], default=0)
        deepest = max(deepest, inner + (1 if isinstance(s, Loop) else 0))
    return deepest
