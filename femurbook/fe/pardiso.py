"""Intel MKL PARDISO through ctypes: the fastest backend measured here (timings in ``benchmarks/``).

The ``mkl`` wheel (Intel Simplified Software License) is a default dependency on Linux and
Windows x86-64; its single library ``mkl_rt`` is loaded once and three entry points are
called directly (``pardiso``, ``pardiso_getdiag``), so no wrapper package is needed.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import glob
import os
import sys
from functools import lru_cache

import numpy as np

from .factor import Engine, SingularMatrixError, SparsityPattern


def _find_mkl_rt():
    """Path of MKL's single dynamic library, or None: ``FEMURBOOK_MKL_RT`` if set, else the ``mkl``
    wheel's (or a conda environment's) copy under the Python prefix, else the system's."""
    env = os.environ.get("FEMURBOOK_MKL_RT")
    if env:
        return env
    names = ("libmkl_rt.so*", "libmkl_rt*.dylib", "mkl_rt*.dll")
    for base in (sys.prefix, sys.base_prefix):
        for sub in ("lib", "Library/bin", "bin"):
            for pattern in names:
                hits = sorted(glob.glob(os.path.join(base, sub, pattern)), key=len)
                if hits:
                    return hits[0]
    return ctypes.util.find_library("mkl_rt")


@lru_cache(maxsize=1)
def _mkl():
    """MKL's library, loaded once per process and shared by every pardiso engine (not cached
    when it cannot be loaded: the error is raised again)."""
    path = _find_mkl_rt()
    if path is None:
        raise ImportError("MKL's mkl_rt library was not found (pip install mkl)")
    # conditional numerical reproducibility: without it MKL's results depend on how the
    # arrays happen to be aligned in memory (measured: a solve changed in its last digits
    # when gmsh had been imported first); with it the same inputs give the same bits
    os.environ.setdefault("MKL_CBWR", "AUTO")
    lib = ctypes.CDLL(path)
    i32, i64, vp = ctypes.POINTER(ctypes.c_int32), ctypes.POINTER(ctypes.c_int64), ctypes.c_void_p
    lib.pardiso.argtypes = [i64, i32, i32, i32, i32, i32, vp, i32, i32, vp, i32, i32, i32, vp, vp, i32]
    lib.pardiso.restype = None
    lib.pardiso_getdiag.argtypes = [i64, vp, vp, i32, i32]
    lib.pardiso_getdiag.restype = None
    return lib


def pardiso_available() -> bool:
    """Whether MKL's library loads here."""
    try:
        _mkl()
    except (ImportError, OSError, AttributeError):
        return False
    return True


#: PARDISO's error codes (its manual), for the messages
_PARDISO_ERRORS = {
    -1: "input inconsistent", -2: "not enough memory", -3: "reordering problem",
    -4: "zero pivot: the matrix is not positive definite", -5: "unclassified internal error",
    -6: "reordering failed", -7: "diagonal matrix is singular", -8: "32-bit integer overflow",
    -9: "not enough memory for out-of-core", -10: "error opening out-of-core files",
    -11: "read/write error with out-of-core files", -12: "wrong pardiso_64 call",
}
#: the codes that mean the matrix, not PARDISO, is at fault
SINGULAR_CODES = (-4, -7)


class PardisoEngine(Engine):
    """Intel MKL PARDISO (``mkl`` wheel, Intel Simplified Software License): supernodal
    Cholesky with METIS nested dissection, multi-threaded.  The symbolic analysis
    (phase 11) runs once per pattern; each re-sized matrix is a numeric factorisation
    (phase 22); solves are phase 33.  Called directly through ctypes: three entry points
    are all this needs, and the matrix is passed without copies or checks.
    """

    name = "pardiso"
    MTYPE = 2  # real symmetric positive definite

    def __init__(self, pattern: SparsityPattern):
        super().__init__(pattern)
        self.lib = _mkl()
        n = pattern.n
        if len(pattern.lower_index) >= 2**31:
            raise RuntimeError("pardiso: more than 2³¹ non-zeros")  # pragma: no cover
        # the lower triangle by columns (CSC) is the upper triangle by rows (CSR): what PARDISO reads
        self.ia = pattern.l_indptr.astype(np.int32)
        self.ja = pattern.indices[pattern.lower_index].astype(np.int32)
        self.a = np.zeros(len(self.ja))
        self.pt = np.zeros(64, dtype=np.int64)  # PARDISO's opaque handle
        iparm = np.zeros(64, dtype=np.int32)
        iparm[0] = 1  # these settings, not the defaults
        iparm[1] = 2  # METIS nested dissection
        iparm[4] = 2  # return the fill-reducing permutation in perm (the pivots come in its order)
        iparm[7] = 0  # no iterative refinement inside PARDISO: refine() does it against K
        iparm[9] = 13  # pivot perturbation (unused for SPD)
        iparm[23] = 0  # classic parallel factorisation: deterministic for a fixed thread count
        iparm[24] = 0  # sequential forward/backward solve: deterministic
        iparm[17] = -1  # report the non-zeros of the factor …
        iparm[18] = -1  # … and the GFlop of one factorisation (in MFlop)
        iparm[34] = 1  # zero-based indices
        iparm[55] = 1  # keep the factor's diagonal for pardiso_getdiag (the mechanism check)
        self.iparm = iparm
        self.n = n
        self.perm = np.zeros(n, dtype=np.int32)
        self._call(11)  # ordering and symbolic factorisation
        #: size of the factor (non-zeros of L) and work of one numeric factorisation (GFlop)
        self.stats = dict(factor_nnz=int(self.iparm[17]), gflop=float(self.iparm[18]) / 1e3)

    def _call(self, phase, b=None, x=None, nrhs=1):
        ct = ctypes
        i32 = ct.c_int32
        err = i32(0)
        self.lib.pardiso(
            self.pt.ctypes.data_as(ct.POINTER(ct.c_int64)), ct.byref(i32(1)), ct.byref(i32(1)),
            ct.byref(i32(self.MTYPE)), ct.byref(i32(phase)), ct.byref(i32(self.n)),
            self.a.ctypes.data, self.ia.ctypes.data_as(ct.POINTER(i32)), self.ja.ctypes.data_as(ct.POINTER(i32)),
            self.perm.ctypes.data_as(ct.POINTER(i32)), ct.byref(i32(nrhs)), self.iparm.ctypes.data_as(ct.POINTER(i32)), ct.byref(i32(0)),
            None if b is None else b.ctypes.data, None if x is None else x.ctypes.data, ct.byref(err),
        )
        if err.value:
            why = f"pardiso phase {phase}: {_PARDISO_ERRORS.get(err.value, err.value)}"
            if err.value in SINGULAR_CODES:  # the matrix, not the backend
                raise SingularMatrixError(f"the stiffness matrix is not positive definite ({why})")
            raise RuntimeError(why)

    def _lower_values(self, K):
        return self.pattern.lower_values(K, out=self.a)  # straight into the array PARDISO reads

    def _numeric(self, low, diag):  # low is self.a, filled by _lower_values
        self._call(22)
        df = np.zeros(self.n)  # pivots of the factor, in elimination order …
        da = np.zeros(self.n)  # … and the diagonal of the (scaled) matrix they came from
        err = ctypes.c_int32(0)
        self.lib.pardiso_getdiag(
            self.pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), df.ctypes.data, da.ctypes.data,
            ctypes.byref(ctypes.c_int32(1)), ctypes.byref(err),
        )
        if err.value:  # pragma: no cover
            raise RuntimeError(f"pardiso_getdiag: error {err.value}")
        ratio = np.empty(self.n)
        ratio[self.perm] = df / da  # position k eliminates DOF perm[k]
        self.pivot_ratio = ratio

    def solve(self, b):
        b = np.ascontiguousarray(b, dtype=float)  # PARDISO reads it in place (iparm[5] = 0: not overwritten)
        x = np.zeros_like(b)
        self._call(33, b, x)
        return x

    #: fewest columns for which one multi-RHS call beats single solves (benchmarks/results/multi_rhs.txt)
    MULTI_RHS_FROM = 3

    def solve_many(self, B):
        """All columns of B (n, c) in one phase-33 call (PARDISO reads them column after column);
        fewer than ``MULTI_RHS_FROM`` columns one by one."""
        if B.shape[1] < self.MULTI_RHS_FROM:
            return super().solve_many(B)
        B = np.asfortranarray(B, dtype=float)
        X = np.zeros_like(B, order="F")
        self._call(33, B, X, nrhs=B.shape[1])
        return X

    def release(self):
        """Release PARDISO's memory (symbolic analysis and factor) now; the engine is unusable after."""
        super().release()
        pt = getattr(self, "pt", None)  # None when __init__ failed before the handle existed
        if pt is not None and pt.any():
            try:
                self._call(-1)
            except Exception:  # pragma: no cover - nothing more to free
                pass
            self.pt[:] = 0

    def __del__(self):
        self.release()
