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
