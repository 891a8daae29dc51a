"""What every sparse backend implements: the pattern it analyses, the engine interface, refinement.

An *engine* is one backend's state for one sparsity pattern: its symbolic analysis
(ordering, elimination tree, supernodes), done once when it is built, and the numeric
factor of the latest matrix, replaced by every :meth:`Engine.factor`. ``pivot_ratio`` —
each pivot over the diagonal entry it came from, per original DOF — is what
``Structure.solve``'s mechanism check reads: a DOF that nothing restrains has a pivot that
is zero up to round-off. For a Cholesky factor L Lᵀ the pivot is L_kk², for L D Lᵀ it is D_kk.

An engine signals a matrix it cannot factor because of the matrix (not positive definite,
singular) with :class:`SingularMatrixError`; any other exception is a failure of the backend
itself, which :class:`femurbook.fe.solve.Solver` answers with its fallback policy.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from ..errors import FactorisationError

#: a direct solve is refined with the same factor until ‖b − K x‖ ≤ REFINE_TOL·‖b‖ or the
#: residual stops halving (its round-off floor), at most REFINE_STEPS extra solves
REFINE_STEPS = 3
REFINE_TOL = 1e-13


class SingularMatrixError(FactorisationError):
    """The matrix itself cannot be factored: not positive definite, or exactly singular."""


def residual_floor(K, x: np.ndarray, b: np.ndarray) -> float:
    """Round-off level (same units as b) below which ‖b − K x‖ cannot be pushed in double
    precision: the bound γ_m·‖|K||x| + |b|‖ on the error of evaluating the residual itself,
    m = most non-zeros in a row, γ_m = m·ε/(1 − m·ε) (Higham, *Accuracy and Stability of
    Numerical Algorithms*, §3.5). It depends on x and K only, not on the CPU.

    What refinement promises: ‖b − K x‖ ≤ max(REFINE_TOL·‖b‖, residual_floor).
    """
    K = K if isinstance(K, sp.csr_matrix) else sp.csr_matrix(K)
    m = int(np.diff(K.indptr).max()) + 1 if K.nnz else 1
    eps = np.finfo(float).eps
    gamma = m * eps / (1 - m * eps)
    absK = sp.csr_matrix((np.abs(K.data), K.indices, K.indptr), shape=K.shape)  # |K|, K's index arrays shared
    return float(gamma * np.linalg.norm(absK @ np.abs(x) + np.abs(b)))


def refine(solve, K, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Iterative refinement of ``x`` for K x = b with an existing factor's ``solve``."""
    return refine_with_residual(solve, K, b, x)[0]


def refine_with_residual(solve, K, b: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, float]:
    """:func:`refine`, also returning ‖b − K x‖ of the x it returns (the norm it measured last)."""
    X, nr = refine_columns(lambda R: solve(np.ascontiguousarray(R[:, 0]))[:, None], K, b[:, None], x[:, None].copy())
    return X[:, 0], float(nr[0])


def refine_columns(solve_many, K, B: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Iterative refinement of the columns of X (n, c) for K X = B with an existing factor's
    ``solve_many``: the refinement rule, one definition for one load case and several.

    Each column is refined until ‖B_j − K X_j‖ ≤ REFINE_TOL·‖B_j‖, or until its residual stops
    halving (its round-off floor: the lower of the last two is kept), at most REFINE_STEPS
    extra solves; the columns still refining share one ``solve_many`` per step. Returns X and
    ‖B_j − K X_j‖ per column (the norms measured last)."""
    nb = _column_norms(B)
    R = B - K @ X
    nr = _column_norms(R)
    active = np.flatnonzero(~(nr <= REFINE_TOL * nb))
    for _ in range(REFINE_STEPS):
        if active.size == 0:
            break
        X_new = X[:, active] + solve_many(np.ascontiguousarray(R[:, active]))
        R_new = B[:, active] - K @ X_new
        nr_new = _column_norms(R_new)
        better = nr_new < 0.5 * nr[active]  # else at its round-off floor: stop, keeping the lower residual
        take = better | (nr_new < nr[active])
        X[:, active[take]] = X_new[:, take]
        R[:, active[better]] = R_new[:, better]
        nr[active[take]] = nr_new[take]
        active = active[better]
        active = active[~(nr[active] <= REFINE_TOL * nb[active])]
    return X, nr


def _column_norms(R: np.ndarray) -> np.ndarray:
    """‖R_j‖ per column. One column is measured as the vector it is (a dot product), several
    with one reduction over the rows: two roundings, each kept as it was for its own case."""
    if R.shape[1] == 1:
        return np.array([np.linalg.norm(R[:, 0])])
    return np.linalg.norm(R, axis=0)


def diagonal_slots(indptr: np.ndarray, indices: np.ndarray) -> np.ndarray | None:
    """Position in a CSR matrix's ``data`` of each row's diagonal entry, or None if some row
    has none stored (then ``K.diagonal()`` is needed); K.data[slots] is K's diagonal."""
    n = len(indptr) - 1
    row = np.repeat(np.arange(n), np.diff(indptr))
    slots = np.flatnonzero(indices == row)
    return slots if len(slots) == n else None


def diagonal(K: sp.csr_matrix, slots: np.ndarray | None) -> np.ndarray:
    """K's diagonal: from its ``diagonal_slots`` when known, else ``K.diagonal()``."""
    return K.diagonal() if slots is None else K.data[slots]


def canonical_csr(K) -> sp.csr_matrix:
    """K as CSR with sorted, summed indices (the form a pattern is compared in). A CSR matrix
    that knows it is canonical (the assembly marks K so) is returned as it is, unchecked."""
    if not isinstance(K, sp.csr_matrix):
        K = sp.csr_matrix(K)
    if K.has_sorted_indices and K.has_canonical_format:  # cached flags once known
        return K
    K = K.sorted_indices()  # a sorted copy: the caller's matrix is left as it was
    K.sum_duplicates()
    return K


class SparsityPattern:
    """The sparsity pattern of a symmetric CSR matrix and its lower triangle as CSC."""

    def __init__(self, K: sp.csr_matrix):
        self.n = K.shape[0]
        # a read-only pattern (an assembly's, shared by all its K) is referenced, any other copied
        self.indptr = K.indptr if not K.indptr.flags.writeable else K.indptr.copy()
        self.indices = K.indices if not K.indices.flags.writeable else K.indices.copy()
        row = np.repeat(np.arange(self.n), np.diff(K.indptr))
        # row j of a symmetric CSR matrix, columns ≥ j, is column j of its lower triangle
        lower = K.indices >= row
        counts = np.bincount(row[lower], minlength=self.n)
        del row
        #: positions in K.data of the lower triangle's entries, in CSC order
        self.lower_index = np.flatnonzero(lower).astype(np.int32 if len(lower) < 2**31 else np.int64)
        self.l_indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.diagonal_slots = diagonal_slots(self.indptr, self.indices)

    @property
    def l_indices(self) -> np.ndarray:
        """Row numbers (int64) of the lower triangle's entries, column by column (built when asked:
        a backend copies them into its own structure once)."""
        return self.indices[self.lower_index].astype(np.int64)

    def lower_values(self, K: sp.csr_matrix, out: np.ndarray | None = None) -> np.ndarray:
        """K's lower-triangle values in CSC order (into ``out`` when given: no temporary copy)."""
        return np.take(K.data, self.lower_index, out=out)

    def matches(self, K: sp.csr_matrix) -> bool:
        if K.indptr is self.indptr and K.indices is self.indices:
            return True  # the very arrays analysed, read-only
        return (
            K.shape[0] == self.n
            and K.indptr.shape == self.indptr.shape
            and K.indices.shape == self.indices.shape
            and np.array_equal(K.indptr, self.indptr)
            and np.array_equal(K.indices, self.indices)
        )


class Engine:
    """One backend's symbolic analysis of one pattern and the numeric factor of its latest matrix.

    Subclasses build the symbolic analysis in ``__init__(pattern)`` and implement
    ``_numeric(lower_values, diagonal)`` (setting ``pivot_ratio``) and ``solve(b)``.
    """

    name = "?"
    #: the factor's size and work where the backend reports them ({"factor_nnz", "gflop"})
    stats: dict = {}

    def __init__(self, pattern: SparsityPattern):
        self.pattern = pattern
        self.pivot_ratio = None
        self.factor_time = 0.0
        self.analysis_time = 0.0  # s, the symbolic analysis (set by the solver that built the engine)
        self.K = None  # the matrix last factored (refinement measures residuals against it)
        self.factorisations = 0  # numeric factorisations so far: names the factor a Factor holds

    def factor(self, K: sp.csr_matrix) -> None:
        """Numeric factorisation of K (same pattern), replacing the previous factor."""
        t = time.perf_counter()
        self.factorisations += 1  # before: a failed factorisation leaves no usable factor
        self.K = None
        self._numeric(self._lower_values(K), diagonal(K, self.pattern.diagonal_slots))
        self.K = K
        self.factor_time = time.perf_counter() - t

    def _lower_values(self, K: sp.csr_matrix) -> np.ndarray:
        """What ``_numeric`` gets as ``low``; a backend holding its own value array fills that."""
        return self.pattern.lower_values(K)

    def _numeric(self, low, diag) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def solve(self, b: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def solve_many(self, B: np.ndarray) -> np.ndarray:
        """X (n, c) for the right-hand sides B (n, c); a backend with a multi-RHS solve overrides it."""
        return np.column_stack([self.solve(np.ascontiguousarray(B[:, j])) for j in range(B.shape[1])])

    def release(self) -> None:
        """Free the factor's memory now (PARDISO holds it outside Python); a Factor of this
        engine then refuses to solve."""
        self.K = None
