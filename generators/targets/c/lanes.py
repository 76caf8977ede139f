"""The update kernel over many bodies at once, structure of arrays, for the batch runner.

Every array element k of body i sits at ``a[k * stride + i]`` (the inputs and the records too),
and
each straight-line run of the kernel becomes one loop over the bodies that the compiler can
vectorise (``#pragma omp simd``). A local read only in the run that assigns it stays a scalar
of the lane loop; one that crosses a loop boundary lives in scratch, one slot per body. Loop
counts must be the same for every body: they are read from body 0. Vector lanes perform the
same IEEE operations as scalar code, so every body gets the doubles of eom_update. Selects
evaluate both arms (no side effects) and pick one by bit masks, and/or of comparisons print as
& and |, so no lane loop keeps a branch the vectoriser would have to if-convert; the kernel
can be rendered under several names to compile it for several instruction sets.
"""
from __future__ import annotations

from generators import ir
from generators.ir import Assign, Loop, Var
from generators.targets.c import CPrinter
from generators.targets.scopes import placements


class LanesPrinter(CPrinter):
    natives = dict(CPrinter.natives, min="eom_lanes_min", max="eom_lanes_max")

    def __init__(self, module, shared: set, masked: bool = False):
        super().__init__(module)
        self.masked = masked
        if masked:
            self.natives = dict(self.natives, min="eom_lanes_min_m", max="eom_lanes_max_m")
        self.shared = shared  # locals kept in scratch, one slot per body
        self.lane = "i"

    def var(self, name):
        base = super().var(name)
        return f"{base}[{self.lane}]" if name in self.shared else base

    def arg(self, array, ref):
        if array is not None and array.scalar:
            return ref.array
        return f"{ref.array}[{ref.index} * stride + {self.lane}]"

    def select(self, cond: str, a: str, b: str) -> str:
        # both arms as arguments: evaluated unconditionally (they have no side effects), then
        # chosen by bit masks (or, masked, by a conditional that becomes a masked blend), so
        # the lane loop has no control flow left to if-convert
        return f"eom_lanes_{'choose' if self.masked else 'select'}({cond}, {a}, {b})"

    def logic(self, op: str, args: list) -> str:
        # and/or of comparisons (0 or 1, no side effects) without short-circuit branches
        if op == "not":
            return f"!({args[0]})"
        return "(" + f" {'&' if op == 'and' else '|'} ".join(f"({a})" for a in args) + ")"

    def count(self, e) -> str:
        """A loop count, the same for every body: body 0's."""
        self.lane = "0"
        try:
            return self.expr(e, self._arrays)
        finally:
            self.lane = "i"


def _runs(body: list) -> list:
    """The body split into straight-line runs of assignments and single compound statements."""
    out, run = [], []
    for s in body:
        if isinstance(s, Assign):
            run.append(s)
            continue
        if not isinstance(s, Loop):
            raise TypeError(f"the lanes printer runs assignments and loops, not "
                            f"{type(s).__name__}")
        if run:
            out.append(run)
            run = []
        out.append(s)
    if run:
        out.append(run)
    return out


def render(module: ir.Module, name: str = "eom_update_lanes", preamble: bool = True,
           masked: bool = False) -> tuple:
    """(C source of the lanes kernel ``name``, number of scratch slots per body). preamble:
    include EOM_LANES_SCRATCH and the min/max helpers (once per translation unit; render
    the kernel again without them to compile it for another instruction set). masked: print
    selects, min and max as conditionals (for AVX-512, whose masked blends take them), else as
    bit masks (no control flow for the vectoriser to convert)."""
    k = module.kernel("update")
    # a local of one straight-line run stays a scalar of the lane loop; any other lives in
    # scratch, one slot per body
    shared = sorted(place.name for place in placements(k.body).values() if not place.one_run)
    p = LanesPrinter(module, set(shared), masked)
    arrays = {a.name: a for a in k.arrays}
    p._arrays = arrays
    lines = []

    def emit(block, level):
        pad = "    " * level
        for part in _runs(block):
            if isinstance(part, Loop):
                i = f"j{level}"
                lines.append(f"{pad}for (long {i} = 0; {i} < (long)({p.count(part.count)}); "
                             f"++{i}) {{")
                emit(part.body, level + 1)
                lines.append(pad + "}")
                continue
            scalars = sorted({s.target.name for s in part if isinstance(s.target, Var)}
                             - set(shared))
            lines.append(f"{pad}#pragma omp simd")
            lines.append(f"{pad}for (long i = 0; i < count; ++i) {{")
            for name in scalars:
                lines.append(f"{pad}    double {p.var(name)};")
            for s in part:
                lines.append(f"{pad}    {p.assign(p.target(s.target), p.expr(s.expr, arrays))}")
            lines.append(pad + "}")

    emit(k.body, 1)
    pointers = "\n".join(f"    double *{CPrinter.var(p, n)} = "
                         f"EOM_LANES_ALIGNED(scratch_ + {j} * pitch);"
                         for j, n in enumerate(shared))
    if ir.calls_in(k.body):
        raise ValueError("the lanes update calls functions; only natives are printed here")
    head = f"""
/* eom_update for count bodies, structure of arrays (generated by generators/targets/c/lanes.py):
   p, d, x, u, x_next hold element k of body i at [k * stride + i]; x_next may be x; scratch
   holds EOM_LANES_SCRATCH * EOM_LANES_PITCH(count) doubles, 64-byte aligned (each slot's row
   starts on a 64-byte boundary). Loop counts (substeps) are body 0's for all. */
#define EOM_LANES_SCRATCH {len(shared)}
#define EOM_LANES_PITCH(count) (((count) + 7) / 8 * 8)
#ifdef __GNUC__
#define EOM_LANES_ALIGNED(a) __builtin_assume_aligned(a, 64)
#else
#define EOM_LANES_ALIGNED(a) (a)
#endif
/* a select without control flow: the bits of a or of b, so the vectoriser needs neither
   masked loads nor to speculate an operation an earlier pass moved into a branch */
typedef char eom_lanes_double_is_64_bits[sizeof(double) == sizeof(unsigned long long) ? 1 : -1];
static inline double eom_lanes_select(int c, double a, double b)
{{
    union {{ double d; unsigned long long u; }} x, y;
    unsigned long long m = 0ULL - (unsigned long long)(c != 0);
    x.d = a;
    y.d = b;
    x.u = (x.u & m) | (y.u & ~m);
    return x.d;
}}
/* the same select as a conditional, for instruction sets with masked operations (AVX-512):
   it becomes one blend */
static inline double eom_lanes_choose(int c, double a, double b) {{ return c ? a : b; }}
static inline double eom_lanes_min(double a, double b) {{ return eom_lanes_select(a < b, a, b); }}
static inline double eom_lanes_max(double a, double b) {{ return eom_lanes_select(a > b, a, b); }}
static inline double eom_lanes_min_m(double a, double b) {{ return a < b ? a : b; }}
static inline double eom_lanes_max_m(double a, double b) {{ return a > b ? a : b; }}
""" if preamble else ""
    source = head + f"""
void {name}(long count, long stride, const double *p, const double *d, const double *x,
                      const double *u, double T, double *x_next, double *scratch_)
{{
    const long pitch = EOM_LANES_PITCH(count);
{pointers}
{chr(10).join(lines)}
}}
"""
    return source, len(shared)
