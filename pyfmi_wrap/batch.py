"""Many bodies at once: the generated update kernel over structure-of-arrays lanes.

Each body has its own parameter record, derived constants, state and constant inputs, stored
element-major (element k of body i at [k, i]) so that generators/targets/c/lanes.py's kernel
advances a chunk of bodies with vector instructions; chunks are split over threads (OpenMP).
Bodies that share substeps and sample_time run together (the loop counts are per chunk).
Vector lanes perform the scalar code's IEEE operations, so every body gets the doubles of a
separate ``Core`` run.
"""
from __future__ import annotations

import os
from functools import lru_cache

import numpy as np

from generators.pipeline import build_module
from generators.model.variables import PARAMETER_SCALARS, default_config
from generators.targets.c import lanes
from pyfmi_wrap.core import N_INPUTS, N_STATES, compile_library, parameter_record

CHUNK = 128  # bodies per vector chunk: scratch of a chunk stays in the L2 cache

BATCH_CDEF = """
#define EOM_N_DERIVED ...
void eom_prepare(const double p[], double d[]);
void eom_initialize(const double p[], const double d[], double x[]);
int eom_lanes_run(long n, const double p[], const double d[], double x[], const double u[],
                  long samples, const double T[], double xs[], int threads);
"""

# xs: (samples, n, 15) states at each sample before its update, or NULL.
DRIVER = r"""
#include <stdlib.h>
int eom_lanes_run(long n, const double p[], const double d[], double x[], const double u[],
                  long samples, const double T[], double xs[], int threads)
{
    long chunks = (n + %(chunk)d - 1) / %(chunk)d, c;
    int failed = 0;
    #pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (c = 0; c < chunks; ++c) {
        long c0 = c * %(chunk)d, m = n - c0 < %(chunk)d ? n - c0 : %(chunk)d, j, i;
        int k;
        double *scratch = malloc(sizeof(double) * (EOM_LANES_SCRATCH > 0 ? EOM_LANES_SCRATCH : 1) * m);
        if (!scratch) {
            failed = 1;
            continue;
        }
        for (j = 0; j < samples; ++j) {
            if (xs)
                for (i = 0; i < m; ++i)
                    for (k = 0; k < EOM_N_STATES; ++k)
                        xs[(j * n + c0 + i) * EOM_N_STATES + k] = x[k * n + c0 + i];
            eom_update_lanes(m, n, p + c0, d + c0, x + c0, u + c0, T[j], x + c0, scratch);
        }
        free(scratch);
    }
    return failed;
}
"""


@lru_cache(maxsize=None)
def library():
    """(ffi, lib) of the core with the lanes kernel and its driver."""
    kernel, _ = lanes.render(build_module(default_config(), folded=False))
    source = "#include <math.h>\n#include \"eom_core.h\"\n" + kernel + DRIVER % {"chunk": CHUNK}
    return compile_library("batch", source, BATCH_CDEF,
                           ("-fopenmp", "-O3", "-march=native", "-fno-math-errno"))


class Batch:
    """N bodies, one configuration each (a list of configs by variable name, or one config
    and n), started at their initial states."""

    def __init__(self, configs: list | dict | None = None, n: int | None = None):
        if configs is None or isinstance(configs, dict):
            if n is None or n < 1:
                raise ValueError("give a list of configs, or one config and n >= 1")
            records = np.tile(parameter_record(configs), (n, 1))
        else:
            if not configs:
                raise ValueError("a batch needs at least one config")
            records = np.array([parameter_record(c) for c in configs])
        self.ffi, self.lib = library()
        self.n = len(records)
        self.p = np.ascontiguousarray(records.T)  # (parameters, n)
        loop = [PARAMETER_SCALARS.index(n) for n in ("substeps", "sample_time")]
        keys = [tuple(r[loop]) for r in records]
        self.groups = [np.flatnonzero([k == key for k in keys]) for key in dict.fromkeys(keys)]
        self.reset()

    def reset(self):
        nd = self.lib.EOM_N_DERIVED
        self.d = np.empty((max(nd, 1), self.n))
        self.x = np.empty((N_STATES, self.n))
        for i in range(self.n):
            p, d, x = self.p[:, i].copy(), np.empty(max(nd, 1)), np.empty(N_STATES)
            self.lib.eom_prepare(self._buf(p), self._buf(d))
            self.lib.eom_initialize(self._buf(p), self._buf(d), self._buf(x))
            self.d[:, i], self.x[:, i] = d, x

    @property
    def states(self) -> np.ndarray:
        """(n, 15) current states."""
        return self.x.T.copy()

    def run(self, T, u=None, states=True, threads: int | None = None):
        """Advance every body by len(T) samples with its inputs held: u (7,) or (n, 7).

        Returns (len(T), n, 15) states before each sample's update (as Core.run), or None."""
        T = np.ascontiguousarray(np.atleast_1d(T), dtype=float)
        u = np.zeros(N_INPUTS) if u is None else u
        u = np.broadcast_to(np.asarray(u, dtype=float), (self.n, N_INPUTS)).T
        out = np.empty((len(T), self.n, N_STATES)) if states else None
        threads = threads or os.cpu_count() or 1
        for idx in self.groups:
            whole = len(idx) == self.n
            p, d, x, ug = (np.ascontiguousarray(a if whole else a[:, idx])
                           for a in (self.p, self.d, self.x, u))
            xs = np.empty((len(T), len(idx), N_STATES)) if states else None
            failed = self.lib.eom_lanes_run(len(idx), self._buf(p), self._buf(d), self._buf(x),
                                            self._buf(ug), len(T), self._buf(T),
                                            self._buf(xs), threads)
            if failed:
                raise MemoryError("the batch runner could not allocate its scratch memory")
            self.x[:, idx] = x
            if states:
                out[:, idx, :] = xs
        return out

    def _buf(self, a):
        return self.ffi.NULL if a is None else self.ffi.from_buffer("double[]", a)
