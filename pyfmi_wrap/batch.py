"""Many bodies at once: the generated C core driven by one C loop over bodies and samples.

Each body has its own parameter record, derived constants and state (an ``eom_block`` of the
generated core), and its own constant inputs. The loop over bodies is split over threads
(OpenMP); every body runs exactly the operations ``Core.run`` runs, so the states are the same
doubles as N separate ``Core`` runs.
"""
from __future__ import annotations

import os

import numpy as np

from pyfmi_wrap.core import (CDEF, N_INPUTS, N_STATES, RUN_SOURCE, compile_library,
                             parameter_record)

BATCH_CDEF = """
void eom_batch_init(eom_block *b, long n, const double p[]);
void eom_batch_run(eom_block *b, long n, long samples, const double T[], const double u[],
                   double x[], int threads);
"""

# x: (samples, n, 15) states at each sample before its update, or NULL; the final states are
# always left in the blocks. Compiled after core.RUN_SOURCE (its includes, and the eom_run
# that core.CDEF declares).
BATCH_SOURCE = r"""
void eom_batch_init(eom_block *b, long n, const double p[])
{
    long i;
    for (i = 0; i < n; ++i) eom_block_init(b + i, p + i * EOM_N_PARAMETERS);
}
void eom_batch_run(eom_block *b, long n, long samples, const double T[], const double u[],
                   double x[], int threads)
{
    long i;
    #pragma omp parallel for schedule(dynamic, 16) num_threads(threads)
    for (i = 0; i < n; ++i) {
        long j;
        for (j = 0; j < samples; ++j) {
            if (x) memcpy(x + (j * n + i) * EOM_N_STATES, b[i].x, sizeof b[i].x);
            eom_block_update(b + i, u + i * EOM_N_INPUTS, T[j]);
        }
    }
}
"""


def library():
    """(ffi, lib) of the core with the batch loop (OpenMP over bodies)."""
    return compile_library("batch", RUN_SOURCE + BATCH_SOURCE, CDEF + BATCH_CDEF,
                           ("-fopenmp",))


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
        self.p = np.ascontiguousarray(records)
        self._blocks = self.ffi.new("eom_block[]", self.n)
        self.reset()

    def reset(self):
        self.lib.eom_batch_init(self._blocks, self.n, self.ffi.from_buffer("double[]", self.p))

    @property
    def states(self) -> np.ndarray:
        """(n, 15) current states."""
        return np.array([np.frombuffer(self.ffi.buffer(self._blocks[i].x), dtype=float)
                         for i in range(self.n)])

    def run(self, T, u=None, states=True, threads: int | None = None):
        """Advance every body by len(T) samples with its inputs held: u (7,) or (n, 7).

        Returns (len(T), n, 15) states before each sample's update (as Core.run), or None."""
        T = np.ascontiguousarray(np.atleast_1d(T), dtype=float)
        u = np.zeros(N_INPUTS) if u is None else u
        u = np.ascontiguousarray(np.broadcast_to(np.asarray(u, dtype=float),
                                                 (self.n, N_INPUTS)))
        x = np.empty((len(T), self.n, N_STATES)) if states else None
        buf = lambda a: self.ffi.from_buffer("double[]", a) if a is not None else self.ffi.NULL
        threads = threads or os.cpu_count() or 1
        self.lib.eom_batch_run(self._blocks, self.n, len(T), buf(T), buf(u), buf(x), threads)
        return x
