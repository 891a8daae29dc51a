"""The open-source sparse backends: SciPy's SuperLU, CHOLMOD (from cvxopt) and feral.

Each is an :class:`~femurbook.fe.factor.Engine`: symbolic analysis once per pattern, a
numeric factorisation per matrix, pivot ratios for the mechanism check. PARDISO (MKL,
through ctypes) is in :mod:`femurbook.fe.pardiso`. How fast each one is on the femur is
measured in ``benchmarks/`` (results in ``benchmarks/results/``), not written here.
"""
from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .factor import Engine, SingularMatrixError, SparsityPattern


def has_module(name: str) -> bool:
    """Whether ``name`` imports (False also for a broken binary wheel)."""
    try:
        __import__(name)
    except Exception:  # ImportError, or a broken binary wheel
        return False
    return True


class SuperLUEngine(Engine):
    """Sparse LU of a symmetric matrix without pivoting (SuperLU, symmetric mode, minimum-degree
    ordering on K + Kᵀ): always there, slowest; no symbolic analysis is kept."""

    name = "superlu"

    def factor(self, K) -> None:
        t = time.perf_counter()
        self.factorisations += 1
        self.K = None
        K = sp.csc_matrix(K)
        try:
            self.lu = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                options=dict(SymmetricMode=True))
        except RuntimeError as e:  # "Factor is exactly singular"
            raise SingularMatrixError(f"the stiffness matrix is singular (SuperLU: {e})") from None
        # original DOF k sits at position perm_c[k] of the factor
        self.pivot_ratio = self.lu.U.diagonal()[self.lu.perm_c] / K.diagonal()
        self.K = K  # refinement against the matrix as SuperLU saw it (CSC)
        self.factor_time = time.perf_counter() - t

    def solve(self, b):
        return self.lu.solve(b)


class CholmodEngine(Engine):
    """CHOLMOD's supernodal Cholesky as bundled in the ``cvxopt`` wheel (GPL-3.0: optional),
    with a METIS ordering from feral when feral is installed."""

    name = "cholmod"

    def __init__(self, pattern: SparsityPattern):
        super().__init__(pattern)
        import cvxopt
        import cvxopt.cholmod as cholmod

        self.cvxopt, self.cholmod = cvxopt, cholmod
        n = pattern.n
        col = np.repeat(np.arange(n), np.diff(pattern.l_indptr))
        ones = np.ones(len(pattern.l_indices))
        self.A = cvxopt.spmatrix(ones, pattern.l_indices, col, (n, n))
        if not (np.array_equal(np.asarray(self.A.CCS[0]).ravel(), pattern.l_indptr)
                and np.array_equal(np.asarray(self.A.CCS[1]).ravel(), pattern.l_indices)):
            raise RuntimeError("cvxopt reordered the sparsity pattern")  # pragma: no cover
        perm = metis_order(pattern)
        with self._options():
            if perm is None:  # CHOLMOD's own ordering (AMD in the cvxopt wheel)
                self.F = cholmod.symbolic(self.A, uplo="L")
            else:
                self.F = cholmod.symbolic(self.A, p=cvxopt.matrix(perm), uplo="L")

    #: CHOLMOD's options for this engine's calls: always supernodal (L Lᵀ), postordered
    OPTIONS = (("supernodal", 2), ("postorder", True))

    @contextmanager
    def _options(self):
        """:data:`OPTIONS` in cvxopt's global ``cholmod.options`` for one call; the caller's
        settings restored after it (another user of cvxopt in the process is left alone)."""
        options, missing = self.cholmod.options, object()
        saved = {k: options.get(k, missing) for k, _ in self.OPTIONS}
        options.update(self.OPTIONS)
        try:
            yield
        finally:
            for k, v in saved.items():
                if v is missing:
                    options.pop(k, None)
                else:
                    options[k] = v

    def _numeric(self, low, diag):
        self.A.V = self.cvxopt.matrix(low)
        try:
            with self._options():
                self.cholmod.numeric(self.A, self.F)
        except ArithmeticError as e:  # not positive definite
            raise SingularMatrixError(f"the stiffness matrix is not positive definite (CHOLMOD: {e})") from None
        d = np.asarray(self.cholmod.diag(self.F)).ravel()  # diagonal of L, factor order
        # apply Pᵀ to bring the pivots back to the original DOF order
        p = self.cvxopt.matrix(d**2)
        self.cholmod.solve(self.F, p, sys=8)
        self.pivot_ratio = np.asarray(p).ravel() / diag

    def solve(self, b):
        x = self.cvxopt.matrix(np.asarray(b, dtype=float).copy())
        self.cholmod.solve(self.F, x)
        return np.asarray(x).ravel().copy()


class FeralEngine(Engine):
    """feral-solver's supernodal multifrontal LDLᵀ (pure Rust, MIT), METIS ordering: the fast
    path where MKL has no wheel. The symbolic analysis lives in its ``Solver``."""

    name = "feral"
    ordering = "metis"

    def __init__(self, pattern: SparsityPattern):
        super().__init__(pattern)
        import feral

        self.feral = feral
        n = pattern.n
        col = np.repeat(np.arange(n), np.diff(pattern.l_indptr))
        self.A = feral.CscMatrix.from_triplet(n, pattern.l_indices, col, np.ones(len(col)))
        same = np.array_equal(np.asarray(self.A.indptr()), pattern.l_indptr) and np.array_equal(
            np.asarray(self.A.row_idx()), pattern.l_indices
        )
        if not same:
            raise RuntimeError("feral reordered the sparsity pattern")  # pragma: no cover
        self.solver = feral.Solver(ordering=self.ordering)
        self.first = True

    def _numeric(self, low, diag):
        self.A.set_values(np.ascontiguousarray(low))
        status, inertia = (self.solver.factor if self.first else self.solver.refactor)(self.A)
        self.first = False
        if int(status) != 0 or inertia.n_neg or inertia.n_zero:
            raise SingularMatrixError(f"the stiffness matrix is not positive definite (feral: {inertia})")
        F = self.solver.factors()
        d, e = (np.asarray(v, dtype=float) for v in F.d_blocks())
        piv = d.copy()
        for k in np.flatnonzero(e[:-1] != 0):  # 2×2 pivot blocks (k, k+1): pivots of their own Cholesky
            if d[k] > 0:
                piv[k + 1] = d[k + 1] - e[k] ** 2 / d[k]
            else:
                piv[k] = d[k] - e[k] ** 2 / d[k + 1]
        s = np.asarray(F.scaling)  # L D Lᵀ = P (S K S) Pᵀ; position k holds DOF perm[k]
        perm = np.asarray(F.perm)
        ratio = np.empty(len(piv))
        ratio[perm] = piv / (s[perm] ** 2 * diag[perm])
        self.pivot_ratio = ratio
        del F

    def solve(self, b):
        return np.asarray(self.solver.solve(np.ascontiguousarray(b, dtype=float)))


def metis_order(pattern: SparsityPattern):
    """A nested-dissection (METIS) fill-reducing ordering from feral, or None without feral.

    The cvxopt wheel's CHOLMOD has no METIS; on the femur this ordering roughly halves
    the work of each numeric factorisation compared with CHOLMOD's AMD.
    """
    if not has_module("feral"):
        return None
    import feral

    n = pattern.n
    col = np.repeat(np.arange(n), np.diff(pattern.l_indptr))
    A = feral.CscMatrix.from_triplet(n, pattern.l_indices, col, np.ones(len(col)))
    try:
        return np.asarray(feral.analyze(A, ordering="metis").perm, dtype=np.int64)
    except Exception:  # pragma: no cover - any failure: fall back to CHOLMOD's ordering
        return None
