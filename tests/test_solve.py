"""The solver backends: same answers as SuperLU, small residuals, working mechanism check.

Every backend installed here is compared with the reference (SciPy's SuperLU) on small
models built with ``Structure``; backends that are not installed are skipped.
"""
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial import ConvexHull

from femurbook import Structure
from femurbook.fe import solve as fsolve
from femurbook.errors import FactorisationError, FemurbookError, MechanismError
from femurbook.fe.factor import SingularMatrixError
from femurbook.method.network import knn_bars

sys.path.insert(0, str(Path(__file__).parent))  # for _toy_femur

INSTALLED = fsolve.available_backends()
FAST = [b for b in fsolve.BACKENDS if b != "superlu"]


def backend_param(names):
    return [
        pytest.param(b, marks=pytest.mark.skipif(b not in INSTALLED, reason=f"{b} not installed")) for b in names
    ]


def ball_model(n=400, n_surface=120, shells=True, seed=0):
    """Random nodes in a unit-ish ball (mm), 16-NN bars, a convex-hull cortex; base fixed, top loaded."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n_surface, 3))
    surf = 20.0 * d / np.linalg.norm(d, axis=1)[:, None]
    q = rng.uniform(-1, 1, size=(4 * n, 3))
    inner = 19.0 * q[np.linalg.norm(q, axis=1) < 0.95][: n - n_surface]
    X = np.vstack([surf, inner])
    s = Structure(X)
    bars = knn_bars(X, 16)
    s.add_bars(bars, area=rng.uniform(0.01, 3.0, len(bars)))
    if shells:
        tri = ConvexHull(surf).simplices
        s.add_shells(tri, rng.uniform(0.1, 2.0, len(tri)))
    s.fix(np.flatnonzero(X[:, 2] < -15.0), "all")
    top = np.flatnonzero(X[:, 2] > 15.0)
    s.add_load(top, rng.normal(size=(len(top), 3)) * 100.0)
    return s


def relative_residual(K, u, f):
    return np.linalg.norm(K @ u - f) / np.linalg.norm(f)


def promised(K, u, f):
    """What refinement promises for ‖K u − f‖/‖f‖: REFINE_TOL, or the round-off floor of
    evaluating the residual when that is higher (ill-conditioned K; see solve.residual_floor)."""
    return max(fsolve.REFINE_TOL, fsolve.residual_floor(K, u, f) / np.linalg.norm(f))


def test_superlu_always_available_and_last():
    assert "superlu" in INSTALLED
    assert fsolve.BACKENDS[-1] == "superlu"
    assert INSTALLED == [b for b in fsolve.BACKENDS if b in INSTALLED]


@pytest.mark.parametrize("shells", [False, True])
@pytest.mark.parametrize("backend", backend_param(FAST))
def test_backend_matches_superlu(backend, shells):
    s = ball_model(shells=shells)
    K = s.stiffness()
    f = np.random.default_rng(3).normal(size=K.shape[0])
    u_ref = fsolve.factorize(K, "superlu").solve(f)
    u = fsolve.factorize(K, backend).solve(f)
    assert np.linalg.norm(u - u_ref) <= 1e-8 * np.linalg.norm(u_ref)
    assert relative_residual(K, u, f) <= promised(K, u, f)
    # through Structure: displacements, strains and reactions
    s.solver = "superlu"
    r_ref = s.solve()
    s.solver = backend
    r = s.solve()
    assert r.residual <= r.residual_bound
    for a, b in [(r.displacement, r_ref.displacement), (r.bar_strain, r_ref.bar_strain),
                 (r.reactions, r_ref.reactions)]:
        assert np.linalg.norm(a - b) <= 1e-8 * np.linalg.norm(b)


@pytest.mark.parametrize("backend", backend_param(FAST))
def test_resizing_reuses_pattern_and_stays_exact(backend):
    """Same pattern, new sizes: one symbolic analysis, and each new matrix gets its own solution."""
    s = ball_model()
    solver = fsolve.Solver(backend)
    rng = np.random.default_rng(5)
    factors = []
    for _ in range(3):
        s.set_bar_area(rng.uniform(1e-6, 10.0, len(s.bars)))
        s.set_shell_thickness(rng.uniform(0.1, 10.0, len(s.shells)))
        K = s.stiffness()
        f = rng.normal(size=K.shape[0])
        F = solver.factorize(K)
        u = F.solve(f)
        assert relative_residual(K, u, f) <= promised(K, u, f)
        assert np.linalg.norm(u - fsolve.factorize(K, "superlu").solve(f)) <= 1e-8 * np.linalg.norm(u)
        factors.append((F, K, f))
    assert solver.symbolic_analyses == 1
    # a replaced factor refuses to solve (its memory went to the next factorisation) …
    with pytest.raises(FactorisationError, match="replaced"):
        factors[0][0].solve(factors[0][2])
    # … while a factor of its own (fsolve.factorize) stays valid as long as it is kept
    own = [(fsolve.factorize(K, backend), K, f) for _, K, f in factors[:2]]
    for F, K, f in own:
        u = F.solve(f)
        assert relative_residual(K, u, f) <= promised(K, u, f)
    solver.clear()  # frees the analysis and the factor: the latest factor refuses too
    with pytest.raises(FactorisationError, match="replaced"):
        factors[-1][0].solve(factors[-1][2])


def test_release_frees_the_factor_and_the_pattern_and_the_next_solve_rebuilds_them():
    """``Structure.release`` (what ``femurbook run`` calls before its output): the factor and K's
    pattern go, and the next solve builds them again with the same answer, bit for bit, and the
    timings of the rebuild (pattern, analysis) recorded again."""
    s = ball_model(seed=3)
    first = s.solve()
    assert first.timings["pattern"] > 0 and first.timings["analysis"] > 0
    second = s.solve()
    assert second.timings["pattern"] == 0 and second.timings["analysis"] == 0
    s.release()
    assert s._assembly is None and s.solver.engine is None
    again = s.solve()
    np.testing.assert_array_equal(again.displacement, first.displacement)
    np.testing.assert_array_equal(again.bar_strain, first.bar_strain)
    assert again.timings["pattern"] > 0 and again.timings["analysis"] > 0
    assert s.solver.symbolic_analyses == 2


@pytest.mark.parametrize("backend", backend_param(FAST))
def test_two_structures_keep_their_own_analyses(backend):
    """Two structures solved in turn: each keeps its own symbolic analysis (one each, however
    often they alternate), and each solve equals a fresh solve of the same matrix."""
    a, b = ball_model(seed=0), ball_model(n=300, n_surface=100, seed=1)
    a.solver = b.solver = backend  # a solver of its own each
    rng = np.random.default_rng(7)
    for _ in range(3):
        for s in (a, b):
            s.set_bar_area(rng.uniform(0.01, 3.0, len(s.bars)))
            r = s.solve()
            fresh = Structure(s.nodes, solver=backend)
            fresh.add_bars(s.bars, s.bar_area)
            fresh.add_shells(s.shells, s.shell_thickness)
            fresh.fix(np.flatnonzero(s.supports[:, 0]), "all")
            fresh.add_load(np.arange(s.n_nodes), s.loads[:, :3])
            r0 = fresh.solve()
            assert fresh.solver.symbolic_analyses == 1
            assert np.linalg.norm(r.displacement - r0.displacement) <= 1e-12 * np.linalg.norm(r0.displacement)
    assert a.solver.symbolic_analyses == 1 and b.solver.symbolic_analyses == 1
    import copy

    c = copy.deepcopy(a)  # a copy gets a solver of its own, without the analysis
    assert c.solver is not a.solver and c.solver.engine is None
    u_c, u_a = c.solve().displacement, a.solve().displacement
    assert np.linalg.norm(u_c - u_a) <= 1e-12 * np.linalg.norm(u_a)
    # a solver given explicitly is shared: the second pattern replaces the first analysis
    shared = fsolve.Solver(backend)
    a.solver = b.solver = shared
    a.solve(), b.solve(), a.solve()
    assert shared.symbolic_analyses == 3


@pytest.mark.parametrize("backend", backend_param(FAST))
def test_backend_failure_falls_back_once_with_a_warning(backend, monkeypatch):
    """A backend that fails (here: a simulated library failure) is left for the next one with one
    warning naming it and why; the same solver does not try it again."""

    class Broken(fsolve._ENGINES[backend]):
        def _numeric(self, low, diag):
            raise RuntimeError("simulated library failure")

    monkeypatch.setitem(fsolve._ENGINES, backend, Broken)
    s = ball_model()
    s.solver = backend
    with pytest.warns(RuntimeWarning, match=f"solver backend '{backend}' failed .*simulated library failure.*using") as w:
        r = s.solve()
    assert len([x for x in w if "failed" in str(x.message)]) == 1
    assert s.solver.engine.name != backend and backend in s.solver.failed
    ref = Structure(s.nodes, solver="superlu")
    ref.add_bars(s.bars, s.bar_area)
    ref.add_shells(s.shells, s.shell_thickness)
    ref.fix(np.flatnonzero(s.supports[:, 0]), "all")
    ref.add_load(np.arange(s.n_nodes), s.loads[:, :3])
    r_ref = ref.solve()
    assert np.linalg.norm(r.displacement - r_ref.displacement) <= 1e-8 * np.linalg.norm(r_ref.displacement)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no second warning
        s.set_bar_area(s.bar_area * 2.0)
        s.solve()


@pytest.mark.parametrize("backend", backend_param(fsolve.BACKENDS))
def test_singular_matrix_raises_factorisation_error(backend):
    """An exactly singular matrix (two DOFs that move together freely) is named, whatever the backend."""
    K = sp.csr_matrix(np.array([[2.0, -2.0, 0.0], [-2.0, 2.0, 0.0], [0.0, 0.0, 1.0]]))
    with pytest.raises(SingularMatrixError, match="the stiffness matrix is singular"):
        fsolve.factorize(K, backend)


def weak_pair_matrix(n=200, i=57, j=133, delta=1e-13, seed=0):
    """SPD matrix: a chain over all DOFs but i and j, plus the pair (i, j) on its own, dependent up to ``delta``.

    Whichever of i and j is eliminated second gets the pivot a_ii·delta (or a_jj·delta/(1+delta)):
    a pivot ratio of about ``delta`` at i or j, and ratios near 1 everywhere else.
    """
    rng = np.random.default_rng(seed)
    others = np.delete(np.arange(n), [i, j])
    m = len(others)
    A = sp.diags([-np.ones(m - 1), 4.0 + rng.uniform(0, 1, m), -np.ones(m - 1)], [-1, 0, 1]).toarray()
    K = np.zeros((n, n))
    K[np.ix_(others, others)] = A
    a, b = 3.0, 2.0
    K[i, i], K[i, j], K[j, i], K[j, j] = a, b, b, b * b / a * (1.0 + delta)
    return sp.csr_matrix(K)


@pytest.mark.parametrize("backend", backend_param(fsolve.BACKENDS))
def test_pivot_ratio_locates_the_weak_dof(backend):
    K = weak_pair_matrix()
    r = fsolve.factorize(K, backend).pivot_ratio
    assert r.shape == (K.shape[0],)
    weak = int(np.argmin(r))
    assert weak in (57, 133)
    assert r[weak] < 1e-10
    assert np.delete(r, [57, 133]).min() > 0.5
    assert fsolve.factorize(weak_pair_matrix(delta=1.0), backend).pivot_ratio.min() > 0.1


def square_linkage(diagonal_area=None):
    """A plane square of four bars (a mechanism: it shears), optionally braced by one diagonal."""
    s = Structure(np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]]))
    s.add_bars([[0, 1], [1, 2], [2, 3], [3, 0]], area=10.0, E=200000.0)
    if diagonal_area is not None:
        s.add_bars([[0, 2]], area=diagonal_area, E=200000.0)
    s.fix([0], "all")
    s.fix([1], "y")
    s.add_load([2], [1000.0, 0.0])
    return s


@pytest.mark.parametrize("backend", backend_param(fsolve.BACKENDS))
def test_mechanism_check_with_each_backend(backend):
    s = square_linkage()
    s.solver = backend
    with pytest.raises(MechanismError, match="mechanism"):
        s.solve()
    # braced by a diagonal of negligible area: positive definite, but a pivot is tiny
    s = square_linkage(diagonal_area=1e-14)
    s.solver = backend
    with pytest.raises(MechanismError, match="mechanism"):
        s.solve()
    # properly braced: solves, and the diagonal carries the shear (P·√2 in tension)
    s = square_linkage(diagonal_area=10.0)
    s.solver = backend
    r = s.solve()
    assert r.residual <= r.residual_bound
    assert r.bar_force[4] == pytest.approx(1000.0 * np.sqrt(2.0), rel=1e-9)


def test_default_backend_from_environment(monkeypatch):
    monkeypatch.setenv("FEMURBOOK_SOLVER", "superlu")
    assert fsolve.default_backend() == "superlu"
    monkeypatch.setenv("FEMURBOOK_SOLVER", "auto")
    assert fsolve.default_backend() == INSTALLED[0]
    monkeypatch.setenv("FEMURBOOK_SOLVER", "nonsense")
    with pytest.raises(FemurbookError, match="unknown solver backend 'nonsense'"):
        fsolve.default_backend()
    with pytest.raises(FemurbookError, match="unknown solver backend 'nonsense'"):
        fsolve.factorize(sp.identity(3, format="csr"), "nonsense")
    with pytest.raises(FemurbookError, match="unknown solver backend 'nonsense'"):
        Structure(np.zeros((2, 3)), solver="nonsense")


def test_solve_spd_on_identity_like():
    K = sp.diags([1.0, 2.0, 4.0], format="csr")
    for b in INSTALLED:
        assert np.allclose(fsolve.solve_spd(K, np.array([1.0, 2.0, 4.0]), b), 1.0, rtol=1e-12)


@pytest.mark.parametrize("backend", backend_param(FAST))
def test_adaptation_same_sections_as_superlu(backend):
    """The fast path gives the same converged sections as the reference path (toy femur)."""
    from _toy_femur import ToyFemur

    from femurbook.method.adaptation import adapt
    from femurbook.method.mechanostat import PAPER

    runs = {}
    for name in ("superlu", backend):
        s = ToyFemur().structure()
        s.solver = name
        runs[name] = adapt(s, PAPER.replace(max_iterations=15), progress=False)
    ref, fast = runs["superlu"], runs[backend]
    assert fast.iterations == ref.iterations
    assert np.array_equal(fast.bar_sections[-1], ref.bar_sections[-1])
    assert np.array_equal(fast.shell_sections[-1], ref.shell_sections[-1])


_SOLVE_AND_HASH = """
import sys, hashlib
sys.path.insert(0, {tests!r})
if {gmsh_first}:
    from femurbook.femur.meshing import load_gmsh
    gmsh = load_gmsh()
import numpy as np
from femurbook.fe import solve as fsolve
from test_solve import ball_model
s = ball_model()
rng = np.random.default_rng(5)
s.set_bar_area(rng.uniform(1e-6, 10.0, len(s.bars)))
K = s.stiffness()
u = fsolve.factorize(K, {backend!r}).solve(rng.normal(size=K.shape[0]))
print(hashlib.sha256(u.tobytes()).hexdigest())
"""


@pytest.mark.parametrize("backend", backend_param(FAST))
def test_same_bits_whatever_was_loaded_before(backend):
    """Deterministic to the last bit, also when other native libraries (gmsh) were loaded first."""
    import subprocess

    tests = str(Path(__file__).parent)
    out = []
    for gmsh_first in (False, True, False):
        code = _SOLVE_AND_HASH.format(tests=tests, gmsh_first=gmsh_first, backend=backend)
        out.append(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
    assert out[0] == out[1] == out[2] and len(out[0].strip()) == 64


@pytest.fixture(scope="module")
def coarse_femur():
    from femurbook.femur.model import build_model

    return build_model(edge=14.0)


@pytest.mark.parametrize("backend", backend_param(FAST))
def test_coarse_femur_same_converged_sections_as_superlu(backend, coarse_femur):
    """The real femur (coarse mesh), adapted to convergence: every state identical to the reference path."""
    from femurbook.method.adaptation import adapt
    from femurbook.method.mechanostat import PAPER

    runs = {}
    for name in ("superlu", backend):
        s = coarse_femur.structure()
        s.solver = name
        runs[name] = adapt(s, PAPER, coarse_femur.bar_radius, coarse_femur.shell_thickness, progress=False)
        h = runs[name].history
        assert np.all(h["residual"] <= h["residual_bound"]), name
    ref, fast = runs["superlu"], runs[backend]
    assert ref.converged and fast.iterations == ref.iterations
    np.testing.assert_array_equal(fast.bar_sections, ref.bar_sections)
    np.testing.assert_array_equal(fast.shell_sections, ref.shell_sections)
    rel = np.abs(fast.bar_strain - ref.bar_strain).max() / np.abs(ref.bar_strain).max()
    assert rel <= 1e-8


@pytest.mark.parametrize("backend", backend_param(FAST))
def test_factor_stats(backend):
    """PARDISO reports its factor's size (at least the lower triangle of K) and work; others report nothing."""
    s = ball_model()
    s.solver = backend
    s.solve()
    st = s.solver.stats
    if backend == "pardiso":
        K = s.stiffness()
        assert st["factor_nnz"] >= (K.nnz + K.shape[0]) // 2 and st["gflop"] > 0
    else:
        assert st == {}


@pytest.mark.parametrize("backend", backend_param(fsolve.BACKENDS))
def test_reported_residual_is_the_solution_s_own(backend):
    """``Result.residual`` is refinement's last measure ‖f − K u‖/‖f‖ of the u it returns:
    equal to that quantity evaluated afresh, and within the promise."""
    s = ball_model(n=300, n_surface=90)
    s.solver = backend
    r = s.solve()
    K = s.stiffness()
    idx = s.free_dof_index()
    has = idx >= 0
    u = np.zeros(K.shape[0])
    u[idx[has]] = np.column_stack([r.displacement, r.rotation])[has]
    f = np.zeros(K.shape[0])
    f[idx[has]] = s.loads[has]
    assert r.residual == pytest.approx(relative_residual(K, u, f), rel=1e-12, abs=0)
    assert r.residual <= r.residual_bound
    factor = fsolve.factorize(K, backend)
    x, nr = factor.solve_with_residual(f)
    np.testing.assert_array_equal(x, factor.solve(f))
    assert nr == np.linalg.norm(f - K @ x)


def test_assembled_k_is_canonical_without_checks_and_its_diagonal_known():
    """The assembled K is marked canonical (``canonical_csr`` returns it unchanged), its diagonal
    slots give ``K.diagonal()``; a matrix with unsorted or repeated entries still gets a sorted,
    summed copy and the caller's matrix is left as it was."""
    from femurbook.fe import factor

    s = ball_model(n=200, n_surface=60)
    K = s.stiffness()
    assert factor.canonical_csr(K) is K
    asm = s._assembly_data()
    np.testing.assert_array_equal(factor.diagonal(K, asm.diagonal), K.diagonal())
    np.testing.assert_array_equal(factor.diagonal(K, factor.SparsityPattern(K).diagonal_slots), K.diagonal())
    M = sp.csr_matrix((np.array([1.0, 2.0, 3.0, 4.0]), np.array([1, 0, 0, 1]), np.array([0, 2, 4])), shape=(2, 2))
    before = M.indices.copy()
    C = factor.canonical_csr(M)
    np.testing.assert_array_equal(C.toarray(), [[2.0, 1.0], [3.0, 4.0]])
    np.testing.assert_array_equal(M.indices, before)
    D = sp.csr_matrix((np.array([1.0, 2.0, 3.0]), np.array([0, 0, 1]), np.array([0, 2, 3])), shape=(2, 2))
    np.testing.assert_array_equal(factor.canonical_csr(D).toarray(), [[3.0, 0.0], [0.0, 3.0]])
    assert factor.diagonal_slots(np.array([0, 1, 1]), np.array([0])) is None  # row 1 stores no diagonal


@pytest.mark.parametrize("backend", backend_param(fsolve.BACKENDS))
def test_several_right_hand_sides_at_once(backend):
    """``Factor.solve_many``: every column solved and refined as a single solve would be (to
    round-off), its residual the column's own, a zero column giving zero; one case through
    ``solve_cases`` stays the structure's own solve bit for bit."""
    s = ball_model(n=300, n_surface=90)
    s.solver = backend
    K = s.stiffness()
    rng = np.random.default_rng(4)
    B = rng.normal(size=(K.shape[0], 4)) * 100.0
    B[:, 2] = 0.0
    factor = fsolve.factorize(K, backend)
    X, nr = factor.solve_many(B)
    for j in range(4):
        x = factor.solve(B[:, j])
        # both within the refinement's promise: they differ by at most about cond(K) × that
        np.testing.assert_allclose(X[:, j], x, rtol=0, atol=1e-8 * max(np.abs(x).max(), 1e-300))
        assert nr[j] == pytest.approx(np.linalg.norm(B[:, j] - K @ X[:, j]), rel=1e-12, abs=0)
        if j != 2:
            assert nr[j] / np.linalg.norm(B[:, j]) <= promised(K, X[:, j], B[:, j])
    assert not X[:, 2].any() and nr[2] == 0.0
    loads = np.zeros((3, s.n_nodes, 6))
    loads[:, :, :3] = s.loads[None, :, :3] * np.array([1.0, -0.5, 2.0])[:, None, None]
    rs = s.solve_cases(loads)
    one = s.solve_cases(loads[:1])[0]
    assert np.array_equal(one.displacement, s.solve().displacement)
    for r, k in zip(rs, (1.0, -0.5, 2.0)):
        np.testing.assert_allclose(r.displacement, k * one.displacement, rtol=0,
                                   atol=1e-8 * np.abs(one.displacement).max() * abs(k))
        assert r.residual <= r.residual_bound
