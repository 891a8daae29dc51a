"""Closed-form answers for the bar element and the shared element geometry (femurbook.fe.bars,
femurbook.fe.geometry): k = (E·A/L) [[n nᵀ, −n nᵀ], [−n nᵀ, n nᵀ]], ε = n·(u_b − u_a)/L, N = E·A·ε,
a triangle's area ½|(x1 − x0) × (x2 − x0)|, worked out by hand for 3-4-5 bars and right triangles."""
import numpy as np
import pytest

from femurbook.fe import bars, geometry


def test_bar_stiffness_of_a_3_4_5_bar_by_hand():
    """From (1, 2, 3) to (4, 6, 3): L = 5, n = (0.6, 0.8, 0); E = 200 MPa, A = 2 mm²: E·A/L = 80 N/mm.
    n nᵀ = [[0.36, 0.48, 0], [0.48, 0.64, 0], [0, 0, 0]]."""
    k = bars.bar_stiffness([1, 2, 3], [4, 6, 3], 200.0, 2.0)
    nn = np.array([[0.36, 0.48, 0], [0.48, 0.64, 0], [0, 0, 0]])
    np.testing.assert_allclose(k, 80.0 * np.block([[nn, -nn], [-nn, nn]]), rtol=1e-14, atol=1e-12)
    # a stretch of δ along the bar at end b pulls end b with E·A·δ/L along n and end a back
    f = k @ np.r_[0, 0, 0, 0.6 * 0.01, 0.8 * 0.01, 0]
    np.testing.assert_allclose(f, [-0.48, -0.64, 0, 0.48, 0.64, 0], atol=1e-12)
    # a plane bar (0, 0)-(0, 2), E = 10, A = 3: E·A/L = 15 along y only
    np.testing.assert_allclose(bars.bar_stiffness([0, 0], [0, 2], 10.0, 3.0),
                               15.0 * np.array([[0, 0, 0, 0], [0, 1, 0, -1], [0, 0, 0, 0], [0, -1, 0, 1]]), atol=1e-14)


def test_bar_axial_by_hand():
    """L = 5 along (0.6, 0.8, 0); u_b - u_a = (0.03, 0.04, 0) + a sideways (0, 0, 0.2):
    ε = (3·0.03 + 4·0.04)/25 = 0.01, N = 200·2·0.01 = 4 N."""
    e, N = bars.bar_axial([1, 2, 3], [4, 6, 3], [0.01, 0.0, -0.1], [0.04, 0.04, 0.1], 200.0, 2.0)
    assert type(e) is float and e == pytest.approx(0.01, rel=1e-12) and N == pytest.approx(4.0, rel=1e-12)
    e2, N2 = bars.bar_axial([0, 0, 0], [0, 0, 2], [0, 0, 0.002], [0, 0, 0], 1000.0, 0.5)
    assert e2 == pytest.approx(-0.001) and N2 == pytest.approx(-0.5)            # shortened: compression


def test_vectorised_bar_kernels_by_hand():
    nodes = np.array([[1.0, 2, 3], [4.0, 6, 3], [0.0, 0, 0], [0.0, 0, 2]])
    conn = np.array([[0, 1], [2, 3], [3, 2]])
    L, n = bars.bar_geometry(nodes, conn)
    np.testing.assert_allclose(L, [5.0, 2.0, 2.0])
    np.testing.assert_allclose(n, [[0.6, 0.8, 0], [0, 0, 1], [0, 0, -1]], atol=1e-15)
    K = bars.bar_unit_matrices(L, n)
    assert K.shape == (3, 6, 6)
    nn = np.array([[0.36, 0.48, 0], [0.48, 0.64, 0], [0, 0, 0]]) / 5.0
    np.testing.assert_allclose(K[0], np.block([[nn, -nn], [-nn, nn]]), atol=1e-15)
    zz = np.zeros((3, 3))
    zz[2, 2] = 0.5
    np.testing.assert_allclose(K[1], np.block([[zz, -zz], [-zz, zz]]), atol=1e-15)
    np.testing.assert_allclose(K[2], K[1], atol=1e-15)          # n nᵀ is the same either way round
    np.testing.assert_allclose(K[0] * 200.0 * 2.0, bars.bar_stiffness(nodes[0], nodes[1], 200.0, 2.0), atol=1e-12)
    ua = np.array([[0.01, 0.0, -0.1], [0, 0, 0.002], [0, 0, 0]])
    ub = np.array([[0.04, 0.04, 0.1], [0, 0, 0], [0, 0, 0.002]])
    np.testing.assert_allclose(bars.bar_strains(L, n, ua, ub), [0.01, -0.001, -0.001], rtol=1e-12)


def test_geometry_by_hand():
    nodes = np.array([[0.0, 0, 0], [2.0, 0, 0], [0.0, 3, 0], [0.0, 0, 4], [1.0, 1, 1]])
    d, L = geometry.bar_vectors(nodes, np.array([[0, 1], [1, 2], [2, 3]]))
    np.testing.assert_array_equal(d, [[2, 0, 0], [-2, 3, 0], [0, -3, 4]])
    np.testing.assert_allclose(L, [2.0, np.sqrt(13.0), 5.0])
    tri = np.array([[0, 1, 2], [0, 2, 1], [1, 2, 3]])
    # (2,0,0)×(0,3,0) = (0,0,6); reversed: (0,0,-6); (−2,3,0)×(−2,0,4) = (12, 8, 6)
    np.testing.assert_array_equal(geometry.triangle_normals(nodes, tri), [[0, 0, 6], [0, 0, -6], [12, 8, 6]])
    np.testing.assert_allclose(geometry.triangle_areas(nodes, tri), [3.0, 3.0, 0.5 * np.sqrt(244.0)])
    e = geometry.triangle_edges([[0, 1, 2], [3, 4, 5]])
    assert e.tolist() == [[0, 1], [3, 4], [1, 2], [4, 5], [2, 0], [5, 3]]
    assert geometry.TRIANGLE_EDGES == ((0, 1), (1, 2), (2, 0))
    assert geometry.tet_edges([[3, 1, 2, 0]]).tolist() == [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    # two tetrahedra on the face (0, 1, 2): 6 + 6 - 3 shared = 9 edges
    two = geometry.tet_edges(np.array([[0, 1, 2, 3], [2, 1, 0, 4]]))
    assert two.tolist() == [[0, 1], [0, 2], [0, 3], [0, 4], [1, 2], [1, 3], [1, 4], [2, 3], [2, 4]]
    assert len(geometry.TET_EDGES) == 6 and len(set(geometry.TET_EDGES)) == 6


# ------------------------------------------------------------------ fe.checks: every bad input named
from femurbook.errors import FemurbookError  # noqa: E402
from femurbook.fe import checks  # noqa: E402


def refused(message, f, *args, **kw):
    with pytest.raises(FemurbookError) as err:
        f(*args, **kw)
    assert str(err.value) == message
    assert type(err.value) is FemurbookError


def test_coordinates_checked_by_hand():
    src = [[0, 0, 0], [1, 2, 3]]
    X = checks.coordinates(src)
    assert X.dtype == float and X.tolist() == [[0.0, 0, 0], [1.0, 2, 3]] and not X.flags.writeable
    a = np.array([[0.0, 0], [1.0, 1e9]])
    Y = checks.coordinates(a)
    a[0, 0] = 5.0
    assert Y[0, 0] == 0.0                                    # a copy, and 1e9 mm itself is accepted
    refused("nodes must be an (n, 3) or (n, 2) array of coordinates in mm (numbers)", checks.coordinates, [["a", 1]])
    refused("nodes must be an (n, 3) or (n, 2) array of coordinates in mm (numbers)", checks.coordinates, [[1, 2], [3]])
    for bad, shape in (([1.0, 2.0, 3.0], "(3,)"), ([[1.0, 2, 3, 4]], "(1, 4)"), ([[1.0]], "(1, 1)"),
                       (np.zeros((0, 3)), "(0, 3)")):
        refused(f"nodes must be an (n, 3) or (n, 2) array of coordinates in mm, got shape {shape}", checks.coordinates, bad)
    refused("node 1 has a non-finite coordinate [0.0, nan, 1.0]", checks.coordinates, [[0, 0, 0], [0, np.nan, 1], [np.inf, 0, 0]])
    refused("node 2 has a coordinate of 2e+09 mm; coordinates beyond 1e+09 mm cannot be solved reliably in double "
            "precision: are the units mm?", checks.coordinates, [[0, 0, 0], [1e9, 0, 0], [0, -2e9, 0], [3e9, 0, 0]])
    assert checks.MAX_COORDINATE == 1e9


def test_positive_finite_by_hand():
    assert checks.positive_finite("area", 2, 3).tolist() == [2.0, 2.0, 2.0]
    v = checks.positive_finite("area", [1, 2.5], 2)
    assert v.dtype == float and v.tolist() == [1.0, 2.5]
    refused("area must be numbers, got 'abc'", checks.positive_finite, "area", "abc", 2)
    # the repr of 17 'x' is 85 characters: cut to its first 77 and "..."
    refused("area must be numbers, got " + repr(["x"] * 17)[:77] + "...", checks.positive_finite, "area", ["x"] * 17, 17)
    refused("area must be a scalar or an array of 3 values, got shape (2,)", checks.positive_finite, "area", [1, 2], 3)
    refused("area must be positive and finite; entry 1 is np.float64(0.0)", checks.positive_finite, "area", [1, 0, 2], 3)
    refused("E must be positive and finite; entry 0 is np.float64(-1.0) (2 bad entries)", checks.positive_finite,
            "E", [-1, 1, np.nan], 3)
    refused("E must be positive and finite; entry 2 is np.float64(inf)", checks.positive_finite, "E", [1, 1, np.inf], 3)
    # an integer beyond float range (OverflowError): its repr, 401 digits in brackets, cut to 77 + "..."
    refused("E must be numbers, got [" + "1" + "0" * 75 + "...", checks.positive_finite, "E", [10 ** 400], 1)


def test_short_by_hand():
    assert checks._short("a   b") == "'a b'"
    assert checks._short("x" * 78) == "'" + "x" * 78 + "'"                      # 80 characters: whole
    assert checks._short("x" * 79) == "'" + "x" * 76 + "..."                     # 81: cut to 77 + ...
    assert len(checks._short("x" * 79)) == 80


def test_node_ids_by_hand():
    assert checks.node_ids(3, 5).tolist() == [3] and checks.node_ids(3, 5).dtype == np.int64
    assert checks.node_ids([[0, 4], [1, 2]], 5).tolist() == [[0, 4], [1, 2]]
    assert checks.node_ids([2.0, 0.0], 5).tolist() == [2, 0] and checks.node_ids([2.0], 5).dtype == np.int64
    assert checks.node_ids([], 5).dtype == np.int64 and checks.node_ids([], 5).size == 0
    assert checks.node_ids([True, False, True], 3).tolist() == [0, 2]
    refused("fix() must be node ids (whole numbers), got booleans (True/False)", checks.node_ids,
            [True, False, True], 3, "fix()", mask=False)
    refused("a boolean node mask must have 3 entries, got (2,)", checks.node_ids, [True, False], 3)
    refused("node ids must be node ids (whole numbers), got ['a', 'b', 'c']", checks.node_ids, ["a", "b", "c", "d"], 3)
    refused("node ids must be whole numbers, got [0.5, nan]", checks.node_ids, [1.0, 0.5, np.nan], 3)
    refused("node ids must be whole numbers, got [inf]", checks.node_ids, [np.inf], 3)
    refused("unknown node id 3 in node ids: the structure has nodes 0 to 2", checks.node_ids, [0, 3, -1], 3)
    refused("unknown node id -1 in bars: the structure has nodes 0 to 2", checks.node_ids, [0, -1], 3, "bars")
    refused("unknown node id 1e+20 in node ids: the structure has nodes 0 to 2", checks.node_ids, [1e20], 3)
    refused("unknown node id 999999999999999 in node ids: the structure has nodes 0 to 2", checks.node_ids,
            [999999999999999], 3)
    refused("node ids must be node ids (whole numbers), got [[1, 2], [3]]", checks.node_ids, [[1, 2], [3]], 5)


def test_connectivity_by_hand():
    c = checks.connectivity([[0, 1], [1, 2]], 2, "bar", 3)
    assert c.dtype == np.int64 and c.tolist() == [[0, 1], [1, 2]]
    assert checks.connectivity(np.zeros((0, 3), int), 3, "shell", 3).shape == (0, 3)
    refused("bar connectivity must be an (m, 2) array of node ids, got shape (3,)", checks.connectivity, [0, 1, 2], 2, "bar", 3)
    refused("shell connectivity must be an (m, 3) array of node ids, got shape (1, 2)", checks.connectivity, [[0, 1]], 3,
            "shell", 3)
    refused("bar connectivity must be an (m, 2) array of node ids", checks.connectivity, [[0, 1], [2]], 2, "bar", 3)
    refused("unknown node id 3 in bar connectivity: the structure has nodes 0 to 2", checks.connectivity, [[0, 3]], 2,
            "bar", 3)
    refused("bar connectivity must be node ids (whole numbers), got booleans (True/False)", checks.connectivity,
            [[True, False]], 2, "bar", 3)


def test_two_node_lengths_by_hand():
    """The nodes span 1000 mm: a bar shorter than 1e-12 × 1000 = 1e-9 mm is a zero-length bar."""
    nodes = np.array([[0.0, 0, 0], [1000.0, 0, 0], [1000.0, 0, 0], [1000.0 + 2e-9, 0, 0]])
    checks.two_node_lengths(nodes, np.array([[0, 1], [2, 3]]), "bar")
    refused("bar 1 joins nodes 1 and 2, which coincide: a zero-length bar", checks.two_node_lengths, nodes,
            np.array([[0, 1], [1, 2]]), "bar")
    refused("beam 0 joins nodes 2 and 1, which coincide: a zero-length beam", checks.two_node_lengths, nodes,
            np.array([[2, 1]]), "beam")
    one = np.array([[5.0, 5, 5]])
    refused("bar 0 joins nodes 0 and 0, which coincide: a zero-length bar", checks.two_node_lengths, one,
            np.array([[0, 0]]), "bar")
    # the limit is relative to the structure's span: two nodes 1e-13 mm apart that span it are a bar
    checks.two_node_lengths(np.array([[0.0, 0, 0], [1e-13, 0, 0]]), np.array([[0, 1]]), "bar")


def test_no_duplicates_by_hand():
    checks.no_duplicates(np.array([[0, 1], [1, 2], [0, 2]]), "bar")
    refused("duplicate bar: bars 1 and 3 both join nodes 1 and 2", checks.no_duplicates,
            np.array([[0, 1], [2, 1], [0, 2], [1, 2]]), "bar")
    refused("duplicate shell: shells 0 and 2 both join nodes 0, 1 and 3 (same nodes)", checks.no_duplicates,
            np.array([[3, 1, 0], [1, 2, 3], [0, 3, 1]]), "shell", " (same nodes)")
    refused("duplicate bar: bars 0 and 2 both join nodes 0 and 5", checks.no_duplicates,
            np.array([[5, 0], [3, 4], [0, 5], [4, 3]]), "bar")


def test_dof_names_by_hand():
    assert checks.dof_names("all", 3) == [0, 1, 2, 3, 4, 5] and checks.dof_names("all", 2) == [0, 1]
    assert checks.dof_names(" all ", 3) == [0, 1, 2, 3, 4, 5]
    assert checks.dof_names("z,rx  x", 3) == [2, 3, 0] and checks.dof_names(["ry", "rz"], 3) == [4, 5]
    assert checks.dof_names("y x", 2) == [1, 0]
    refused("DOFs must be named, e.g. 'all', 'x y z' or ['z', 'rx'], got 3", checks.dof_names, 3, 3)
    refused("DOFs must be named, e.g. 'all', 'x y z' or ['z', 'rx'], got ['x', 1]", checks.dof_names, ["x", 1], 3)
    refused("unknown DOF 'w': use 'all' or names from x y z rx ry rz", checks.dof_names, "x w", 3)
    refused("unknown DOF 'z': use 'all' or names from x y", checks.dof_names, "x z", 2)
    refused("unknown DOF 'all': use 'all' or names from x y z rx ry rz", checks.dof_names, "all x", 3)
    refused("no DOFs named: use 'all' or names such as 'x y z'", checks.dof_names, " , ", 3)
    refused("no DOFs named: use 'all' or names such as 'x y z'", checks.dof_names, [], 3)


def test_shell_poisson_by_hand():
    assert checks.shell_poisson(0.3, 2).tolist() == [0.3, 0.3]
    assert checks.shell_poisson([-0.99, 0.49], 2).tolist() == [-0.99, 0.49]
    refused("Poisson's ratio nu must be a number or 2 numbers, got 'a'", checks.shell_poisson, "a", 2)
    refused("Poisson's ratio nu must be a scalar or 2 values, got shape (3,)", checks.shell_poisson, [0.1, 0.2, 0.3], 2)
    refused("Poisson's ratio nu must lie in (-1, 0.5); shell 1 has nu = np.float64(0.5)", checks.shell_poisson,
            [0.3, 0.5, -1.0], 3)
    refused("Poisson's ratio nu must lie in (-1, 0.5); shell 0 has nu = np.float64(-1.0)", checks.shell_poisson, -1.0, 2)
    refused("Poisson's ratio nu must lie in (-1, 0.5); shell 1 has nu = np.float64(nan)", checks.shell_poisson,
            [0.2, np.nan], 2)


def test_triangles_by_hand():
    """Twice the area against the longest edge squared: 1e-10. A 10 mm triangle 1e-9 mm high has
    2·area = 1e-8 ≤ 1e-10 · 100 = 1e-8: degenerate; 2e-9 mm high (2e-8): kept."""
    nodes = np.array([[0.0, 0, 0], [10.0, 0, 0], [5.0, 1e-9, 0], [5.0, 2e-9, 0], [5.0, 3.0, 0], [20.0, 0, 0]])
    checks.triangles(nodes, np.array([[0, 1, 4], [0, 1, 3]]))
    refused("shell 1 (nodes [0, 1, 2]) is a degenerate triangle: its nodes are coincident or collinear",
            checks.triangles, nodes, np.array([[0, 1, 4], [0, 1, 2], [0, 1, 5]]))
    refused("shell 0 (nodes [0, 5, 1]) is a degenerate triangle: its nodes are coincident or collinear",
            checks.triangles, nodes, np.array([[0, 5, 1]]))


def test_vector_load_by_hand():
    ids, v = checks.vector_load([0, 2], [1, 2, 3], "force", 3, 3, 1e8)
    assert ids.tolist() == [0, 2] and v.tolist() == [[1.0, 2, 3], [1.0, 2, 3]]
    ids, v = checks.vector_load([1, 0], [[1, 0, 0], [0, 1e8, 0]], "moment", 3, 3, 1e8)
    assert v.tolist() == [[1.0, 0, 0], [0, 1e8, 0]]
    assert checks.vector_load([], [1, 2], "force", 2, 3, 1.0)[1].shape == (0, 2)
    refused("a force must be 3 numbers in N (one vector, or one per node), got 'up'", checks.vector_load, [0], "up",
            "force", 3, 3, 1e8)
    refused("a moment must be 3 numbers in N·mm (one vector, or one per node), got [1, 'a', 2]", checks.vector_load, [0],
            [1, "a", 2], "moment", 3, 3, 1e8)
    refused("force must have shape (3,) or (2, 3), got (2,)", checks.vector_load, [0, 1], [1, 2], "force", 3, 3, 1e8)
    refused("force must have shape (2,) or (1, 2), got (3, 2)", checks.vector_load, [2], np.ones((3, 2)), "force", 2, 3, 1e8)
    refused("moment contains NaN or infinite values", checks.vector_load, [0], [0, np.inf, 0], "moment", 3, 3, 1e8)
    refused("a force of 2e+08 is beyond any physical load (at most 1e+08 in N or N·mm): are the units right?",
            checks.vector_load, [0, 1], [[0, 0, 1], [0, -2e8, 0]], "force", 3, 3, 1e8)
    refused("unknown node id 3 in force(): the structure has nodes 0 to 2", checks.vector_load, [3], [1, 2, 3], "force",
            3, 3, 1e8)


def test_checks_count_and_scale_by_hand():
    """The first five non-whole ids are shown; three equal bars name the first two; the zero-length
    limit scales with the largest span along an axis (1 mm here: nodes at x = 1000..1001), not with
    the coordinates' size; a small shell is judged against its own longest edge, not the mesh's."""
    refused("node ids must be whole numbers, got [0.5, 1.5, 2.5, 3.5, 4.5]", checks.node_ids,
            [0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5], 9)
    refused("duplicate bar: bars 0 and 1 both join nodes 0 and 1", checks.no_duplicates,
            np.array([[0, 1], [1, 0], [0, 1]]), "bar")
    nodes = np.array([[1000.0, 0, 0], [1001.0, 0, 0], [1000.5, 0, 0], [1000.5 + 1e-10, 0, 0]])
    checks.two_node_lengths(nodes, np.array([[2, 3]]), "bar")                  # 1e-10 mm > 1e-12 × 1 mm
    big_and_small = np.array([[0.0, 0, 0], [100.0, 0, 0], [0.0, 100, 0], [0.0, 0, 0], [1.0, 0, 0], [0.5, 1e-9, 0]])
    checks.triangles(big_and_small, np.array([[0, 1, 2], [3, 4, 5]]))            # 2·area 1e-9 > 1e-10 × 1²


# ------------------------------------------------------------------ a solve with its closed form
def test_axial_bar_solve_by_hand():
    """One bar, 100 mm along x, E = 18,000 MPa, A = 2 mm², fixed at node 0, pulled at node 1 by
    P = 1000 N (held in y and z): u = P L/(E A) = 1e5/36,000 = 2.7778 mm, ε = P/(E A) = 0.027778,
    N = P, and the support pushes back with -P along x."""
    from femurbook.fe.structure import Structure

    for nodes, load, dofs in ((np.array([[0.0, 0, 0], [100.0, 0, 0]]), [1000.0, 0, 0], "y z"),
                              (np.array([[0.0, 0], [100.0, 0]]), [1000.0, 0], "y")):
        s = Structure(nodes)
        s.add_bars([[0, 1]], 2.0, E=18000.0)
        s.fix([0], "all")
        s.fix([1], dofs)
        s.add_load([1], load)
        r = s.solve()
        d = nodes.shape[1]
        assert r.displacement.shape == (2, d)
        assert r.displacement[1, 0] == pytest.approx(1e5 / 36000.0, rel=1e-9)
        np.testing.assert_allclose(r.displacement[0], 0.0, atol=1e-12)
        np.testing.assert_allclose(r.displacement[1, 1:], 0.0, atol=1e-12)
        assert r.bar_strain.tolist() == pytest.approx([1000.0 / 36000.0], rel=1e-9)
        assert r.bar_force.tolist() == pytest.approx([1000.0], rel=1e-9)
        assert r.reactions.shape == (2, 6)
        assert r.reactions[0, 0] == pytest.approx(-1000.0, rel=1e-9)
        np.testing.assert_allclose(r.reactions[0, 1:], 0.0, atol=1e-9)
        np.testing.assert_allclose(r.reactions[1], 0.0, atol=1e-9)
        assert 0.0 <= r.residual <= r.residual_bound
        assert r.rotation.shape == (2, 3) and not r.rotation.any()          # bars have no rotations
    # a load on a supported DOF goes straight into the support: 50 N more at node 0 along x
    s.add_load([0], [50.0, 0.0])
    assert s.solve().reactions[0, 0] == pytest.approx(-1050.0, rel=1e-9)


def test_overflow_message():
    from femurbook.fe.result import overflow_message

    assert overflow_message(2.5e300) == ("the solve overflowed double precision (largest load 2.5e+300): the loads, "
                                         "sizes or moduli are far outside any physical range; check their units "
                                         "(N, mm, MPa)")
