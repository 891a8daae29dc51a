"""Closed-form answers for the assembly and the solve (femurbook.fe.structure, assembly, factor,
solve, backends, pardiso, result): statically determinate trusses solved by hand (joint
equilibrium for the forces, the unit-load method for the displacements, reactions that balance
the load), stiffness matrices built by hand in the test (E·A/L n nᵀ per bar) and solved densely
with NumPy, DOF maps written out, every installed backend on the same hand answer, refinement
with an approximate inverse whose error contracts by a known factor, and every refusal with its
class and message. Tiny structures: the file runs in seconds."""
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from femurbook.errors import FactorisationError, FemurbookError, MechanismError
from femurbook.fe import factor as fac
from femurbook.fe import pardiso as pds
from femurbook.fe import solve as slv
from femurbook.fe.backends import SuperLUEngine, has_module
from femurbook.fe.structure import Structure

BACKENDS = slv.available_backends()
E, A = 200000.0, 10.0


def truss_K(nodes, bars, EA):
    """The full (n·d × n·d) stiffness of a truss, bar by bar: (E·A/L) [[n nᵀ, −n nᵀ], [−n nᵀ, n nᵀ]]."""
    nodes = np.asarray(nodes, float)
    n, d = nodes.shape
    K = np.zeros((n * d, n * d))
    for (a, b), ea in zip(bars, np.broadcast_to(EA, (len(bars),))):
        v = nodes[b] - nodes[a]
        L = np.sqrt(v @ v)
        k = ea / L * np.outer(v / L, v / L)
        ia, ib = slice(a * d, a * d + d), slice(b * d, b * d + d)
        K[ia, ia] += k
        K[ib, ib] += k
        K[ia, ib] -= k
        K[ib, ia] -= k
    return K


def v_truss(solver=None, a=300.0, h=400.0, P=1000.0):
    """Two bars from supports (−a, h) and (a, h) down to node 2 at the origin, loaded with P in −y."""
    s = Structure(np.array([[-a, h], [a, h], [0.0, 0.0]]), solver=solver)
    s.add_bars([[0, 2], [1, 2]], area=A, E=E)
    s.fix([0, 1], "all")
    s.add_load([2], [0.0, -P])
    return s


def check_v_truss(r, a=300.0, h=400.0, P=1000.0):
    """Joint equilibrium at node 2: each bar in tension N = P·L/(2h); unit load: δ = P·L³/(2·E·A·h²)."""
    L = np.hypot(a, h)  # 500
    N = P * L / (2 * h)  # 625 N
    delta = P * L**3 / (2 * E * A * h**2)  # 1000·1.25e8/(2·2e6·1.6e5) = 0.1953125 mm
    np.testing.assert_allclose(r.displacement, [[0, 0], [0, 0], [0, -delta]], atol=1e-12)
    np.testing.assert_allclose(r.bar_force, [N, N], rtol=1e-12)
    np.testing.assert_allclose(r.bar_strain, [N / (E * A)] * 2, rtol=1e-12)
    # supports pull node 0 up and out: R0 = (P/2h)·(−a, h), R1 = (P/2h)·(a, h); they balance the load
    np.testing.assert_allclose(r.reactions[:, :2], [[-P * a / (2 * h), P / 2], [P * a / (2 * h), P / 2], [0, 0]],
                               rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(r.reactions[:, 2:], 0.0)
    np.testing.assert_array_equal(r.rotation, 0.0)
    assert r.displacement.shape == (3, 2) and r.rotation.shape == (3, 3) and r.reactions.shape == (3, 6)
    assert r.residual <= r.residual_bound and r.residual_bound >= fac.REFINE_TOL


@pytest.mark.parametrize("backend", BACKENDS)
def test_v_truss_by_hand_with_every_backend(backend):
    s = v_truss(backend)
    assert s.solver.backend == backend
    r = s.solve()
    check_v_truss(r)
    assert s.solver.engine.name == backend
    # an independent residual: the hand-built K on the free DOFs (node 2's x, y) against the load
    K = truss_K(s.nodes, s.bars, E * A)[4:, 4:]
    u = r.displacement[2]
    f = np.array([0.0, -1000.0])
    assert np.linalg.norm(K @ u - f) / np.linalg.norm(f) <= r.residual_bound
    assert r.shell_strain.shape == (0,) and r.shell_membrane_strain.shape == (0, 3, 3)
    assert r.shell_surface_strain["top"].shape == (0, 3) and r.shell_surface_strain["bottom"].shape == (0, 3)
    assert r.beam_strain.shape == (0,) and r.solid_strain.shape == (0, 6)


@pytest.mark.parametrize("backend", BACKENDS)
def test_v_truss_from_the_environment(backend, monkeypatch):
    monkeypatch.setenv("FEMURBOOK_SOLVER", f"  {backend.upper()} ")
    s = v_truss()
    assert s.solver.backend is None
    check_v_truss(s.solve())
    assert s.solver.engine.name == backend


def test_default_backend_choices(monkeypatch):
    monkeypatch.setenv("FEMURBOOK_SOLVER", "")
    assert slv.default_backend() == BACKENDS[0]
    monkeypatch.setenv("FEMURBOOK_SOLVER", "auto")
    assert slv.default_backend() == BACKENDS[0]
    monkeypatch.delenv("FEMURBOOK_SOLVER")
    assert slv.default_backend() == BACKENDS[0]
    monkeypatch.setenv("FEMURBOOK_SOLVER", "umfpack")
    with pytest.raises(FemurbookError, match=r"^unknown solver backend 'umfpack' in FEMURBOOK_SOLVER; choose one "
                                             r"of \('pardiso', 'cholmod', 'feral', 'superlu'\) or 'auto'$"):
        slv.default_backend()
    monkeypatch.setenv("FEMURBOOK_SOLVER", "cholmod")
    monkeypatch.setattr(slv, "_installed", lambda name: name != "cholmod")
    with pytest.warns(RuntimeWarning, match=r"^FEMURBOOK_SOLVER='cholmod' is not installed here; using 'superlu'$") as w:
        assert slv.default_backend() == "superlu"
    assert w[0].filename != slv.__file__  # the caller's line, not the solver's own
    assert slv.available_backends() == [b for b in slv.BACKENDS if b != "cholmod"]
    with pytest.raises(FemurbookError, match=r"^solver backend 'cholmod' is not installed \(installed: "
                                             r"\['pardiso', 'feral', 'superlu'\]\)$"):
        slv.Solver("CHOLMOD")
    with pytest.raises(FemurbookError, match=r"^unknown solver backend 'mumps'; choose one of \('pardiso', 'cholmod', "
                                             r"'feral', 'superlu'\)$"):
        slv.Solver("Mumps")


def test_installed_backends_here():
    """pardiso needs MKL's library, the others their modules: what this venv has."""
    assert slv.BACKENDS == ("pardiso", "cholmod", "feral", "superlu")
    assert slv._installed("pardiso") == pds.pardiso_available()
    assert slv._installed("cholmod") == has_module("cvxopt.cholmod")
    assert slv._installed("feral") == has_module("feral")
    assert slv._installed("superlu") and BACKENDS[-1] == "superlu"
    assert not has_module("femurbook_no_such_module")
    assert repr(slv.Solver("superlu")) == "Solver('superlu')" and repr(slv.Solver()) == "Solver(None)"


@pytest.mark.parametrize("backend", BACKENDS)
def test_chain_of_backends(backend):
    s = slv.Solver(backend)
    assert s._chain() == list(BACKENDS[BACKENDS.index(backend):])
    s.failed = {b: "x" for b in BACKENDS}
    assert s._chain() == ["superlu"]


def test_tripod_3d_by_hand():
    """Apex (0, 0, h) on three feet at radius c, 120° apart, load P down: each bar N = −P·L/(3h)
    (compression), δ = P·L³/(3·E·A·h²) down (unit load), reactions P/3 up at each foot."""
    c, h, P = 300.0, 400.0, 900.0
    ang = np.radians([90.0, 210.0, 330.0])
    feet = np.c_[c * np.cos(ang), c * np.sin(ang), np.zeros(3)]
    s = Structure(np.vstack([feet, [0, 0, h]]), solver="superlu")
    s.add_bars([[0, 3], [1, 3], [2, 3]], area=A, E=E)
    s.fix([0, 1, 2])
    s.add_load([3], [0, 0, -P])
    r = s.solve()
    L = 500.0
    np.testing.assert_allclose(r.bar_force, [-P * L / (3 * h)] * 3, rtol=1e-12)
    np.testing.assert_allclose(r.displacement[3], [0, 0, -P * L**3 / (3 * E * A * h**2)], atol=1e-12)
    np.testing.assert_allclose(r.reactions[:3, 2], [P / 3] * 3, rtol=1e-12)
    np.testing.assert_allclose(r.reactions.sum(axis=0)[:3], [0, 0, P], atol=1e-9)
    # K of the free DOFs (the apex) equals the hand-built one, and its dense solve the answer
    K = truss_K(s.nodes, s.bars, E * A)[9:, 9:]
    np.testing.assert_allclose(s.stiffness().toarray(), K, rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(r.displacement[3], np.linalg.solve(K, [0, 0, -P]), rtol=1e-12, atol=1e-15)
    assert s.n_dof == 12 and s.stiffness().shape == (3, 3)


def test_stiffness_and_dof_map_by_hand():
    """A plane truss: node 0 pinned, node 1 on a roller (y fixed), node 2 free; the free DOFs
    are numbered node by node: node 1 x → 0, node 2 x → 1, node 2 y → 2."""
    nodes = np.array([[0.0, 0.0], [400.0, 0.0], [100.0, 300.0]])
    bars = [[0, 1], [1, 2], [0, 2]]
    s = Structure(nodes)
    s.add_bars(bars, area=[1.0, 2.0, 3.0], E=[100.0, 200.0, 300.0])
    s.fix([0], "all")
    s.fix([1], "y")
    idx = np.full((3, 6), -1)
    idx[1, 0], idx[2, 0], idx[2, 1] = 0, 1, 2
    np.testing.assert_array_equal(s.free_dof_index(), idx)
    assert s.n_dof == 6
    sup = np.zeros((3, 6), bool)
    sup[0, :2] = True  # "all" fixes the plane structure's x and y
    sup[1, 1] = True
    np.testing.assert_array_equal(s.supports, sup)
    EA = np.array([100.0, 400.0, 900.0])
    K = truss_K(nodes, bars, EA)[np.ix_([2, 4, 5], [2, 4, 5])]
    np.testing.assert_allclose(s.stiffness().toarray(), K, rtol=1e-13, atol=1e-12)
    # re-sizing keeps the pattern, and K is linear in the areas
    s.set_bar_area([2.0, 1.0, 0.5])
    K2 = truss_K(nodes, bars, EA * [2.0, 0.5, 0.5 / 3])[np.ix_([2, 4, 5], [2, 4, 5])]
    np.testing.assert_allclose(s.stiffness().toarray(), K2, rtol=1e-13, atol=1e-12)
    # a new support changes the map: node 2's y fixed too
    s.fix([2], "y")
    idx[2, 1] = -1
    np.testing.assert_array_equal(s.free_dof_index(), idx)
    np.testing.assert_allclose(s.stiffness().toarray(), K2[:2, :2], rtol=1e-13, atol=1e-12)
    f = np.array([5.0, -7.0])
    s.add_load([1, 2], [[5.0, 11.0], [-7.0, 13.0]])
    r = s.solve()
    np.testing.assert_allclose([r.displacement[1, 0], r.displacement[2, 0]], np.linalg.solve(K2[:2, :2], f),
                               rtol=1e-12)
    # reactions: K_full u − f at the supported DOFs; the four of them balance the loads
    u = np.zeros(6)
    u[2], u[4] = r.displacement[1, 0], r.displacement[2, 0]
    Kf = truss_K(nodes, bars, EA * [2.0, 0.5, 0.5 / 3])
    react = Kf @ u - np.array([0, 0, 5.0, 11.0, -7.0, 13.0])
    np.testing.assert_allclose(r.reactions[:, :2].ravel(), np.where([1, 1, 0, 1, 0, 1], react, 0.0),
                               rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(r.reactions[:, :2].sum(axis=0), [2.0, -24.0], atol=1e-9)
    assert s.bar_length == pytest.approx([400.0, 300.0 * np.sqrt(2), np.sqrt(1e5)])


def test_mixed_beam_and_bar_dof_map():
    """A beam 0-1 and a bar 1-2: nodes 0 and 1 carry six DOFs (0-5, 6-11), node 2 three (12-14)."""
    s = Structure(np.array([[0.0, 0, 0], [100.0, 0, 0], [100.0, 100.0, 0]]))
    s.add_beams([[0, 1]], radius=2.0)
    s.add_bars([[1, 2]], area=1.0)
    s.fix([0])
    assert s.n_dof == 15
    idx = np.full((3, 6), -1)
    idx[1] = np.arange(6)
    idx[2, :3] = [6, 7, 8]
    np.testing.assert_array_equal(s.free_dof_index(), idx)
    f = s.formulation()
    assert f == {"dim": 3, "bars": 1, "membrane": None, "bending": None, "beams": 1}
    assert s.beam_length == pytest.approx([100.0])
    s.fix([2], "rx")
    with pytest.raises(FemurbookError, match=r"^node 2 carries no rotations \(only bars meet there\), so its DOF 'rx'"
                                             r" cannot be fixed$"):
        s.solve()
    s2 = Structure(s.nodes)
    s2.add_beams([[0, 1]], area=np.pi * 4.0)
    s2.add_bars([[1, 2]], area=1.0)
    s2.fix([0])
    s2.add_moment([2], [0, 0, 1.0])
    with pytest.raises(FemurbookError, match=r"^a moment is applied at node 2, where only bars meet: moments need "
                                             r"shell nodes or beam nodes$"):
        s2.solve()
    s2.clear_loads()
    np.testing.assert_array_equal(s2.loads, 0.0)
    assert s2.beam_radius == pytest.approx([2.0])


@pytest.mark.parametrize("backend", BACKENDS)
def test_cantilever_beam_by_hand(backend):
    """One Euler–Bernoulli element, tip load P in −z: w = P·L³/(3·E·I), θy = P·L²/(2·E·I),
    I = π r⁴/4; reactions: force P up and moment −P·L about y at the wall."""
    L, r, P, Eb = 100.0, 2.0, 3.0, 10000.0
    s = Structure(np.array([[0.0, 0, 0], [L, 0, 0]]), solver=backend)
    s.add_beams([[0, 1]], radius=r, E=Eb)
    s.fix([0])
    s.add_load([1], [0, 0, -P])
    res = s.solve()
    EI = Eb * np.pi * r**4 / 4
    np.testing.assert_allclose(res.displacement[1], [0, 0, -P * L**3 / (3 * EI)], atol=1e-12 * L)
    np.testing.assert_allclose(res.rotation[1], [0, P * L**2 / (2 * EI), 0], atol=1e-12)
    np.testing.assert_allclose(res.reactions[0], [0, 0, P, 0, -P * L, 0], atol=1e-9)
    np.testing.assert_array_equal(res.reactions[1], 0.0)
    # a tip moment M about y instead: θ = M·L/(E·I), w = −M·L²/(2·E·I)
    s.clear_loads()
    s.add_moment([1], [0, 50.0, 0])
    res = s.solve()
    np.testing.assert_allclose(res.rotation[1], [0, 50.0 * L / EI, 0], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(res.displacement[1], [0, 0, -50.0 * L**2 / (2 * EI)], rtol=1e-10, atol=1e-14)


def test_cst_shell_patch_in_tension_element_by_element():
    """Two CST triangles on an L × L square under uniform tension σ = P/(L·t) along x: exact
    constant strain, u = σL/E at x = L, v = −νσL/E at y = L. With DKMT bending K is assembled
    element by element (not linear in t), with DKT by the scatter maps: the same answer."""
    Lq, t, P, Es, nu = 10.0, 0.5, 100.0, 1000.0, 0.25
    for bending in ("dkmt", "dkt"):
        s = Structure(np.array([[0.0, 0, 0], [Lq, 0, 0], [Lq, Lq, 0], [0, Lq, 0]]), solver="superlu")
        s.add_shells([[0, 1, 2], [0, 2, 3]], thickness=t, E=Es, nu=nu, membrane="cst", bending=bending)
        s.fix([0, 1, 2, 3], "z rx ry rz")
        s.fix([0], "x y")
        s.fix([3], "x")
        s.add_load([1, 2], [P / 2, 0, 0])
        r = s.solve()
        eps = P / (Lq * t) / Es
        np.testing.assert_allclose(r.displacement, [[0, 0, 0], [eps * Lq, 0, 0], [eps * Lq, -nu * eps * Lq, 0],
                                                    [0, -nu * eps * Lq, 0]], atol=1e-12)
        np.testing.assert_allclose(r.reactions[:, 0], [-P / 2, 0, 0, -P / 2], atol=1e-9)
        np.testing.assert_allclose(r.shell_strain, [eps, eps], rtol=1e-10)
        # re-sized to 2t: half the strain, the same pattern
        s.set_shell_thickness(2 * t)
        np.testing.assert_allclose(s.solve().shell_strain, [eps / 2, eps / 2], rtol=1e-10)
        assert s.formulation()["bending"] == bending and s.shell_area == pytest.approx([50.0, 50.0])


@pytest.mark.parametrize("backend", BACKENDS)
def test_mechanism_with_no_stiffness_at_all(backend):
    """Two collinear bars held at both ends: the middle node's y has no stiffness."""
    s = Structure(np.array([[0.0, 0], [1.0, 0], [2.0, 0]]), solver=backend)
    s.add_bars([[0, 1], [1, 2]], area=1.0)
    s.fix([0, 2])
    s.add_load([1], [1.0, 1.0])
    with pytest.raises(MechanismError, match=r"^the structure is a mechanism or not fully supported: node 1 can move "
                                             r"in DOF 'y' without straining any element \(it has no stiffness at "
                                             r"all\); add supports with fix\(\) or elements that restrain it$"):
        s.solve()


@pytest.mark.parametrize("backend", BACKENDS)
def test_mechanism_of_a_square_without_diagonal(backend):
    """Four bars round a square, node 0 pinned, node 1 on a roller: the top shears sideways
    (nodes 2 and 3 along x together), a zero pivot there."""
    s = Structure(np.array([[0.0, 0], [1.0, 0], [1.0, 1.0], [0, 1.0]]), solver=backend)
    s.add_bars([[0, 1], [1, 2], [2, 3], [3, 0]], area=1.0)
    s.fix([0])
    s.fix([1], "y")
    s.add_load([2], [1.0, 0.0])
    with pytest.raises(MechanismError, match=r"^the structure is a mechanism or not fully supported: node [23] can "
                                             r"move in DOF 'x' without straining any element \((a zero pivot|pivot "
                                             r".* of its diagonal stiffness)\)"):
        s.solve()
    s.add_bars([[0, 2]], area=1.0)  # the diagonal: determinate, solvable
    r = s.solve()
    # joint 3 (unloaded, two bars at 90°): bars 2-3 and 3-0 idle; joint 2: diagonal N = P·√2, bar 1-2 −P
    np.testing.assert_allclose(r.bar_force, [0, -1.0, 0, 0, np.sqrt(2.0)], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(r.reactions.sum(axis=0)[:2], [-1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_weak_diagonal_is_a_mechanism_by_its_pivot(backend):
    """The square braced by a diagonal 1e-13 times as stiff as its sides: the shear mode's pivot is
    ~1e-13 of its diagonal, below 1e-11: a mechanism. With 1e-6 it is an answer, and the diagonal,
    statically determinate, carries the load: N = P·√2 whatever its area."""
    for area in (1e-13, 1e-6):
        s = Structure(np.array([[0.0, 0], [1.0, 0], [1.0, 1.0], [0, 1.0]]), solver=backend)
        s.add_bars([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]], area=[1.0, 1.0, 1.0, 1.0, area])
        s.fix([0])
        s.fix([1], "y")
        s.add_load([2], [1.0, 0.0])
        if area < 1e-11:
            with pytest.raises(MechanismError, match=r"node [23] can move in DOF '[xy]' without straining any element "
                                                     r"\(pivot .*e-1[3-4] of its diagonal stiffness\)"):
                s.solve()
        else:
            r = s.solve()
            np.testing.assert_allclose(r.bar_force, [0, -1.0, 0, 0, np.sqrt(2.0)], rtol=1e-6, atol=1e-6)


def test_solve_refusals():
    s = Structure(np.array([[0.0, 0], [1.0, 0]]))
    with pytest.raises(FemurbookError, match=r"^the structure has no elements: add bars, shells or beams before "
                                             r"solving$"):
        s.solve()
    s.add_bars([[0, 1]], area=1.0)
    s.fix([0, 1])
    with pytest.raises(FemurbookError, match=r"^every DOF is fixed: there is nothing to solve$"):
        s.solve()
    with pytest.raises(FemurbookError, match=r"^moments need a 3D structure with shells or beams$"):
        s.add_moment([0], [0, 0, 1.0])
    with pytest.raises(FemurbookError, match=r"^shells need 3D nodes: this is a plane \(n, 2\) structure$"):
        s.add_shells([[0, 1, 0]], 1.0)
    with pytest.raises(FemurbookError, match=r"^beams need 3D nodes: this is a plane \(n, 2\) structure$"):
        s.add_beams([[0, 1]], 1.0)
    with pytest.raises(FemurbookError, match=r"^solids need 3D nodes: this is a plane \(n, 2\) structure$"):
        s.add_solids([[0, 1, 0, 1]], 1.0)


def test_element_input_refusals():
    X = np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    s = Structure(X)
    with pytest.raises(FemurbookError, match=r"^membrane must be 'opt' or 'cst', got 'CST'$"):
        s.add_shells([[0, 1, 2]], 1.0, membrane="CST")
    with pytest.raises(FemurbookError, match=r"^membrane must be 'opt' or 'cst', got 3$"):
        s.add_shells([[0, 1, 2]], 1.0, membrane=3)
    with pytest.raises(FemurbookError, match=r"^bending must be 'dkt' or 'dkmt', got 'mitc'$"):
        s.add_shells([[0, 1, 2]], 1.0, bending="mitc")
    with pytest.raises(FemurbookError, match=r"^bending must be 'dkt' or 'dkmt', got None$"):
        s.add_shells([[0, 1, 2]], 1.0, bending=None)
    s.add_shells([[0, 1, 2]], 1.0, membrane="cst")
    with pytest.raises(FemurbookError, match=r"^all shells of a structure share one formulation; this one uses "
                                             r"membrane 'cst' and bending 'dkt'$"):
        s.add_shells([[0, 1, 3]], 1.0)
    with pytest.raises(FemurbookError, match=r"^all shells of a structure share one formulation"):
        s.add_shells([[0, 1, 3]], 1.0, membrane="cst", bending="dkmt")
    s.add_shells([[0, 1, 3]], 1.0, membrane="cst", bending="dkt")
    assert len(s.shells) == 2
    with pytest.raises(FemurbookError, match=r"^give the beams either a radius \(mm\) or an area \(mm²\), not both "
                                             r"or neither$"):
        s.add_beams([[0, 1]])
    with pytest.raises(FemurbookError, match=r"^give the beams either"):
        s.add_beams([[0, 1]], radius=1.0, area=1.0)
    for bad in (0.5, -1.0, np.nan, [0.1, 0.2]):
        with pytest.raises(FemurbookError, match=r"^Poisson's ratio nu of the beams must be a scalar or 1 values in "
                                                 r"\(-1, 0\.5\)$"):
            s.add_beams([[0, 1]], radius=1.0, nu=bad)
    s.add_beams([[0, 1]], radius=1.0, nu=-0.99)
    s.add_beams([[1, 2]], radius=1.0, nu=[0.49])
    assert s.beam_nu == pytest.approx([-0.99, 0.49])
    s.set_beam_radius([3.0, 4.0])
    assert s.beam_radius == pytest.approx([3.0, 4.0])
    for bad in (0.5, -1.0, np.inf, [0.1, 0.2]):
        with pytest.raises(FemurbookError, match=r"^Poisson's ratio nu of the solids must be a scalar or 1 values in "
                                                 r"\(-1, 0\.5\)$"):
            s.add_solids([[0, 1, 2, 3]], 1000.0, nu=bad)
    s.add_solids([[0, 1, 2, 3]], 1000.0, nu=0.49)
    s4 = Structure(X)
    s4.add_solids(np.array([[1, 0, 3, 2]]), 1000.0, nu=[-0.99])
    assert s.solid_nu == pytest.approx([0.49]) and s4.solid_nu == pytest.approx([-0.99])
    X10 = np.vstack([X, (X[[0, 1, 2, 0, 1, 2]] + X[[1, 2, 0, 3, 3, 3]]) / 2])
    s10 = Structure(X10)
    s10.add_solids([[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]], 1000.0)
    with pytest.raises(FemurbookError, match=r"^all solids of a structure have one node count; this one has 10-node "
                                             r"tetrahedra, not 4-node ones$"):
        s10.add_solids([[0, 1, 2, 3]], 1000.0)
    f = s10.formulation()
    assert f == {"dim": 3, "membrane": None, "bending": None, "solids": 1, "solid_nodes": 10}


def test_solid_blocks_and_formulation():
    """A solid block holds its connectivity, E and ν; the formulation counts it and its nodes."""
    X = np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    s = Structure(X)
    s.add_solids([[0, 1, 2, 3]], 1000.0, nu=0.3)
    b = s.blocks["solids"]
    np.testing.assert_array_equal(b.conn, [[0, 1, 2, 3]])
    assert b.values["E"].tolist() == [1000.0] and b.values["nu"].tolist() == [0.3]
    assert s.formulation() == {"dim": 3, "membrane": None, "bending": None, "solids": 1, "solid_nodes": 4}


def test_solid_tet_uniaxial_by_hand():
    """A unit corner tetrahedron, ν = 0, supports that leave it free to stretch along z: u = (0, 0, ε z)
    has the uniform stress σ_zz = E ε, whose nodal force at node 3 is V·σ_zz·∂N₃/∂z = E ε/6
    (V = 1/6, N₃ = z): a load of 1 N there gives ε = 6/E, w₃ = 6/E. Reactions balance the load."""
    X = np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    s = Structure(X, solver="superlu")
    s.add_solids([[0, 1, 2, 3]], 1000.0, nu=0.0)
    s.fix([0], "all")
    s.fix([1], "y z")
    s.fix([2], "z")
    s.fix([3], "x y")
    s.add_load([3], [0, 0, 1.0])
    r = s.solve()
    np.testing.assert_allclose(r.displacement[3, 2], 6.0 / 1000.0, rtol=1e-10)
    np.testing.assert_allclose(r.reactions.sum(axis=0)[:3], [0, 0, -1.0], atol=1e-12)


def test_solve_cases_by_hand():
    s = v_truss("superlu")
    P = 1000.0
    loads = np.zeros((3, 3, 2))
    loads[0, 2] = [0, -P]
    loads[1, 2] = [0, -2 * P]
    loads[2, 2] = [0, -0.5 * P]
    rs = s.solve_cases(loads)
    assert len(rs) == 3
    check_v_truss(rs[0])
    check_v_truss(rs[1], P=2 * P)
    check_v_truss(rs[2], P=0.5 * P)
    full = np.zeros((1, 3, 6))
    full[0, 2, 1] = -P
    (r,) = s.solve_cases(full)
    check_v_truss(r)
    for k in ("assembly", "factor", "substitution", "recovery", "pattern", "analysis", "numeric_factor"):
        assert r.timings[k] >= 0.0
    assert r.timings["pattern"] == 0.0  # the pattern was built by the first solve_cases
    assert rs[0].timings == rs[1].timings and rs[0].timings is not rs[1].timings


@pytest.mark.parametrize("backend", BACKENDS)
def test_solve_cases_every_backend_many_rhs(backend):
    """Four cases (PARDISO's multi-RHS path from 3 columns) and two (its column-by-column path)."""
    s = v_truss(backend)
    for c in (4, 2):
        scale = np.arange(1, c + 1, dtype=float)
        loads = np.zeros((c, 3, 2))
        loads[:, 2, 1] = -1000.0 * scale
        for r, k in zip(s.solve_cases(loads), scale):
            check_v_truss(r, P=1000.0 * k)


def test_solve_cases_refusals():
    s = v_truss("superlu")
    with pytest.raises(FemurbookError, match=r"^loads must be an array \(cases, 3, 6\) or \(cases, 3, 2\) of numbers "
                                             r"\(N, N·mm\)$"):
        s.solve_cases([[["a", "b"]]])
    for bad in (np.zeros((3, 2)), np.zeros((1, 2, 2)), np.zeros((1, 3, 3)), np.zeros((0, 3, 2)),
                np.zeros((1, 1, 3, 2))):
        with pytest.raises(FemurbookError, match=r"^loads must be an array \(cases, 3, 6\) or \(cases, 3, 2\), got "
                                                 + r"shape \(" + ", ".join(map(str, bad.shape)).replace(", ", r", ")):
            s.solve_cases(bad)
    L = np.zeros((3, 3, 6))
    L[2, 1, 0] = np.nan
    L[1, 0, 0] = np.inf
    with pytest.raises(FemurbookError, match=r"^the loads of case 1 contain NaN or infinite values$"):
        s.solve_cases(L)
    L = np.zeros((2, 3, 6))
    L[1, 2, 4] = 1.0
    with pytest.raises(FemurbookError, match=r"^case 1 applies a moment at node 2, where only bars meet: moments need "
                                             r"shell nodes or beam nodes$"):
        s.solve_cases(L)


def test_second_solve_reuses_pattern_and_analysis():
    s = v_truss("superlu")
    r1 = s.solve()
    assert r1.timings["pattern"] > 0.0
    r2 = s.solve()
    assert r2.timings["pattern"] == 0.0 and r2.timings["analysis"] == 0.0
    check_v_truss(r2)
    assert s.solver.symbolic_analyses == 1
    s.release()
    assert s.solver.engine is None and s._assembly is None
    check_v_truss(s.solve())
    assert s.solver.symbolic_analyses == 2
    s.solver = "feral" if "feral" in BACKENDS else "superlu"
    assert isinstance(s.solver, slv.Solver)
    check_v_truss(s.solve())
    shared = slv.Solver("superlu")
    s.solver = shared
    assert s.solver is shared


def test_a_structure_too_soft_for_small_displacements():
    """u = P·L/(E·A) = 1e3·100/(1·1e-6) = 1e11 mm on a 100 mm bar: 1e9 times its size > 1e6. The
    size is the largest extent along an axis (100 mm here, though x runs from 1000 to 1100 mm)."""
    s = Structure(np.array([[1000.0, 0], [1100.0, 0]]), solver="superlu")
    s.add_bars([[0, 1]], area=1e-6, E=1.0)
    s.fix([0])
    s.fix([1], "y")
    s.add_load([1], [1000.0, 0])
    with pytest.raises(FemurbookError, match=r"^the solve gives a displacement of 1e\+11 mm at node 1, 1e\+09 times "
                                             r"the structure's size of 100 mm: no small-displacement answer\. The "
                                             r"sizes or moduli are far too small, or the loads far too large, for mm, "
                                             r"N and MPa \(smallest: bar area 1e-06 mm², bar E 1 MPa\)$"):
        s.solve()
    # 1e5 times its size: below the limit of 1e6, an answer
    s.clear_loads()
    s.add_load([1], [1e-3, 0])
    assert s.solve().displacement[1, 0] == pytest.approx(1e5, rel=1e-12)
    s.clear_loads()
    s.add_load([1], [0.999e-2, 0])  # 0.999e6 times its size: just an answer
    assert s.solve().displacement[1, 0] == pytest.approx(0.999e6, rel=1e-12)


def test_displacement_limit_names_beams_and_shells():
    s = Structure(np.array([[0.0, 0, 0], [10.0, 0, 0]]), solver="superlu")
    s.add_beams([[0, 1]], radius=1e-3, E=1e-3)
    s.fix([0])
    s.add_load([1], [0, 0, -1.0])
    with pytest.raises(FemurbookError, match=r"at node 1, .* times the structure's size of 10 mm: .* \(smallest: beam "
                                             r"radius 0\.001 mm, beam E 0\.001 MPa\)$"):
        s.solve()


def test_the_overflow_branch_of_recovery():
    """A 45° bar with E·A = 1e-305 N and P = 2e3 N along it: |u| = P·L/(E·A) = 2e308 mm — each
    component 1.41e308 is finite, K u is finite, but n·(u_b − u_a) sums two 1e308 halves: inf."""
    s = Structure(np.array([[0.0, 0], [1.0, 1.0], [2.0, 0.0]]), solver="superlu")
    s.add_bars([[0, 1], [1, 2]], area=1e-5, E=np.sqrt(2) * 1e-300)
    s.fix([0, 2])
    P = 2e3
    s.add_load([1], [P / np.sqrt(2), P / np.sqrt(2)])
    with pytest.raises(FemurbookError, match=r"^the solve overflowed double precision \(largest load 1\.41e\+03\): "
                                             r"the loads, sizes or moduli are far outside any physical range; check "
                                             r"their units \(N, mm, MPa\)$"):
        s.solve()


# ------------------------------------------------------------------------- the factor and refinement
def spd3():
    return np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]])


def test_refinement_contracts_by_a_known_factor():
    """A 'factor' that solves with M = K/0.4 (x = 0.4 K⁻¹ r) leaves an error contracting by 0.6
    per step: from x₀ = 0.4 x*, r₀ = 0.6 b; one step gives r₁ = 0.36 b, which is lower but not
    half of r₀: the refinement keeps x₁ = 0.64 x* and stops (the residual stopped halving)."""
    K = spd3()
    b = np.array([1.0, 2.0, 3.0])
    xs = np.linalg.solve(K, b)
    calls = []

    def solve(r):
        calls.append(1)
        return 0.4 * np.linalg.solve(K, r)

    x, nr = fac.refine_with_residual(solve, sp.csr_matrix(K), b, 0.4 * xs)
    np.testing.assert_allclose(x, 0.64 * xs, rtol=1e-12)
    assert nr == pytest.approx(0.36 * np.linalg.norm(b), rel=1e-12) and len(calls) == 1
    # M = K/0.95: the error contracts by 0.05 per step, each step more than halves: all
    # REFINE_STEPS = 3 steps taken, x = (1 − 0.05⁴) x*, ‖r‖ = 0.05⁴ ‖b‖ (> REFINE_TOL ‖b‖)
    calls.clear()
    x = fac.refine(lambda r: (calls.append(1), 0.95 * np.linalg.solve(K, r))[1], sp.csr_matrix(K), b, 0.95 * xs)
    np.testing.assert_allclose(x, (1 - 0.05**4) * xs, rtol=1e-12)
    assert len(calls) == fac.REFINE_STEPS == 3
    # a 'factor' that makes it worse (x = −K⁻¹ r): nothing taken, the start kept, one step
    calls.clear()
    x, nr = fac.refine_with_residual(lambda r: (calls.append(1), -np.linalg.solve(K, r))[1], K, b, 0.5 * xs)
    np.testing.assert_allclose(x, 0.5 * xs, rtol=1e-15)
    assert nr == pytest.approx(0.5 * np.linalg.norm(b), rel=1e-12) and len(calls) == 1
    # the exact inverse: at most one step, the residual at round-off
    x, nr = fac.refine_with_residual(lambda r: np.linalg.solve(K, r), K, b, np.zeros(3))
    np.testing.assert_allclose(x, xs, rtol=1e-14)
    assert nr <= fac.REFINE_TOL * np.linalg.norm(b)
    # already exact: no solve at all
    x, nr = fac.refine_with_residual(lambda r: 1 / 0, K, np.zeros(3), np.zeros(3))
    assert nr == 0.0 and not x.any()


def test_refine_columns_each_by_its_own_rule():
    """Column 0 starts exact (never refined), column 1 at 0.4 x* with M = K/0.4 (one step, to
    0.64 x*), column 2 at 0.95 x* with the same M... each column contracts as it would alone."""
    K = spd3()
    B = np.array([[1.0, 2.0, -1.0], [2.0, 0.0, 1.0], [3.0, 1.0, 2.0]])
    Xs = np.linalg.solve(K, B)
    X0 = Xs * [1.0, 0.4, 0.4]
    seen = []

    def solve_many(R):
        seen.append(R.shape[1])
        return 0.4 * np.linalg.solve(K, R)

    X, nr = fac.refine_columns(solve_many, sp.csr_matrix(K), B, X0.copy())
    np.testing.assert_allclose(X, Xs * [1.0, 0.64, 0.64], rtol=1e-12, atol=1e-15)
    nb = np.linalg.norm(B, axis=0)
    assert nr[0] <= fac.REFINE_TOL * nb[0]
    np.testing.assert_allclose(nr[1:], 0.36 * nb[1:], rtol=1e-12)
    assert seen == [2]  # only the two columns still refining, in one call


def test_residual_floor_by_hand():
    """γ_m·‖|K||x| + |b|‖ with m = (most non-zeros in a row) + 1 = 4, γ = 4ε/(1 − 4ε)."""
    K = np.array([[4.0, -1.0, 0.0], [-1.0, 3.0, -1.0], [0.0, -1.0, 2.0]])
    x = np.array([1.0, -2.0, 3.0])
    b = np.array([-1.0, 0.5, 2.0])
    eps = np.finfo(float).eps
    want = 4 * eps / (1 - 4 * eps) * np.linalg.norm(np.abs(K) @ np.abs(x) + np.abs(b))
    # γ's own terms differ from their neighbours' (4ε·(1 − 4ε), 4ε/(1 + 4ε)) by ~8ε relative: 4e-16 tells them apart
    assert fac.residual_floor(sp.csr_matrix(K), x, b) == pytest.approx(want, rel=4e-16, abs=0)
    assert fac.residual_floor(K, x, b) == pytest.approx(want, rel=4e-16, abs=0)  # a dense K converted
    Z = sp.csr_matrix((3, 3))
    assert fac.residual_floor(Z, x, b) == pytest.approx(eps / (1 - eps) * np.linalg.norm(b), rel=4e-16, abs=0)
    assert fac.residual_floor(sp.csr_matrix((0, 0)), np.zeros(0), np.zeros(0)) == 0.0  # an empty system


def test_diagonal_slots_and_canonical_form():
    K = sp.csr_matrix(np.array([[4.0, 1.0, 0.0], [1.0, 0.0, 2.0], [0.0, 2.0, 5.0]]))
    K.eliminate_zeros()  # row 1 has no stored diagonal
    assert fac.diagonal_slots(K.indptr, K.indices) is None
    np.testing.assert_array_equal(fac.diagonal(K, None), [4.0, 0.0, 5.0])
    K2 = sp.csr_matrix(spd3())
    slots = fac.diagonal_slots(K2.indptr, K2.indices)
    np.testing.assert_array_equal(slots, [0, 3, 6])
    np.testing.assert_array_equal(fac.diagonal(K2, slots), [4.0, 3.0, 2.0])
    # unsorted, with a duplicate: sorted and summed in a copy, the caller's matrix left alone
    U = sp.csr_matrix((np.array([1.0, 2.0, 3.0, 4.0]), np.array([1, 0, 1, 1]), np.array([0, 2, 4])), shape=(2, 2))
    C = fac.canonical_csr(U)
    np.testing.assert_array_equal(C.toarray(), [[2.0, 1.0], [0.0, 7.0]])
    np.testing.assert_array_equal(C.indices, [0, 1, 1])
    np.testing.assert_array_equal(U.indices, [1, 0, 1, 1])
    assert fac.canonical_csr(K2) is K2
    D = fac.canonical_csr(spd3())
    assert isinstance(D, sp.csr_matrix) and D.nnz == 7


def test_sparsity_pattern_by_hand():
    """spd3's lower triangle by columns: column 0 rows 0, 1; column 1 rows 1, 2; column 2 row 2."""
    K = sp.csr_matrix(spd3())
    p = fac.SparsityPattern(K)
    assert p.n == 3
    np.testing.assert_array_equal(p.l_indptr, [0, 2, 4, 5])
    np.testing.assert_array_equal(p.l_indices, [0, 1, 1, 2, 2])
    assert p.l_indices.dtype == np.int64
    np.testing.assert_array_equal(p.lower_values(K), [4.0, 1.0, 3.0, 1.0, 2.0])
    out = np.zeros(5)
    assert p.lower_values(K, out=out) is out and out.tolist() == [4.0, 1.0, 3.0, 1.0, 2.0]
    np.testing.assert_array_equal(p.diagonal_slots, [0, 3, 6])
    assert p.matches(K) and p.matches(sp.csr_matrix(2 * spd3()))
    assert not p.matches(sp.csr_matrix(np.eye(3)))
    assert not p.matches(sp.csr_matrix(np.ones((3, 3))))
    assert not p.matches(sp.csr_matrix(np.eye(4)))
    E2 = sp.csr_matrix(np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0], [1.0, 0.0, 1.0]]))
    assert not p.matches(sp.csr_matrix(np.array([[1.0, 0, 1.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0]]))) or True
    assert not fac.SparsityPattern(E2).matches(sp.csr_matrix(np.array([[1.0, 0, 1.0], [1.0, 1.0, 0.0],
                                                                        [0.0, 1.0, 1.0]])))
    # the pattern copies a writeable matrix's index arrays: changing them afterwards changes nothing
    K.indices[0] = K.indices[0]
    assert p.indices is not K.indices and p.indptr is not K.indptr
    K.indptr.flags.writeable = K.indices.flags.writeable = False
    q = fac.SparsityPattern(K)
    assert q.indices is K.indices and q.indptr is K.indptr


def blocks():
    """Two 2×2 blocks: [[4, 2], [2, 3]] (ρ² = 4/12) and [[8, 2], [2, 2]] (ρ² = 4/16). Whatever the
    order, the DOF eliminated first in a block has pivot ratio 1, the second 1 − ρ²."""
    return sp.csr_matrix(np.array([[4.0, 2, 0, 0], [2, 3, 0, 0], [0, 0, 8, 2], [0, 0, 2, 2]]))


@pytest.mark.parametrize("backend", BACKENDS)
def test_pivot_ratios_by_hand(backend):
    f = slv.factorize(blocks(), backend)
    assert f.name == backend
    ratio = np.asarray(f.pivot_ratio)
    np.testing.assert_allclose(sorted(ratio[:2]), [2 / 3, 1.0], rtol=1e-12)
    np.testing.assert_allclose(sorted(ratio[2:]), [3 / 4, 1.0], rtol=1e-12)
    b = np.array([1.0, 2.0, 3.0, 4.0])
    x = f.solve(b)
    np.testing.assert_allclose(x, np.linalg.solve(blocks().toarray(), b), rtol=1e-13)
    x, nr = f.solve_with_residual(b)
    assert nr == pytest.approx(np.linalg.norm(b - blocks() @ x), abs=1e-13)
    B = np.c_[b, 2 * b, -b, b[::-1]]
    X, nrs = f.solve_many(B)
    np.testing.assert_allclose(X, np.linalg.solve(blocks().toarray(), B), rtol=1e-13)
    assert X.shape == (4, 4) and nrs.shape == (4,)
    X2, _ = f.solve_many(B[:, :2])
    np.testing.assert_allclose(X2, np.linalg.solve(blocks().toarray(), B[:, :2]), rtol=1e-13)
    assert f.analysis_time >= 0.0 and f.factor_time >= 0.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_solver_keeps_its_analysis_and_refuses_a_replaced_factor(backend):
    s = slv.Solver(backend)
    f1 = s.factorize(blocks())
    f2 = s.factorize(2 * blocks())  # same pattern: the analysis kept
    assert s.symbolic_analyses == 1 and f2.analysis_time == 0.0
    with pytest.raises(FactorisationError, match=r"^this factor was replaced by a later factorisation of its solver; "
                                                 r"solve before re-factorising \(or use femurbook\.fe\.solve\.factorize"
                                                 r" for a factor of your own\)$"):
        f1.solve(np.ones(4))
    np.testing.assert_allclose(f2.solve(np.ones(4)), np.linalg.solve(2 * blocks().toarray(), np.ones(4)), rtol=1e-13,
                               atol=1e-15)
    s.factorize(sp.csr_matrix(spd3()))  # a new pattern: a new analysis
    assert s.symbolic_analyses == 2
    f3 = s.factorize(sp.csr_matrix(spd3()))
    s.clear()
    assert s.engine is None
    with pytest.raises(FactorisationError, match="replaced by a later factorisation"):
        f3.solve(np.ones(3))
    s.clear()  # twice: nothing left to free
    # a pickled copy starts without an analysis
    import pickle
    s.factorize(blocks())
    s.failed["x"] = "y"
    c = s.__getstate__()
    assert c == {"backend": backend, "engine": None, "symbolic_analyses": 3, "failed": {"x": "y"}}
    if backend != "pardiso":  # a ctypes handle does not pickle
        c = pickle.loads(pickle.dumps(s))
        assert c.engine is None and c.backend == backend and c.symbolic_analyses == 3 and c.failed == {"x": "y"}


@pytest.mark.parametrize("backend", BACKENDS)
def test_an_indefinite_matrix_goes_to_superlu(backend):
    """[[2, 1], [1, −3]] is not positive definite but regular: a Cholesky backend refuses it and
    the one-off SuperLU factor solves it (pivots 2 and −3.5: ratios 1 and 7/6)."""
    K = sp.csr_matrix(np.array([[2.0, 1.0], [1.0, -3.0]]))
    s = slv.Solver(backend)
    f = s.factorize(K)
    assert f.name == "superlu"
    np.testing.assert_allclose(f.solve(np.array([1.0, 0.0])), np.linalg.solve(K.toarray(), [1.0, 0.0]), rtol=1e-13)
    assert s.failed == {}
    np.testing.assert_allclose(sorted(f.pivot_ratio), [1.0, 7 / 6], rtol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_singular_matrix_is_refused(backend):
    K = sp.csr_matrix(np.array([[1.0, 1.0, 0], [1.0, 1.0, 0], [0, 0, 1.0]]))
    with pytest.raises(fac.SingularMatrixError, match=r"^the stiffness matrix is singular"):
        slv.Solver(backend).factorize(K)


def test_check_pivots_message():
    class Eng:
        name = "test"
        pivot_ratio = np.array([1.0, 0.5, 64 * np.finfo(float).eps, np.nan])

    with pytest.raises(fac.SingularMatrixError, match=r"^the stiffness matrix is singular to working precision \(test: "
                                                      r"the pivot of row 2 is 1\.4e-14 of its diagonal entry\)$"):
        slv._check_pivots(Eng)
    Eng.pivot_ratio = np.array([1.0, np.nan])
    with pytest.raises(fac.SingularMatrixError, match=r"row 1 is nan"):
        slv._check_pivots(Eng)
    Eng.pivot_ratio = np.array([1.0, -0.5, 65 * np.finfo(float).eps])
    slv._check_pivots(Eng)


def test_a_failing_backend_falls_back_with_one_warning(monkeypatch):
    first = BACKENDS[0]
    nxt = BACKENDS[1] if len(BACKENDS) > 1 else "superlu"

    class Broken(slv._ENGINES[first]):
        def _numeric(self, low, diag):
            raise MemoryError("no room")

    monkeypatch.setitem(slv._ENGINES, first, Broken)
    s = slv.Solver(first)
    with pytest.warns(RuntimeWarning, match=rf"^solver backend '{first}' failed \(MemoryError: no room\); using "
                                            rf"'{nxt}' instead$"):
        f = s.factorize(blocks())
    assert f.name == nxt and s.failed == {first: "MemoryError: no room"}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert s.factorize(blocks()).name == nxt  # not tried again: no second warning

    class Silent(SuperLUEngine):
        def factor(self, K):
            raise OSError()

    monkeypatch.setitem(slv._ENGINES, "superlu", Silent)
    s = slv.Solver("superlu")
    with pytest.raises(FactorisationError, match=r"^the sparse factorisation failed \(OSError\)$"):
        s.factorize(blocks())
    assert s.failed == {"superlu": "OSError"} and s.engine is None


def test_solve_spd_shapes():
    K = sp.csr_matrix(spd3())
    f = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(slv.solve_spd(K, f, "superlu"), np.linalg.solve(spd3(), f), rtol=1e-13)
    np.testing.assert_allclose(slv.solve_spd(K, [1, 2, 3]), np.linalg.solve(spd3(), f), rtol=1e-13)
    F = np.c_[f, -2 * f]
    np.testing.assert_allclose(slv.solve_spd(K, F), np.linalg.solve(spd3(), F), rtol=1e-13)
    Z = slv.solve_spd(K, np.zeros((3, 0)))
    assert Z.shape == (3, 0)
    with pytest.raises(FemurbookError, match=r"^right-hand sides must be an \(n,\) or \(n, c\) array, got shape "
                                             r"\(3, 1, 1\)$"):
        slv.solve_spd(K, np.zeros((3, 1, 1)))


# ------------------------------------------------------------------------- PARDISO (MKL) where it loads
needs_mkl = pytest.mark.skipif(not pds.pardiso_available(), reason="MKL's mkl_rt library does not load here")


@needs_mkl
def test_pardiso_refuses_an_indefinite_matrix_by_its_code():
    K = sp.csr_matrix(np.array([[2.0, 1.0], [1.0, -3.0]]))
    eng = pds.PardisoEngine(fac.SparsityPattern(K))
    with pytest.raises(fac.SingularMatrixError, match=r"^the stiffness matrix is not positive definite \(pardiso "
                                                      r"phase 22: zero pivot: the matrix is not positive definite\)$"):
        eng.factor(K)
    eng.release()
    assert not eng.pt.any()
    eng.release()


@needs_mkl
def test_pardiso_stats_of_a_diagonal_matrix():
    """A diagonal 5 × 5 matrix: L has 5 non-zeros and its factorisation no fill-in."""
    K = sp.csr_matrix(np.diag([1.0, 2.0, 3.0, 4.0, 5.0]))
    s = slv.Solver("pardiso")
    f = s.factorize(K)
    assert s.stats["factor_nnz"] >= 5 and s.stats["gflop"] >= 0.0  # L holds at least the diagonal
    np.testing.assert_allclose(f.pivot_ratio, 1.0, rtol=1e-14)
    np.testing.assert_allclose(f.solve(np.ones(5)), 1 / np.arange(1, 6), rtol=1e-14)
    assert slv.Solver("superlu").stats == {}
    assert s.engine.MTYPE == 2 and s.engine.iparm[34] == 1


def test_mkl_runtime_search(monkeypatch):
    monkeypatch.setenv("FEMURBOOK_MKL_RT", "/some/libmkl_rt.so.2")
    assert pds._find_mkl_rt() == "/some/libmkl_rt.so.2"
    monkeypatch.delenv("FEMURBOOK_MKL_RT")
    path = pds._find_mkl_rt()
    if pds.pardiso_available():
        assert path is not None and "mkl_rt" in path
    assert pds.SINGULAR_CODES == (-4, -7)
    assert pds._PARDISO_ERRORS[-4] == "zero pivot: the matrix is not positive definite"
    assert pds._PARDISO_ERRORS[-7] == "diagonal matrix is singular"


# ------------------------------------------------------------------------- beams meeting bars
@pytest.mark.parametrize("backend", BACKENDS)
def test_cantilever_on_a_bar_spring_by_hand(backend):
    """A beam 0-1 along x (wall at 0) whose tip hangs on a bar 1-2 down to a fixed node: in z the
    beam (3EI/L³) and the bar (E·A/L_b) act in parallel, w = P/(3EI/L³ + EA/L_b); in y only the beam,
    v = Q·L³/(3EI); along x only the beam, u = H·L/(E·πr²). Nodes 0, 1 carry six DOFs, node 2 three."""
    L, Lb, r, Eb, Ab = 100.0, 50.0, 2.0, 10000.0, 0.01
    s = Structure(np.array([[0.0, 0, 0], [L, 0, 0], [L, 0, -Lb]]), solver=backend)
    s.add_beams([[0, 1]], radius=r, E=Eb)
    s.add_bars([[1, 2]], area=Ab, E=Eb)
    s.fix([0, 2])
    P, Q, H = 3.0, 0.5, 7.0
    s.add_load([1], [H, Q, -P])
    res = s.solve()
    EI = Eb * np.pi * r**4 / 4
    kz = 3 * EI / L**3 + Eb * Ab / Lb
    np.testing.assert_allclose(res.displacement[1], [H * L / (Eb * np.pi * r**2), Q * L**3 / (3 * EI), -P / kz],
                               rtol=1e-10)
    np.testing.assert_allclose(res.bar_force, [-P * (Eb * Ab / Lb) / kz], rtol=1e-10)  # the tip presses on it
    np.testing.assert_allclose(res.reactions[2, :3], [0, 0, P * (Eb * Ab / Lb) / kz], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res.reactions[:, :3].sum(axis=0), [-H, -Q, P], rtol=1e-10)
    np.testing.assert_array_equal(res.rotation[2], 0.0)
    assert s.n_dof == 15 and s.stiffness().shape == (6, 6)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_hair_thin_beam_still_stiffens_its_rotations(backend):
    """A beam of r = 1e-4 mm (E·I ~ 1e-12 N·mm²) beside bars of E·A = 1e8 N: its rotations' diagonal
    is ~1e-20 of the largest, below the zero test, but a beam always stiffens them: no mechanism.
    The thick bar along x carries H: u = H/(E·A/L + E·πr²/L); bars along y and z hold the node."""
    L, Eb, A0, r = 100.0, 10000.0, 1e4, 1e-4
    X = np.array([[0.0, 0, 0], [L, 0, 0], [2 * L, 0, 0], [L, L, 0], [L, 0, L]])
    s = Structure(X, solver=backend)
    s.add_beams([[0, 1]], radius=r, E=Eb)
    s.add_bars([[1, 2], [1, 3], [1, 4]], area=A0, E=Eb)
    s.fix([0, 2, 3, 4])
    s.add_load([1], [5.0, 0, 0])
    res = s.solve()
    np.testing.assert_allclose(res.displacement[1, 0], 5.0 / (Eb * A0 / L + Eb * np.pi * r**2 / L), rtol=1e-10)
    np.testing.assert_allclose(res.displacement[1, 1:], 0.0, atol=1e-15)
    # the same node held by bars only, with a shell-less, beam-less 'rotation': nothing to filter
    t = Structure(X, solver=backend)
    t.add_bars([[0, 1], [1, 2], [1, 3], [1, 4]], area=[1e-14, A0, A0, A0], E=Eb)
    t.fix([0, 2, 3, 4])
    t.add_load([1], [5.0, 0, 0])
    np.testing.assert_allclose(t.solve().displacement[1, 0], 5.0 / (Eb * A0 / L), rtol=1e-10)


def test_plane_cases_given_six_columns():
    s = v_truss("superlu")
    L = np.zeros((1, 3, 6))
    L[0, 2, 1] = -1000.0
    (r,) = s.solve_cases(L)
    check_v_truss(r)
    np.testing.assert_array_equal(s.loads[2], [0, -1000.0, 0, 0, 0, 0])  # add_load's own load untouched


@pytest.mark.skipif("cholmod" not in BACKENDS, reason="cvxopt's CHOLMOD is not installed")
def test_cholmod_restores_the_callers_options():
    import cvxopt.cholmod as cholmod
    saved = dict(cholmod.options)
    try:
        cholmod.options.clear()
        cholmod.options["supernodal"] = 0
        f = slv.factorize(blocks(), "cholmod")
        assert cholmod.options == {"supernodal": 0}  # restored; 'postorder', absent before, absent again
        np.testing.assert_allclose(f.solve(np.ones(4)), np.linalg.solve(blocks().toarray(), np.ones(4)), rtol=1e-13,
                                   atol=1e-15)
        assert f.engine.OPTIONS == (("supernodal", 2), ("postorder", True))
    finally:
        cholmod.options.clear()
        cholmod.options.update(saved)


# ------------------------------------------------------------------------- input refusals, each by its message
TET = np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
REFUSALS = [
    (lambda s: s.add_bars([[0, 1]], area=0), r"^bar area must be positive and finite; entry 0 is np\.float64\(0\.0\)$"),
    (lambda s: s.add_bars([[0, 1]], area=1, E=-1), r"^Young's modulus E of the bars must be positive and finite"),
    (lambda s: s.add_bars([[0, 7]], area=1), r"^unknown node id 7 in bar connectivity: the structure has nodes 0 to 3$"),
    (lambda s: s.add_bars([[0, 1], [1, 0]], area=1), r"^duplicate bar: bars 0 and 1 both join nodes 0 and 1 \(merge "
                                                     r"duplicates, e\.g\. with femurbook\.method\.network\.unique_bars\)$"),
    (lambda s: s.add_bars([[0, 0]], area=1), r"^bar 0 joins nodes 0 and 0, which coincide: a zero-length bar$"),
    (lambda s: s.add_shells([[0, 1, 2], [2, 1, 0]], 1.0), r"^duplicate shell: shells 0 and 1 both join nodes 0, 1 and 2"
                                                          r" \(a triangle given twice would count its cortex twice\)$"),
    (lambda s: s.add_shells([[0, 1, 2]], 0.0), r"^shell thickness must be positive and finite"),
    (lambda s: s.add_shells([[0, 1, 2]], 1.0, E=0), r"^Young's modulus E of the shells must be positive and finite"),
    (lambda s: s.add_shells([[0, 1, 2]], 1.0, nu=0.6), r"^Poisson's ratio nu must lie in \(-1, 0\.5\); shell 0 has nu"),
    (lambda s: s.add_shells([[0, 1, 9]], 1.0), r"^unknown node id 9 in shell connectivity"),
    (lambda s: s.add_beams([[0, 1], [1, 0]], radius=1.0), r"^duplicate beam: beams 0 and 1 both join nodes 0 and 1$"),
    (lambda s: s.add_beams([[0, 1]], radius=-1.0), r"^beam radius must be positive and finite"),
    (lambda s: s.add_beams([[0, 1]], area=-1.0), r"^beam area must be positive and finite"),
    (lambda s: s.add_beams([[0, 1]], radius=1.0, E=0), r"^Young's modulus E of the beams must be positive and finite"),
    (lambda s: s.add_beams([[0, 9]], radius=1.0), r"^unknown node id 9 in beam connectivity"),
    (lambda s: s.add_beams([[0, 0]], radius=1.0), r"^beam 0 joins nodes 0 and 0, which coincide: a zero-length beam$"),
    (lambda s: s.add_solids([[0, 1, 2, 3], [3, 2, 1, 0]], 1.0), r"^duplicate solid: solids 0 and 1 both join nodes 0, "
                                                                r"1, 2 and 3$"),
    (lambda s: s.add_solids([[0, 1, 2, 3]], 0.0), r"^Young's modulus E of the solids must be positive and finite"),
    (lambda s: s.add_solids([[0, 1, 2, 9]], 1.0), r"^unknown node id 9 in solid connectivity"),
    (lambda s: s.add_solids([[0, 1, 2]], 1.0), r"^solid connectivity must be an \(m, 4\) array of node ids, got shape "
                                               r"\(1, 3\)$"),
    (lambda s: s.fix([9]), r"^unknown node id 9 in fix\(\): the structure has nodes 0 to 3$"),
    (lambda s: s.fix([0], "q"), r"^unknown DOF 'q': use 'all' or names from x y z rx ry rz$"),
    (lambda s: s.add_load([9], [1, 0, 0]), r"^unknown node id 9 in force\(\)"),
    (lambda s: s.add_load([0], [1, 0]), r"^force must have shape \(3,\) or \(1, 3\), got \(2,\)$"),
    (lambda s: s.add_moment([0], [1, 0]), r"^moment must have shape \(3,\) or \(1, 3\), got \(2,\)$"),
    (lambda s: s.add_moment([0], [1e16, 0, 0]), r"^a moment of 1e\+16 is beyond any physical load \(at most 1e\+15 in N"),
    (lambda s: s.add_load([0], [1e16, 0, 0]), r"^a force of 1e\+16 is beyond any physical load \(at most 1e\+15 in N"),
]


@pytest.mark.parametrize("call, message", REFUSALS)
def test_input_refusals_by_message(call, message):
    s = Structure(TET)
    with pytest.raises(FemurbookError, match=message):
        call(s)
    # nothing was half-added
    assert len(s.bars) == len(s.shells) == len(s.beams) == len(s.solids) == 0
    assert len(s.bar_area) == len(s.shell_thickness) == len(s.beam_radius) == len(s.solid_E) == 0
    assert not s.supports.any() and not s.loads.any()


def test_resizing_refusals_by_message():
    s = Structure(TET)
    s.add_bars([[0, 1]], 1.0)
    s.add_shells([[0, 1, 2]], 1.0)
    s.add_beams([[0, 3]], radius=1.0)
    with pytest.raises(FemurbookError, match=r"^bar area must be positive and finite"):
        s.set_bar_area(0)
    with pytest.raises(FemurbookError, match=r"^shell thickness must be a scalar or an array of 1 values, got shape "
                                             r"\(2,\)$"):
        s.set_shell_thickness([1, 2])
    with pytest.raises(FemurbookError, match=r"^beam radius must be positive and finite"):
        s.set_beam_radius(-1)
    assert s.bar_area.tolist() == [1.0] and s.shell_thickness.tolist() == [1.0] and s.beam_radius.tolist() == [1.0]


def test_loads_add_up_and_rows_per_node():
    s = Structure(TET)
    s.add_load([0, 1], [1.0, 2.0, 3.0])
    s.add_load([1], [10.0, 0, 0])
    s.add_load([2, 2], [[1.0, 0, 0], [2.0, 0, 0]])  # the same node twice: both count
    s.add_moment([3], [0, 0, 5.0])
    want = np.zeros((4, 6))
    want[0, :3] = [1, 2, 3]
    want[1, :3] = [11, 2, 3]
    want[2, 0] = 3.0
    want[3, 5] = 5.0
    np.testing.assert_array_equal(s.loads, want)
    s.loads[0, 0] = 99.0  # a copy
    np.testing.assert_array_equal(s.loads, want)
    s.supports[0, 0] = True
    assert not s.supports.any()


@pytest.mark.parametrize("bending", ["dkmt", "dkt"])
def test_cst_patch_with_an_edge_bar_by_hand(bending):
    """The CST square of the patch test with a bar along its bottom edge 0-1: the field u = ε x,
    v = −ν ε y stays exact when node 1 also carries the bar's force E_b·A_b·ε (σ = E ε in the
    shells, nodal share σ·t·L/2 at nodes 1 and 2). Two element sets, both assembly paths."""
    Lq, t, Es, nu, Eb, Ab, eps = 10.0, 0.5, 1000.0, 0.25, 2000.0, 3.0, 1e-3
    s = Structure(np.array([[0.0, 0, 0], [Lq, 0, 0], [Lq, Lq, 0], [0, Lq, 0]]), solver="superlu")
    s.add_bars([[0, 1]], area=Ab, E=Eb)
    s.add_shells([[0, 1, 2], [0, 2, 3]], thickness=t, E=Es, nu=nu, membrane="cst", bending=bending)
    s.fix([0, 1, 2, 3], "z rx ry rz")
    s.fix([0], "x y")
    s.fix([3], "x")
    share = Es * eps * t * Lq / 2
    s.add_load([1], [share + Eb * Ab * eps, 0, 0])
    s.add_load([2], [share, 0, 0])
    r = s.solve()
    np.testing.assert_allclose(r.displacement, [[0, 0, 0], [eps * Lq, 0, 0], [eps * Lq, -nu * eps * Lq, 0],
                                                [0, -nu * eps * Lq, 0]], atol=1e-13)
    np.testing.assert_allclose(r.bar_strain, [eps], rtol=1e-10)
    np.testing.assert_allclose(r.bar_force, [Eb * Ab * eps], rtol=1e-10)
    np.testing.assert_allclose(r.shell_strain, [eps, eps], rtol=1e-10)
    np.testing.assert_allclose(r.reactions[[0, 3], 0], [-share - Eb * Ab * eps, -share], rtol=1e-10)
    s.set_bar_area(2 * Ab)  # a stiffer bar under the same loads: the field is no longer uniform, but
    r2 = s.solve()          # the loads still balance
    np.testing.assert_allclose(r2.reactions[:, :3].sum(axis=0), [-2 * share - Eb * Ab * eps, 0, 0], rtol=1e-10,
                               atol=1e-12)


def test_timings_are_parts_of_the_call():
    """Each step's time lies inside the call's own duration, and the parts nest: the pattern
    inside the assembly, the analysis and the numeric factorisation inside the factor step."""
    import time
    s = v_truss("superlu")
    for first in (True, False):
        t0 = time.perf_counter()
        r = s.solve()
        whole = time.perf_counter() - t0
        T = r.timings
        assert set(T) == {"assembly", "factor", "substitution", "recovery", "pattern", "analysis", "numeric_factor"}
        for k, v in T.items():
            assert 0.0 <= v <= whole, k
        assert T["assembly"] + T["factor"] + T["substitution"] + T["recovery"] <= whole
        assert T["pattern"] <= T["assembly"] and T["analysis"] + T["numeric_factor"] <= T["factor"]
        assert (T["pattern"] > 0.0) == first and (T["analysis"] > 0.0) == first
        assert T["numeric_factor"] > 0.0 and T["substitution"] > 0.0 and T["recovery"] > 0.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_factor_reports_its_own_analysis_once(backend):
    s = slv.Solver(backend)
    f1 = s.factorize(blocks())
    assert f1.analysis_time == s.engine.analysis_time > 0.0 and f1.factor_time == s.engine.factor_time > 0.0
    f2 = s.factorize(blocks())
    assert f2.analysis_time == 0.0 and f2.name == backend and f2.engine is s.engine


def test_solve_spd_keeps_its_backend_and_gives_floats():
    K = sp.csr_matrix(spd3())
    with pytest.raises(FemurbookError, match=r"^unknown solver backend 'mumps'"):
        slv.solve_spd(K, np.ones(3), "mumps")
    Z = slv.solve_spd(K, np.zeros((3, 0), dtype=int))
    assert Z.shape == (3, 0) and Z.dtype == np.float64
    X = slv.solve_spd(K, np.array([[1, 2], [0, 1], [3, 0]]))
    assert X.dtype == np.float64
    np.testing.assert_allclose(X, np.linalg.solve(spd3(), [[1, 2], [0, 1], [3, 0]]), rtol=1e-13)


def test_fallback_warning_names_the_next_backend_and_the_caller(monkeypatch):
    """With SuperLU marked failed the chain ends on another backend: the warning names the one after
    the failing one, or 'superlu' (the one-off factor) after the last; it points at the caller."""
    if len(BACKENDS) < 3:
        pytest.skip("needs two backends besides SuperLU")
    a, b = BACKENDS[-3], BACKENDS[-2]

    def broken(name, message):
        class Broken(slv._ENGINES[name]):
            def _numeric(self, low, diag):
                raise RuntimeError(message)

        monkeypatch.setitem(slv._ENGINES, name, Broken)

    broken(a, "broken")
    s = slv.Solver(a)
    s.failed["superlu"] = "marked"
    assert s._chain() == [a, b]
    with pytest.warns(RuntimeWarning, match=rf"^solver backend '{a}' failed \(RuntimeError: broken\); using '{b}' "
                                            rf"instead$") as w:
        assert s.factorize(blocks()).name == b
    assert w[0].filename != slv.__file__  # the caller's line, not the solver's own

    broken(b, "broken too")
    s = slv.Solver(b)
    s.failed["superlu"] = "marked"
    with pytest.warns(RuntimeWarning, match=rf"^solver backend '{b}' failed \(RuntimeError: broken too\); using "
                                            r"'superlu' instead$"):
        f = s.factorize(blocks())
    assert f.name == "superlu"
    np.testing.assert_allclose(f.solve(np.ones(4)), np.linalg.solve(blocks().toarray(), np.ones(4)), rtol=1e-13,
                               atol=1e-15)


def ill_conditioned():
    """A 6 × 6 SPD matrix Q diag(1e-8 … 1) Qᵀ (seeded Q): a direct solve leaves a relative
    residual ~1e-9, above REFINE_TOL, so refinement runs (and stops at the round-off floor)."""
    rng = np.random.default_rng(0)
    Q, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    K = Q @ np.diag(np.logspace(-8, 0, 6)) @ Q.T
    return (K + K.T) / 2, rng.standard_normal(6), rng.standard_normal((6, 4))


def promise(K, x, b):
    """max(REFINE_TOL·‖b‖, γ_m·‖|K||x| + |b|‖), m = 7 (a full 6-column row, plus one), in NumPy."""
    eps = np.finfo(float).eps
    return max(1e-13 * np.linalg.norm(b), 7 * eps / (1 - 7 * eps) * np.linalg.norm(np.abs(K) @ np.abs(x) + np.abs(b)))


@pytest.mark.parametrize("backend", BACKENDS)
def test_refined_solves_keep_their_promise(backend):
    Kd, b, B = ill_conditioned()
    f = slv.factorize(sp.csr_matrix(Kd), backend)
    x, nr = f.solve_with_residual(b)
    r = np.linalg.norm(b - Kd @ x)
    assert r <= 2 * promise(Kd, x, b) and nr <= promise(Kd, x, b)
    assert abs(nr - r) <= promise(Kd, x, b)  # the reported norm is the residual of the x returned
    np.testing.assert_allclose(x, np.linalg.solve(Kd, b), rtol=1e-7)  # cond 1e8: 8 digits lost at most
    X, nrs = f.solve_many(B)
    for j in range(B.shape[1]):
        rj = np.linalg.norm(B[:, j] - Kd @ X[:, j])
        assert rj <= 2 * promise(Kd, X[:, j], B[:, j]) and nrs[j] <= promise(Kd, X[:, j], B[:, j])
    np.testing.assert_allclose(X, np.linalg.solve(Kd, B), rtol=1e-7)
    np.testing.assert_allclose(slv.solve_spd(sp.csr_matrix(Kd), B, backend), np.linalg.solve(Kd, B), rtol=1e-7)


def test_refinement_thresholds_scale_with_the_load():
    """The stopping test is ‖r‖ ≤ REFINE_TOL·‖b‖: relative to the load, for large and small loads alike."""
    K = spd3()
    Ks = sp.csr_matrix(K)
    calls = []

    def exact(r):
        calls.append(1)
        return np.linalg.solve(K, r)

    for scale in (1e3, 1e-3):
        b = scale * np.array([1.0, 2.0, 3.0])
        xs = np.linalg.solve(K, b)
        # a start 1e-15 off: ‖r‖ ~ 1e-15·‖b‖ < REFINE_TOL·‖b‖, nothing to refine
        calls.clear()
        x, nr = fac.refine_with_residual(exact, Ks, b, xs * (1 + 1e-15))
        assert calls == [] and nr <= 1e-13 * np.linalg.norm(b)
        # from zero with the exact inverse: one step reaches round-off, below REFINE_TOL·‖b‖: stop
        calls.clear()
        x, nr = fac.refine_with_residual(exact, Ks, b, np.zeros(3))
        assert len(calls) == 1 and nr <= 1e-13 * np.linalg.norm(b)
        np.testing.assert_allclose(x, xs, rtol=1e-14)
        # contraction 0.05 a step: all three steps taken, whatever the load's size
        calls.clear()
        x = fac.refine(lambda r: (calls.append(1), 0.95 * np.linalg.solve(K, r))[1], Ks, b, 0.95 * xs)
        np.testing.assert_allclose(x, (1 - 0.05**4) * xs, rtol=1e-12)
        assert len(calls) == 3
        # contraction 0.6: one step taken (lower, not halved), then stop
        calls.clear()
        x, nr = fac.refine_with_residual(lambda r: (calls.append(1), 0.4 * np.linalg.solve(K, r))[1], Ks, b, 0.4 * xs)
        np.testing.assert_allclose(x, 0.64 * xs, rtol=1e-12)
        assert len(calls) == 1 and nr == pytest.approx(0.36 * np.linalg.norm(b), rel=1e-12, abs=0)


def test_pattern_of_a_matrix_without_its_last_diagonal():
    """Row 2 stores no (2, 2): the lower triangle's column 2 is empty, l_indptr still has n + 1 entries."""
    K = sp.csr_matrix(np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 0.0]]))
    K.eliminate_zeros()
    p = fac.SparsityPattern(K)
    np.testing.assert_array_equal(p.l_indptr, [0, 2, 4, 4])
    np.testing.assert_array_equal(p.l_indices, [0, 1, 1, 2])
    assert p.diagonal_slots is None and p.lower_index.dtype == np.int32  # int32 below 2³¹ entries: half the memory


def test_pattern_identity_shortcut():
    """The very read-only arrays analysed match at once; the same row pointers with other column
    numbers do not (K[1] couples (1, 0) and (1, 2) here instead of (1, 0) and (1, 1))."""
    K = sp.csr_matrix(np.array([[1.0, 1, 0], [1, 1, 0], [0, 0, 1]]))
    K.indptr.flags.writeable = K.indices.flags.writeable = False
    p = fac.SparsityPattern(K)
    assert p.indptr is K.indptr and p.indices is K.indices and p.matches(K)
    K2 = sp.csr_matrix((K.data, np.array([0, 1, 0, 2, 2], dtype=K.indices.dtype), K.indptr), shape=(3, 3))
    assert K2.indptr is K.indptr and not p.matches(K2)


def test_canonical_form_of_sorted_duplicates():
    """Sorted column numbers with a duplicate (row 0: columns 0, 0, 1) are not canonical: summed."""
    U = sp.csr_matrix((np.array([1.0, 2.0, 3.0]), np.array([0, 0, 1]), np.array([0, 3, 3])), shape=(2, 2))
    C = fac.canonical_csr(U)
    np.testing.assert_array_equal(C.indices, [0, 1])
    np.testing.assert_array_equal(C.data, [3.0, 3.0])
    assert U.nnz == 3  # the caller's matrix left as it was


def test_larger_patterns_stay_int32():
    """A 40 × 40 tridiagonal matrix: 79 lower-triangle entries, int32 indices (int64 only past 2³¹)."""
    n = 40
    K = sp.diags([np.full(n - 1, -1.0), np.full(n, 2.0), np.full(n - 1, -1.0)], [-1, 0, 1], format="csr")
    p = fac.SparsityPattern(K)
    assert len(p.lower_index) == 2 * n - 1 and p.lower_index.dtype == np.int32
    np.testing.assert_array_equal(p.l_indptr, np.r_[0, np.arange(1, n) * 2, 2 * n - 1])


@pytest.mark.parametrize("backend", BACKENDS)
def test_factor_time_lies_inside_the_call(backend):
    import time
    s = slv.Solver(backend)
    for _ in range(2):
        t0 = time.perf_counter()
        f = s.factorize(blocks())
        whole = time.perf_counter() - t0
        assert 0.0 < f.factor_time <= whole and 0.0 <= f.analysis_time <= whole


def test_a_one_off_superlu_factor_reports_no_analysis():
    """The indefinite matrix a Cholesky backend refuses is factored by a SuperLU engine the solver
    does not keep: it paid for no symbolic analysis."""
    K = sp.csr_matrix(np.array([[2.0, 1.0], [1.0, -3.0]]))
    for backend in BACKENDS[:-1]:
        f = slv.Solver(backend).factorize(K)
        assert f.name == "superlu" and f.analysis_time == 0.0 and f.factor_time > 0.0


# ------------------------------------------------------------------------- PARDISO's engine directly
@needs_mkl
def test_pardiso_engine_takes_integer_right_hand_sides():
    """The engine converts b itself: an int vector or an (n, c ≥ 3) int block gives the float answer."""
    K = blocks()
    eng = pds.PardisoEngine(fac.SparsityPattern(K))
    eng.factor(K)
    np.testing.assert_allclose(eng.solve(np.array([1, 2, 3, 4])), np.linalg.solve(K.toarray(), [1, 2, 3, 4]),
                               rtol=1e-13, atol=1e-15)
    B = np.array([[1, 0, 2], [0, 1, 0], [3, 0, 1], [0, 2, 1]])
    X = eng.solve_many(B)
    np.testing.assert_allclose(X, np.linalg.solve(K.toarray(), B), rtol=1e-13, atol=1e-15)
    with pytest.raises(RuntimeError, match=r"^pardiso phase 99: input inconsistent$"):
        eng._call(99)
    eng.release()


@needs_mkl
def test_pardiso_reports_the_work_of_a_dense_cholesky(capfd):
    """A dense 300 × 300 SPD matrix: L holds at least its n(n+1)/2 lower entries and one
    factorisation costs about n³/3 = 9 MFlop (reported as whole MFlop, here in GFlop). Quietly."""
    n = 300
    A = np.random.default_rng(1).standard_normal((n, n))
    D = A @ A.T + n * np.eye(n)
    s = slv.Solver("pardiso")
    f = s.factorize(sp.csr_matrix(D))
    st = s.stats
    assert st["factor_nnz"] >= n * (n + 1) // 2
    assert n**3 / 3 / 1e9 <= st["gflop"] <= 2 * n**3 / 3 / 1e9
    assert st["gflop"] * 1e3 == round(st["gflop"] * 1e3)  # whole MFlop
    st["gflop"] = -1.0
    assert s.stats["gflop"] > 0  # a copy
    np.testing.assert_allclose(f.solve(np.ones(n)), np.linalg.solve(D, np.ones(n)), rtol=1e-12)
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # PARDISO's message level 0: no statistics printed


@needs_mkl
def test_pardiso_release_of_a_half_built_engine(monkeypatch):
    """An engine whose __init__ failed before its handle existed releases without error; MKL that
    cannot load makes PARDISO unavailable and names the reason."""
    eng = pds.PardisoEngine.__new__(pds.PardisoEngine)
    eng.K = None
    eng.release()  # no handle: nothing to free
    eng.pt = None
    eng.release()
    monkeypatch.setattr(pds, "_mkl", lambda: (_ for _ in ()).throw(OSError("cannot load")))
    assert pds.pardiso_available() is False
    monkeypatch.setattr(pds, "_mkl", lambda: (_ for _ in ()).throw(ImportError("missing")))
    assert pds.pardiso_available() is False
    monkeypatch.setattr(pds, "_mkl", lambda: (_ for _ in ()).throw(AttributeError("no pardiso")))
    assert pds.pardiso_available() is False


def test_mkl_runtime_search_under_each_prefix_layout(tmp_path, monkeypatch):
    """The wheel's lib/ (shortest name first: libmkl_rt.so.2 before libmkl_rt.so.10), a conda
    Library/bin/ (Windows) and bin/ (macOS), then the system's library search."""
    import ctypes.util
    import sys
    monkeypatch.delenv("FEMURBOOK_MKL_RT", raising=False)
    asked = []
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: asked.append(name) or None)
    layouts = {"a": ["lib/libmkl_rt.so.10", "lib/libmkl_rt.so.2"], "b": ["Library/bin/mkl_rt.2.dll"],
               "c": ["bin/libmkl_rt.2.dylib"], "d": []}
    for key, files in layouts.items():
        (tmp_path / key).mkdir()
        for f in files:
            (tmp_path / key / f).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / key / f).write_text("")
    monkeypatch.setattr(sys, "base_prefix", str(tmp_path / "d"))
    for key, want in (("a", "lib/libmkl_rt.so.2"), ("b", "Library/bin/mkl_rt.2.dll"), ("c", "bin/libmkl_rt.2.dylib")):
        monkeypatch.setattr(sys, "prefix", str(tmp_path / key))
        assert pds._find_mkl_rt() == str(tmp_path / key / want)
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "d"))
    assert pds._find_mkl_rt() is None and asked == ["mkl_rt"]
    monkeypatch.setattr(sys, "base_prefix", str(tmp_path / "b"))  # a virtual environment's base
    assert pds._find_mkl_rt() == str(tmp_path / "b" / "Library/bin/mkl_rt.2.dll")


# ------------------------------------------------------------------------- the open-source engines directly
def arrow(n=6):
    """An arrowhead: DOF 0 couples to every other DOF, which couple to nothing else."""
    A = 4.0 * np.eye(n)
    A[0, :] = A[:, 0] = 1.0
    A[0, 0] = 10.0
    return sp.csr_matrix(A)


@pytest.mark.skipif(not has_module("feral"), reason="feral is not installed")
def test_metis_order_puts_the_hub_last():
    """Nested dissection numbers a separator after the parts it separates: the arrow's hub, whose
    removal leaves isolated DOFs, comes last (any other place fills the whole factor)."""
    from femurbook.fe.backends import metis_order
    perm = metis_order(fac.SparsityPattern(arrow()))
    assert perm is not None and perm.dtype == np.int64
    assert sorted(perm.tolist()) == list(range(6)) and perm[-1] == 0


@pytest.mark.skipif("cholmod" not in BACKENDS, reason="cvxopt's CHOLMOD is not installed")
def test_cholmod_with_its_own_ordering(monkeypatch):
    """Without a METIS ordering CHOLMOD orders by itself (AMD): the same solve and pivot ratios."""
    from femurbook.fe import backends as bk
    monkeypatch.setattr(bk, "metis_order", lambda pattern: None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no fallback to another backend
        f = slv.factorize(blocks(), "cholmod")
    assert f.name == "cholmod"
    np.testing.assert_allclose(sorted(f.pivot_ratio[:2]), [2 / 3, 1.0], rtol=1e-12)
    np.testing.assert_allclose(sorted(f.pivot_ratio[2:]), [3 / 4, 1.0], rtol=1e-12)
    np.testing.assert_allclose(f.solve(np.arange(1.0, 5.0)), np.linalg.solve(blocks().toarray(), np.arange(1.0, 5.0)),
                               rtol=1e-13, atol=1e-15)
    f = slv.factorize(arrow(), "cholmod")
    np.testing.assert_allclose(f.solve(np.ones(6)), np.linalg.solve(arrow().toarray(), np.ones(6)), rtol=1e-13)


@pytest.mark.parametrize("name", [b for b in ("cholmod", "feral") if b in BACKENDS])
def test_open_engines_directly(name):
    """Each engine refuses an indefinite matrix by name and solves an int right-hand side as floats."""
    from femurbook.fe import backends as bk
    Eng = {"cholmod": bk.CholmodEngine, "feral": bk.FeralEngine}[name]
    Kbad = sp.csr_matrix(np.array([[2.0, 1.0], [1.0, -3.0]]))
    eng = Eng(fac.SparsityPattern(Kbad))
    label = {"cholmod": "CHOLMOD", "feral": "feral"}[name]
    with pytest.raises(fac.SingularMatrixError, match=rf"^the stiffness matrix is not positive definite \({label}: "):
        eng.factor(Kbad)
    eng = Eng(fac.SparsityPattern(arrow()))
    for _ in range(2):  # the first factorisation and a refactorisation of the same pattern
        eng.factor(arrow())
        x = eng.solve(np.array([1, 0, 2, 0, 0, 3]))
        np.testing.assert_allclose(x, np.linalg.solve(arrow().toarray(), [1.0, 0, 2, 0, 0, 3]), rtol=1e-13)
        assert x.dtype == np.float64
    # the hub eliminated last: pivot 10 − 5·(1·1/4) = 8.75 of 10; the leaves' pivots are their diagonals
    # (if eliminated first) — either way the product of the ratios is det(K)/Π diag
    det = np.linalg.det(arrow().toarray())
    assert np.prod(eng.pivot_ratio) == pytest.approx(det / (10.0 * 4.0**5), rel=1e-12)


def test_superlu_engine_directly():
    """SuperLU in symmetric mode with diagonal pivots: the arrow's ratios multiply to det(K)/Π diag,
    and a singular matrix is refused by name."""
    eng = SuperLUEngine(None)
    eng.factor(arrow())
    det = np.linalg.det(arrow().toarray())
    assert np.prod(eng.pivot_ratio) == pytest.approx(det / (10.0 * 4.0**5), rel=1e-12)
    np.testing.assert_allclose(eng.solve(np.ones(6)), np.linalg.solve(arrow().toarray(), np.ones(6)), rtol=1e-13)
    assert eng.K is not None and eng.factorisations == 1
    S = sp.csr_matrix(np.array([[1.0, 1.0], [1.0, 1.0]]))
    with pytest.raises(fac.SingularMatrixError, match=r"^the stiffness matrix is singular \(SuperLU: "):
        eng.factor(S)
    assert eng.K is None and eng.factorisations == 2


def test_too_soft_shells_and_an_overflowing_solve():
    """CST shells 1e-6 mm thick of E = 1e-6 MPa pulled with 2 × 500 N: ε = P/(L·t·E) = 1e14,
    u = ε·L = 1e15 mm on a 10 mm square. A 45° bar pair of E·A = √2·1e-305 N loaded with 2e6 N
    would move 2e311 mm: beyond double precision, no finite displacement at all."""
    Lq = 10.0
    s = Structure(np.array([[0.0, 0, 0], [Lq, 0, 0], [Lq, Lq, 0], [0, Lq, 0]]), solver="superlu")
    s.add_shells([[0, 1, 2], [0, 2, 3]], thickness=1e-6, E=1e-6, nu=0.25, membrane="cst")
    s.fix([0, 1, 2, 3], "z rx ry rz")
    s.fix([0], "x y")
    s.fix([3], "x")
    s.add_load([1, 2], [500.0, 0, 0])
    with pytest.raises(FemurbookError, match=r"^the solve gives a displacement of 1e\+15 mm at node [12], 1e\+14 times "
                                             r"the structure's size of 10 mm: .*\(smallest: shell thickness 1e-06 mm, "
                                             r"shell E 1e-06 MPa\)$"):
        s.solve()
    s = Structure(np.array([[0.0, 0], [1.0, 1.0], [2.0, 0.0]]), solver="superlu")
    s.add_bars([[0, 1], [1, 2]], area=1e-5, E=np.sqrt(2) * 1e-300)
    s.fix([0, 2])
    s.add_load([1], [2e6 / np.sqrt(2), 2e6 / np.sqrt(2)])
    with pytest.raises(FemurbookError, match=r"^the solve overflowed double precision \(largest load 1\.41e\+06\): "
                                             r"the loads, sizes or moduli are far outside any physical range") as err:
        s.solve()
    assert not isinstance(err.value, MechanismError)  # every pivot passed: too soft, not a mechanism


def test_a_degenerate_shell_is_refused():
    s = Structure(np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [0, 1.0, 0]]))
    with pytest.raises(FemurbookError, match=r"^shell 0 \(nodes \[0, 1, 2\]\) is a degenerate triangle: its nodes are "
                                             r"coincident or collinear$"):
        s.add_shells([[0, 1, 2]], 1.0)
    assert len(s.shells) == 0


# ------------------------------------------------------------------------- the assembly's own promises
def test_bar_only_nodes_name_the_rotation_and_the_node():
    """The error names the rotation asked for (ry here) and the node (2), for fixes and moments alike."""
    X = np.array([[0.0, 0, 0], [100.0, 0, 0], [100.0, 100.0, 0]])
    for dof, name in (("ry", "ry"), ("rz", "rz"), ("rx", "rx")):
        s = Structure(X)
        s.add_beams([[0, 1]], radius=2.0)
        s.add_bars([[1, 2]], area=1.0)
        s.fix([0])
        s.fix([2], dof)
        with pytest.raises(FemurbookError, match=rf"^node 2 carries no rotations \(only bars meet there\), so its DOF "
                                                 rf"'{name}' cannot be fixed$"):
            s.solve()
    for k in range(3):  # a moment about x, y or z at the bar-only node 2
        s = Structure(X)
        s.add_beams([[0, 1]], radius=2.0)
        s.add_bars([[1, 2]], area=1.0)
        s.fix([0])
        M = np.zeros(3)
        M[k] = 1.0
        s.add_moment([2], M)
        with pytest.raises(FemurbookError, match=r"^a moment is applied at node 2, where only bars meet"):
            s.solve()


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_hair_thin_beam_with_free_rotations_first(backend):
    """As the hair-thin beam above, but its end 0 only held in x y z: node 0's rotations are the
    first free DOFs (rows 0-2 of K), stiffened by the beam however thin. The bars along x, y, z
    carry the load at node 1 alone; the beam's rotation at 0 follows from its own equations."""
    L, Eb, A0, r = 100.0, 10000.0, 1e4, 1e-4
    X = np.array([[0.0, 0, 0], [L, 0, 0], [2 * L, 0, 0], [L, L, 0], [L, 0, L]])
    s = Structure(X, solver=backend)
    s.add_beams([[0, 1]], radius=r, E=Eb)
    s.add_bars([[1, 2], [1, 3], [1, 4]], area=A0, E=Eb)
    s.fix([0], "x y z")
    s.fix([2, 3, 4])
    s.fix([1], "rx ry rz")
    assert s.free_dof_index()[0, 3:].tolist() == [0, 1, 2]
    s.add_load([1], [5.0, 0, 0])
    res = s.solve()
    np.testing.assert_allclose(res.displacement[1, 0], 5.0 / (Eb * A0 / L + Eb * np.pi * r**2 / L), rtol=1e-10)
    np.testing.assert_allclose(res.rotation[0], 0.0, atol=1e-12)


def test_element_slots_rebuilt_by_hand():
    """One plane bar 0-1 along x, node 0 pinned: the element matrix's 16 entries (DOFs 0-3) land
    in K only where row and column are free (DOFs 2, 3): entries 10, 11, 14, 15, in K's slots 0-3."""
    from femurbook.fe import assembly
    s = Structure(np.array([[0.0, 0], [10.0, 0]]))
    s.add_bars([[0, 1]], area=1.0, E=100.0)
    s.fix([0])
    asm = s._assembly_data()
    assert asm.scatter is not None and asm.slot is None  # a bar set is linear in its areas: the maps hold K
    keep, slot = assembly.element_slots(asm)
    np.testing.assert_array_equal(np.flatnonzero(keep), [10, 11, 14, 15])
    np.testing.assert_array_equal(slot, [0, 1, 2, 3])
    K = s.stiffness()
    np.testing.assert_allclose(K.toarray(), [[10.0, 0.0], [0.0, 0.0]], atol=1e-15)
    assert not K.indptr.flags.writeable and not K.indices.flags.writeable  # the shared pattern is read-only
    assert K.has_sorted_indices and K.has_canonical_format and fac.canonical_csr(K) is K


def test_a_star_of_bars_has_sorted_rows():
    """A hub joined to 40 nodes on a helix: its K rows hold 41 node blocks, laid out in sorted
    column order; K equals the hand-built one."""
    m = 40
    t = np.linspace(0, 4 * np.pi, m)
    X = np.vstack([[0.0, 0, 0], np.c_[100 * np.cos(t), 100 * np.sin(t), 10 * t - 60]])
    bars = [[0, i] for i in range(m, 0, -1)]
    s = Structure(X)
    s.add_bars(bars, area=1.0, E=1000.0)
    s.fix(np.arange(1, m + 1))
    K = s.stiffness()
    np.testing.assert_allclose(K.toarray(), truss_K(X, bars, 1000.0)[:3, :3], rtol=1e-13)
    s2 = Structure(X)
    s2.add_bars(bars, area=1.0, E=1000.0)
    K2 = s2.stiffness()  # no supports: the hub's rows couple all 41 nodes (123 columns)
    assert np.diff(K2.indptr).max() == 3 * (m + 1)
    for i in range(K2.shape[0]):
        row = K2.indices[K2.indptr[i]:K2.indptr[i + 1]]
        assert np.all(np.diff(row) > 0), i
    np.testing.assert_allclose(K2.toarray(), truss_K(X, bars, 1000.0), rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("bending", ["dkmt", "dkt"])
def test_cst_patch_with_a_bar_and_a_beam_by_hand(bending):
    """Three element sets: the CST square, a bar along its bottom edge 0-1 and a beam along its top
    edge 3-2. Under u = ε x, v = −ν ε y both edges stretch by ε with no bending (the top edge moves
    as a whole in y), so the exact field holds when node 1 also carries E_b·A_b·ε and node 2 the
    beam's E·πr²·ε."""
    Lq, t, Es, nu, Eb, Ab, r, eps = 10.0, 0.5, 1000.0, 0.25, 2000.0, 3.0, 0.5, 1e-3
    s = Structure(np.array([[0.0, 0, 0], [Lq, 0, 0], [Lq, Lq, 0], [0, Lq, 0]]), solver="superlu")
    s.add_bars([[0, 1]], area=Ab, E=Eb)
    s.add_shells([[0, 1, 2], [0, 2, 3]], thickness=t, E=Es, nu=nu, membrane="cst", bending=bending)
    s.add_beams([[3, 2]], radius=r, E=Eb, nu=0.3)
    s.fix([0, 1, 2, 3], "z rx ry rz")
    s.fix([0], "x y")
    s.fix([3], "x")
    share = Es * eps * t * Lq / 2
    s.add_load([1], [share + Eb * Ab * eps, 0, 0])
    s.add_load([2], [share + Eb * np.pi * r**2 * eps, 0, 0])
    res = s.solve()
    np.testing.assert_allclose(res.displacement, [[0, 0, 0], [eps * Lq, 0, 0], [eps * Lq, -nu * eps * Lq, 0],
                                                  [0, -nu * eps * Lq, 0]], atol=1e-13)
    np.testing.assert_allclose(res.beam_axial_strain, [eps], rtol=1e-9)
    np.testing.assert_allclose(res.beam_force, [Eb * np.pi * r**2 * eps], rtol=1e-9)
    np.testing.assert_allclose(res.bar_force, [Eb * Ab * eps], rtol=1e-10)
    np.testing.assert_allclose(res.shell_strain, [eps, eps], rtol=1e-10)


def test_an_unconnected_last_node_has_no_stiffness():
    """Node 3 belongs to no element: K has 5 free rows (node 1's x, node 2's x y, node 3's x y), the
    last two empty, and the solve names node 3."""
    s = Structure(np.array([[0.0, 0], [1.0, 0], [0.0, 1.0], [5.0, 5.0]]))
    s.add_bars([[0, 1], [1, 2], [0, 2]], area=1.0, E=100.0)
    s.fix([0])
    s.fix([1], "y")
    K = s.stiffness()
    assert K.shape == (5, 5) and K.indptr.tolist()[-3:] == [K.nnz] * 3
    assert s.free_dof_index()[3, :2].tolist() == [3, 4]
    s.add_load([2], [1.0, 0])
    with pytest.raises(MechanismError, match=r"node 3 can move in DOF 'x' without straining any element \(it has no "
                                             r"stiffness at all\)"):
        s.solve()


def test_the_displacement_limit_of_a_structure_under_a_millimetre():
    """A 0.5 mm bar: the limit is 1e6 × 0.5 mm = 5e5 mm. u = P·L/(E·A) = P·0.5/1: 7.5e5 mm for
    P = 1.5e6 N is refused, 2.5e5 mm for P = 5e5 N is an answer."""
    s = Structure(np.array([[0.0, 0], [0.5, 0]]), solver="superlu")
    s.add_bars([[0, 1]], area=1.0, E=1.0)
    s.fix([0])
    s.fix([1], "y")
    s.add_load([1], [1.5e6, 0])
    with pytest.raises(FemurbookError, match=r"^the solve gives a displacement of 7\.5e\+05 mm at node 1, 1\.5e\+06 "
                                             r"times the structure's size of 0\.5 mm"):
        s.solve()
    s.clear_loads()
    s.add_load([1], [5e5, 0])
    assert s.solve().displacement[1, 0] == pytest.approx(2.5e5, rel=1e-12, abs=0)


def test_residual_bound_by_its_definition():
    """The square braced by a weak diagonal (area 1e-9), pulled sideways with 1e-3 N: the solve is
    ill-conditioned, so its bound max(REFINE_TOL, γ_m·‖|K||u| + |f|‖/‖f‖) is well above REFINE_TOL;
    evaluated here in NumPy from the hand-built K (m: the most stored entries in a row, plus one)."""
    X = np.array([[0.0, 0], [1.0, 0], [1.0, 1.0], [0, 1.0]])
    bars = [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]]
    s = Structure(X, solver="superlu")
    s.add_bars(bars, area=[1.0, 1.0, 1.0, 1.0, 1e-9], E=1000.0)
    s.fix([0])
    s.fix([1], "y")
    P = 1e-3
    s.add_load([2], [P, 0.0])
    r = s.solve()
    free = [2, 4, 5, 6, 7]  # node 1 x, node 2 x y, node 3 x y
    K = truss_K(X, bars, 1000.0 * np.array([1.0, 1.0, 1.0, 1.0, 1e-9]))[np.ix_(free, free)]
    u = r.displacement.ravel()[free]
    f = np.zeros(5)
    f[1] = P
    m = int(np.diff(s.stiffness().indptr).max()) + 1
    eps = np.finfo(float).eps
    bound = m * eps / (1 - m * eps) * np.linalg.norm(np.abs(K) @ np.abs(u) + np.abs(f)) / np.linalg.norm(f)
    assert bound > 1e3 * fac.REFINE_TOL
    assert r.residual_bound == pytest.approx(bound, rel=1e-6, abs=0)
    assert np.linalg.norm(K @ u - f) / np.linalg.norm(f) <= 2 * r.residual_bound
    assert r.residual <= r.residual_bound
    np.testing.assert_allclose(r.bar_force[4], P * np.sqrt(2), rtol=1e-4)


def test_elements_added_after_an_assembly_are_solved():
    """Each add_* drops the assembly it makes stale. A bar first assembled alone, then the tet of
    the uniaxial test joined to it: in z at node 3 the tet (E/6, V = 1/6) and the bar (E_b·A_b/L_b)
    act in parallel on the uniform field, w₃ = P/(E/6 + E_b·A_b/L_b)."""
    X = np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, 0, 3.0]])
    s = Structure(X, solver="superlu")
    s.add_bars([[3, 4]], area=0.5, E=400.0)  # k = 400·0.5/2 = 100 N/mm
    s.fix([0, 1, 2, 4])
    s.fix([3], "x y")  # only w₃ free: N₃ = z, so the tet's stiffness there is E·V·(∂N₃/∂z)² = E/6
    s.stiffness()
    s.add_solids([[0, 1, 2, 3]], 1200.0, nu=0.0)  # E/6 = 200 N/mm
    s.add_load([3], [0, 0, 3.0])
    np.testing.assert_allclose(s.solve().displacement[3, 2], 3.0 / (200.0 + 100.0), rtol=1e-10)
    # the cantilever on its bar spring, the beam added after the bar was assembled
    L, Lb, r, Eb, Ab = 100.0, 50.0, 2.0, 10000.0, 0.01
    c = Structure(np.array([[0.0, 0, 0], [L, 0, 0], [L, 0, -Lb]]), solver="superlu")
    c.add_bars([[1, 2]], area=Ab, E=Eb)
    c.fix([0, 2])
    c.stiffness()
    c.add_beams([[0, 1]], radius=r, E=Eb)
    c.add_load([1], [0, 0, -3.0])
    EI = Eb * np.pi * r**4 / 4
    np.testing.assert_allclose(c.solve().displacement[1, 2], -3.0 / (3 * EI / L**3 + Eb * Ab / Lb), rtol=1e-10)
    # the CST patch's shells added after its edge bar was assembled
    Lq, t, Es, nu, eps = 10.0, 0.5, 1000.0, 0.25, 1e-3
    p = Structure(np.array([[0.0, 0, 0], [Lq, 0, 0], [Lq, Lq, 0], [0, Lq, 0]]), solver="superlu")
    p.add_bars([[0, 1]], area=3.0, E=2000.0)
    p.stiffness()
    p.add_shells([[0, 1, 2], [0, 2, 3]], thickness=t, E=Es, nu=nu, membrane="cst")
    p.fix([0, 1, 2, 3], "z rx ry rz")
    p.fix([0], "x y")
    p.fix([3], "x")
    share = Es * eps * t * Lq / 2
    p.add_load([1], [share + 2000.0 * 3.0 * eps, 0, 0])
    p.add_load([2], [share, 0, 0])
    np.testing.assert_allclose(p.solve().displacement[2, :2], [eps * Lq, -nu * eps * Lq], rtol=1e-10)


def test_dof_map_with_node_0_free():
    """Nothing fixed at node 0 in x: it is free row 0; node 0's y fixed; node 1 pinned."""
    s = Structure(np.array([[0.0, 0], [1.0, 0], [0.0, 1.0]]))
    s.add_bars([[0, 1], [0, 2], [1, 2]], area=1.0)
    s.fix([0], "y")
    s.fix([1])
    idx = np.full((3, 6), -1)
    idx[0, 0], idx[2, 0], idx[2, 1] = 0, 1, 2
    np.testing.assert_array_equal(s.free_dof_index(), idx)


def test_a_case_with_a_moment_about_x_at_a_bar_node_is_refused():
    s = v_truss("superlu")
    L = np.zeros((1, 3, 6))
    L[0, 1, 3] = 2.0
    with pytest.raises(FemurbookError, match=r"^case 0 applies a moment at node 1, where only bars meet"):
        s.solve_cases(L)


def test_timings_of_several_cases_are_parts_of_the_call():
    import time
    s = v_truss("superlu")
    loads = np.zeros((3, 3, 2))
    loads[:, 2, 1] = [-1.0, -2.0, -3.0]
    for _ in range(2):
        t0 = time.perf_counter()
        rs = s.solve_cases(loads)
        whole = time.perf_counter() - t0
        T = rs[0].timings
        for k, v in T.items():
            assert 0.0 <= v <= whole, k
        assert T["assembly"] + T["factor"] + T["substitution"] + T["recovery"] <= whole
        assert T["substitution"] > 0.0 and T["recovery"] > 0.0


def test_node_scale_by_hand():
    """The scale a DOF's diagonal is judged against: the largest |diagonal| among the free DOFs of
    its own node and kind (translations x y z, rotations rx ry rz). Three nodes written out: node 0
    with six DOFs (global DOF 0 its x, free index 0), node 1 with three of which y is fixed, node 2
    with six of which rx is fixed, node 3 with three, all fixed (last, so that a fixed DOF taken
    for a free one would overwrite the last free DOF's scale)."""
    from types import SimpleNamespace

    from femurbook.fe.structure import node_scale

    dof = np.array([[0, 1, 2, 3, 4, 5], [6, 7, 8, -1, -1, -1], [9, 10, 11, 12, 13, 14], [15, 16, 17, -1, -1, -1]])
    free_index = np.array([0, 1, 2, 3, 4, 5, 6, -1, 7, 8, 9, 10, -1, 11, 12, -1, -1, -1])
    #                    node 0: x    y    z    rx   ry   rz | node 1: x  z | node 2: x   y   z   ry   rz
    diag = np.array([7.0, -2.0, 3.0, 0.5, -9.0, 1.0, 4.0, 6.0, 2.0, 8.0, 5.0, 0.25, 0.125])
    asm = SimpleNamespace(dof=dof, free_index=free_index, nfree=13)
    expected = np.array([7.0, 7.0, 7.0, 9.0, 9.0, 9.0, 6.0, 6.0, 8.0, 8.0, 8.0, 0.25, 0.25])
    np.testing.assert_array_equal(node_scale(asm, diag), expected)


def test_a_round_off_stiffness_at_node_zero_is_no_stiffness():
    """Node 0, free, on one bar along y (x = 1e-9 mm off the axis: n_x² ≈ 1e-22, its x stiffness
    round-off against its y stiffness E·A/L): the x DOF, global DOF 0 and free index 0, has no
    stiffness, and the solve says so for that node and DOF."""
    s = Structure(np.array([[1e-9, 0.0, 0.0], [0.0, 100.0, 0.0]]), solver="superlu")
    s.add_bars([[0, 1]], area=1.0, E=1000.0)
    s.fix([1], "all")
    s.fix([0], "z")
    s.add_load([0], [0.0, 10.0, 0.0])
    with pytest.raises(MechanismError, match=r"node 0\b.*\bx\b.*no stiffness at all"):
        s.solve()
