"""Structure bookkeeping, re-sizing and bad input (each error names the problem)."""
import numpy as np
import pytest

from femurbook import FemurbookError
from femurbook import MechanismError
from femurbook import Structure
from femurbook.fe import assembly
from femurbook.method.network import knn_bars


def cube_network(n=60, seed=1):
    rng = np.random.default_rng(seed)
    X = rng.random((n, 3)) * 10.0
    return X, knn_bars(X, 8)


def test_random_network_resize_matches_fresh_build():
    X, bars = cube_network()
    rng = np.random.default_rng(2)
    A1, A2 = rng.uniform(0.1, 2.0, len(bars)), rng.uniform(0.1, 2.0, len(bars))
    base = np.flatnonzero(X[:, 2] < 2.0)
    top = np.flatnonzero(X[:, 2] > 8.0)

    def build(area):
        s = Structure(X)
        s.add_bars(bars, area)
        s.fix(base)
        s.add_load(top, [1.0, -2.0, -5.0])
        return s

    s = build(A1)
    s.solve()
    s.set_bar_area(A2)
    r_resized = s.solve()
    r_fresh = build(A2).solve()
    assert np.allclose(r_resized.displacement, r_fresh.displacement, rtol=1e-12, atol=0)
    assert r_resized.residual <= r_resized.residual_bound
    F = s.loads[:, :3]
    assert np.allclose((F + r_resized.reactions[:, :3]).sum(0), 0.0, atol=1e-9 * np.abs(F).sum())


def test_fixed_subset_of_dofs_and_reactions():
    nodes = np.array([[0.0, 0, 0], [100.0, 0, 0]])
    s = Structure(nodes)
    s.add_bars([[0, 1]], area=10.0, E=200000.0)
    s.fix([0], "all")
    s.fix([1], "y z")
    s.add_load([1], [1000.0, 0, 0])
    r = s.solve()
    assert r.displacement[1, 0] == pytest.approx(1000.0 * 100.0 / (200000.0 * 10.0), rel=1e-12)
    assert r.reactions[0, 0] == pytest.approx(-1000.0, rel=1e-12)
    assert np.allclose(r.rotation, 0.0)


@pytest.mark.parametrize(
    "setup, message",
    [
        (lambda s: s.add_bars([[0, 7]], 1.0), "unknown node id 7"),
        (lambda s: s.add_bars([[0, -1]], 1.0), "unknown node id -1"),
        (lambda s: s.add_bars([[0, 1], [1, 0]], 1.0), "duplicate bar"),
        (lambda s: s.add_bars([[0, 3]], 1.0), "zero-length"),
        (lambda s: s.add_bars([[0, 1]], 0.0), "bar area must be positive"),
        (lambda s: s.add_bars([[0, 1]], np.nan), "bar area must be positive and finite"),
        (lambda s: s.add_bars([[0, 1]], 1.0, E=-5.0), "Young's modulus"),
        (lambda s: s.add_shells([[0, 1, 2]], 1.0, nu=0.5), "Poisson's ratio"),
        (lambda s: s.add_shells([[0, 1, 2]], 1.0, nu=-1.0), "Poisson's ratio"),
        (lambda s: s.add_shells([[0, 1, 4]], 1.0), "degenerate triangle"),
        (lambda s: s.add_shells([[0, 1, 2]], -0.1), "shell thickness must be positive"),
        (lambda s: s.add_load([0], [np.inf, 0, 0]), "NaN or infinite"),
        (lambda s: s.add_load([9], [1.0, 0, 0]), "unknown node id 9"),
        (lambda s: s.fix([0], "x w"), "unknown DOF 'w'"),
        (lambda s: s.add_load([0, 1], np.ones((3, 3))), "must have shape"),
    ],
)
def test_bad_input_is_named(setup, message):
    nodes = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0], [0.0, 0, 0], [2.0, 0, 0]])
    s = Structure(nodes)
    with pytest.raises(FemurbookError, match=message):
        setup(s)


def test_bad_nodes():
    with pytest.raises(FemurbookError, match="non-finite"):
        Structure([[0.0, 0, 0], [np.nan, 0, 0]])
    with pytest.raises(FemurbookError, match=r"\(n, 3\) or \(n, 2\)"):
        Structure(np.zeros((4, 4)))


def test_unsupported_structure_is_a_mechanism():
    X, bars = cube_network()
    s = Structure(X)
    s.add_bars(bars, 1.0)
    s.add_load([0], [1.0, 0, 0])
    with pytest.raises(MechanismError, match=r"node \d+ can move in DOF '(x|y|z)'"):
        s.solve()


def test_planar_bars_in_3d_leave_out_of_plane_free():
    """A plane truss modelled with 3D nodes has no out-of-plane stiffness: name the node and 'z'."""
    nodes = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1.0, 0]])
    s = Structure(nodes)
    s.add_bars([[0, 2], [1, 2]], 1.0)
    s.fix([0, 1])
    s.add_load([2], [1.0, 0, 0])
    with pytest.raises(MechanismError, match="node 2 can move in DOF 'z'"):
        s.solve()


def test_thin_bars_hold_a_node_beside_a_far_stiffer_element():
    """A node held only by near-zero bars is no mechanism because something else is stiff.

    The adapted femur has nodes whose every bar is removed (radius 0.001 mm) and, elsewhere,
    elements over 1e14 times as stiff (a sliver of micrometre edges). Here: node 0 tied by three
    bars (a = 1e-6 mm², L = 10 mm) along x, y, z to fixed nodes; node 4 by one bar of
    A = 1e5 mm², l = 1e-3 mm: stiffnesses E a/L = 1e-4 and E A/l = 1e11 N/mm. By hand:
    u0 = P L/(E a), u4 = Q l/(E A)."""
    E, a, L, A, ell, P, Q = 1000.0, 1e-6, 10.0, 1e5, 1e-3, 1e-3, 1.0
    X = np.array([[0.0, 0, 0], [L, 0, 0], [0, L, 0], [0, 0, L], [20.0, 0, 0], [20.0 + ell, 0, 0]])
    s = Structure(X)
    s.add_bars([[0, 1], [0, 2], [0, 3], [4, 5]], [a, a, a, A], E=E)
    s.fix([1, 2, 3, 5])
    s.fix([4], "y z")
    s.add_load([0, 4], [[P, 0, 0], [-Q, 0, 0]])
    u = s.solve().displacement[:, :3]
    assert u[0] == pytest.approx([P * L / (E * a), 0.0, 0.0], rel=1e-9, abs=1e-12)
    assert u[4, 0] == pytest.approx(-Q * ell / (E * A), rel=1e-9)


def test_collinear_chain_is_a_mechanism():
    """Two collinear bars: the middle node can move sideways without straining them."""
    nodes = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    s = Structure(nodes)
    s.add_bars([[0, 1], [1, 2]], 1.0)
    s.fix([0, 2])
    s.add_load([1], [1.0, 0.0])
    with pytest.raises(MechanismError, match="node 1 can move in DOF 'y'"):
        s.solve()


def test_rotation_fix_and_moment_need_shell_nodes():
    nodes = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    s = Structure(nodes)
    s.add_bars([[0, 1]], 1.0)
    s.fix([0, 1], "rx")
    with pytest.raises(FemurbookError, match="carries no rotations"):
        s.solve()
    s = Structure(nodes)
    s.add_bars([[0, 1]], 1.0)
    s.fix([0])
    s.add_moment([1], [0, 0, 1.0])
    with pytest.raises(FemurbookError, match="moments need shell nodes"):
        s.solve()


def test_resizing_checks_length_and_values():
    X, bars = cube_network()
    s = Structure(X)
    s.add_bars(bars, 1.0)
    with pytest.raises(FemurbookError, match=f"array of {len(bars)} values"):
        s.set_bar_area(np.ones(3))
    with pytest.raises(FemurbookError, match="entry 5"):
        a = np.ones(len(bars))
        a[5] = -1
        s.set_bar_area(a)
    with pytest.raises(FemurbookError, match="no elements"):
        Structure(X).solve()


def test_deterministic():
    X, bars = cube_network()

    def run():
        s = Structure(X)
        s.add_bars(bars, np.linspace(0.1, 2.0, len(bars)))
        s.fix(np.flatnonzero(X[:, 2] < 2.0))
        s.add_load(np.flatnonzero(X[:, 2] > 8.0), [0.0, 0.0, -1.0])
        return s.solve().displacement

    assert np.array_equal(run(), run())


def test_free_dof_index_maps_nodes_to_stiffness_rows():
    # a bar along x fixed at node 0, plus a shell node set: bar-only nodes have no rotations
    X = np.array([[0.0, 0, 0], [10.0, 0, 0], [10.0, 10, 0], [0.0, 10, 0]])
    s = Structure(X)
    s.add_bars([[0, 1], [1, 3]], area=2.0, E=1000.0)
    s.add_shells([[1, 2, 3]], 0.5)
    s.fix([0])
    s.fix([3], "z rx")
    m = s.free_dof_index()
    assert m.shape == (4, 6)
    assert np.all(m[0] == -1)                             # fully fixed
    assert m[3, 2] == -1 and m[3, 3] == -1 and m[3, 4] >= 0  # fixed subset
    free = np.sort(m[m >= 0])
    assert np.array_equal(free, np.arange(s.stiffness().shape[0]))  # a bijection onto the rows
    # the x-x entry of node 1 gets the bar's EA/L plus the shell's membrane part
    K = s.stiffness()
    assert K[m[1, 0], m[1, 0]] > 2.0 * 1000.0 / 10.0


def _mixed_structure(bending):
    """Bars, shells and beams sharing nodes (shell and beam rotations meet at node 2)."""
    X = np.array([[0.0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10], [5, 5, 20], [-5, 0, 30], [8, 9, 3]])
    s = Structure(X)
    s.add_shells([[0, 1, 2], [1, 6, 2]], thickness=[1.0, 0.7], bending=bending)
    s.add_beams([[2, 3], [3, 4]], radius=[1.0, 0.6])
    s.add_bars([[4, 5], [3, 5], [2, 5], [6, 3]], area=[1.0, 2.0, 0.5, 1.5])
    s.fix([0, 1])
    return s


@pytest.mark.parametrize("bending", ["dkt", "dkmt"])
def test_element_sets_behind_one_interface(bending):
    """Every element kind through the same interface: its matrices from its size terms, K_e·u_e from
    ``nodal_forces`` (closed form for beams), and K equal to a dense element-by-element assembly."""
    from femurbook.fe import assembly

    s = _mixed_structure(bending)
    asm = s._assembly_data()
    sizes = s._sizes(asm)
    assert [es.kind for es in asm.sets] == ["bars", "shells", "beams"]
    rng = np.random.default_rng(2)
    K_dense = np.zeros((asm.total, asm.total))
    for es, size, edof in zip(asm.sets, sizes, asm.edofs):
        M = es.matrices(size)
        assert M.shape == (len(es), edof.shape[1], edof.shape[1])
        np.testing.assert_allclose(M, np.transpose(M, (0, 2, 1)), rtol=0, atol=1e-12 * np.abs(M).max())
        if es.linear:
            summed = sum(c[:, None, None] * k for c, k in zip(es.coefficients(size), es.unit_terms()))
            np.testing.assert_allclose(M, summed, rtol=1e-14, atol=0)
        u = rng.normal(size=edof.shape)
        np.testing.assert_allclose(es.nodal_forces(size, u), np.einsum("eij,ej->ei", M, u),
                                   rtol=1e-10, atol=1e-10 * np.abs(M).max())
        for e in range(len(es)):  # the textbook loop, as an independent assembly
            K_dense[np.ix_(edof[e], edof[e])] += M[e]
    free = ~asm.fixed
    K = s.stiffness().toarray()
    np.testing.assert_allclose(K, K_dense[np.ix_(free, free)], rtol=0, atol=1e-12 * np.abs(K).max())
    assert (asm.scatter is None) == (bending == "dkmt")  # shear-flexible bending is not linear in t³
    assert np.array_equal(assembly.stiffness(asm, sizes).toarray(), K)


@pytest.mark.parametrize("bending", ["dkt", "dkmt"])
def test_reactions_from_the_elements_at_supports(bending):
    """K u at the supported DOFs from only the elements touching a support equals the full
    dense product K_full·u there (every element kind at a support: shells at 0, 1, a beam and
    a bar at 4, bars only at 5), and the subsets leave out the elements away from supports."""
    from femurbook.fe import assembly

    s = _mixed_structure(bending)
    s.fix([4, 5], "x y z")
    asm = s._assembly_data()
    sizes = s._sizes(asm)
    K_full = np.zeros((asm.total, asm.total))
    for es, size, edof in zip(asm.sets, sizes, asm.edofs):
        for e, M in enumerate(es.matrices(size)):
            K_full[np.ix_(edof[e], edof[e])] += M
    for es, edof, which in zip(asm.sets, asm.edofs, asm.supported):
        np.testing.assert_array_equal(which, np.flatnonzero(asm.fixed[edof].any(axis=1)))
    assert [len(w) for w in asm.supported] == [3, 2, 1]  # of 4 bars, 2 shells, 2 beams
    u = np.random.default_rng(5).normal(size=asm.total)
    f = assembly.internal_forces(asm, sizes, u)
    expect = K_full @ u
    np.testing.assert_allclose(f[asm.fixed], expect[asm.fixed], rtol=1e-12, atol=1e-12 * np.abs(expect).max())


def _assert_pattern_by_entries(asm):
    keep, indices, indptr, slot = _pattern_by_entries(asm)
    got = dict(zip(("keep", "slot"), assembly.element_slots(asm)), indices=asm.indices, indptr=asm.indptr)
    for name, want in (("keep", keep), ("indices", indices), ("indptr", indptr), ("slot", slot)):
        np.testing.assert_array_equal(got[name], want, err_msg=name)


def _pattern_by_entries(asm):
    """The pattern as it was built before the node-pair construction: every kept element entry
    a key row·n + column, ``np.unique`` gives the sorted CSR and each entry's slot."""
    rows = np.concatenate([asm.free_index[e][:, :, None].repeat(e.shape[1], 2).ravel() for e in asm.edofs])
    cols = np.concatenate([asm.free_index[e][:, None, :].repeat(e.shape[1], 1).ravel() for e in asm.edofs])
    keep = (rows >= 0) & (cols >= 0)
    ukey, slot = np.unique(rows[keep] * asm.nfree + cols[keep], return_inverse=True)
    indptr = np.searchsorted(ukey // asm.nfree, np.arange(asm.nfree + 1))
    return keep, ukey % asm.nfree, indptr, slot


@pytest.mark.parametrize("supports", ["shells", "mixed"])
def test_node_pair_pattern_equals_the_entry_by_entry_one(supports):
    """K's CSR structure and the slot of every element entry from node pairs equal those of the
    entry-by-entry construction on bars, shells and beams sharing nodes (a bar between two
    rotational nodes couples their translations only), with supports at shell, beam and bar nodes."""
    s = _mixed_structure("dkt")
    s.add_bars([[0, 2], [1, 4]], area=0.3)  # between rotational nodes; a shell node to a beam node
    if supports == "mixed":
        s.fix([4], "x z rx")
        s.fix([5], "y")
    _assert_pattern_by_entries(s._assembly_data())


def test_node_pair_pattern_of_a_plane_truss_with_a_loose_node():
    """The same in a plane: two DOFs a node, and a node no bar touches (its row stays empty)."""
    X = np.array([[0.0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [5, 5]])
    s = Structure(X)
    s.add_bars([[0, 1], [1, 2], [3, 4], [0, 4], [1, 3], [2, 4], [1, 4]], area=1.0)
    s.fix([0], "all")
    s.fix([2], "y")
    _assert_pattern_by_entries(s._assembly_data())
