"""Closed-form answers for the finite elements (femurbook.fe.membranes, plates, shells, beams, solids,
elements, benchmark_models), each worked out by hand in the test: the CST of a right triangle written
out entry by entry, rigid-body modes, constant-strain and constant-curvature patch tests, a beam
cantilever (PL³/3EI, PL²/2EI, TL/GJ, PL/EA), a plate strip in cylindrical bending (κ = M/D,
D = E t³/12(1 − ν²)), a tetrahedron's volume and B^T D B V assembled by hand, and the shell's
K = t·k_m + t³·k_b. Every test runs in a fraction of a second."""
import numpy as np
import pytest

from femurbook.errors import FemurbookError, GeometryError
from femurbook.fe import beams, benchmark_models, elements, membranes, plates, shells, solids

RIGHT = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])        # unit right triangle, A = 1/2
GENERAL = np.array([[0.3, -0.2], [2.1, 0.4], [0.9, 1.7]])     # no side along an axis


def _area(xy):
    (x0, y0), (x1, y1), (x2, y2) = xy
    return 0.5 * ((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))


def _linear_membrane(xy, a, b, theta=None):
    """Nodal [u, v, θz] of u = a0 + a1 x + a2 y, v = b0 + b1 x + b2 y; θz the field's rotation (v,x − u,y)/2
    unless given."""
    x, y = xy[:, 0], xy[:, 1]
    u = a[0] + a[1] * x + a[2] * y
    v = b[0] + b[1] * x + b[2] * y
    th = np.full(3, 0.5 * (b[1] - a[2]) if theta is None else theta)
    return np.column_stack([u, v, th]).ravel()


# ------------------------------------------------------------------------------------------ membranes
def test_plane_stress_by_hand():
    """E = 100 MPa, ν = 0.25: E/(1 − ν²) = 100/0.9375 = 106.666…; shear term c(1 − ν)/2 = 40."""
    D = membranes.plane_stress(100.0, 0.25)
    c = 100.0 / 0.9375
    np.testing.assert_allclose(D[0], [[c, 0.25 * c, 0], [0.25 * c, c, 0], [0, 0, 40.0]], rtol=1e-14, atol=1e-12)
    D2 = membranes.plane_stress([1.0, 2.0], [0.0, 0.0])
    np.testing.assert_allclose(D2[1], np.diag([2.0, 2.0, 1.0]), atol=1e-15)


def test_sides_of_a_triangle_by_hand():
    """Nodes 1, 2, 3 = (0, 0), (2, 0), (0, 1): x_ij = x_i − x_j and A = ½(x21·y31 − x31·y21) = 1."""
    s = membranes._sides(np.array([[[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]]]))
    want = dict(x12=-2, x23=2, x31=0, x21=2, x32=-2, x13=0, y12=0, y23=-1, y31=1, y21=0, y32=1, y13=-1, A=1)
    for k, v in want.items():
        assert s[k][0] == v, k


def test_cst_of_the_unit_right_triangle_written_out():
    """E = 1, ν = 0, t = 1 on (0, 0), (1, 0), (0, 1): B = [[-1,0,1,0,0,0], [0,-1,0,0,0,1], [-1,-1,0,1,1,0]],
    K = A Bᵀ diag(1, 1, ½) B with A = ½, summed row by row."""
    K = np.array([
        [0.75, 0.25, -0.5, -0.25, -0.25, 0.0],
        [0.25, 0.75, 0.0, -0.25, -0.25, -0.5],
        [-0.5, 0.0, 0.5, 0.0, 0.0, 0.0],
        [-0.25, -0.25, 0.0, 0.25, 0.25, 0.0],
        [-0.25, -0.25, 0.0, 0.25, 0.25, 0.0],
        [0.0, -0.5, 0.0, 0.0, 0.0, 0.5],
    ])
    np.testing.assert_allclose(membranes.cst_membrane(RIGHT, 1.0, 1.0, 0.0), K, atol=1e-15)
    # thickness and modulus scale it linearly
    np.testing.assert_allclose(membranes.cst_membrane(RIGHT, 0.5, 8.0, 0.0), 4.0 * K, atol=1e-14)


def test_cst_strain_matrix_of_a_2_by_1_triangle_and_the_constant_strain_patch():
    """(0, 0), (2, 0), (0, 1): 2A = 2, B = ½ [[-1,0,1,0,0,0], [0,-2,0,0,0,2], [-2,-1,0,1,2,0]]."""
    B = membranes.cst_strain_matrix(np.array([[[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]]]))[0]
    np.testing.assert_allclose(B, 0.5 * np.array([[-1, 0, 1, 0, 0, 0], [0, -2, 0, 0, 0, 2],
                                                  [-2, -1, 0, 1, 2, 0]]), atol=1e-15)
    # any triangle: a linear field gives ε = (a1, b2, a2 + b1) exactly
    a, b = (0.1, 2e-3, -1e-3), (-0.2, 3e-3, 5e-4)
    d = _linear_membrane(GENERAL, a, b).reshape(3, 3)[:, :2].ravel()
    eps = membranes.cst_strain_matrix(GENERAL[None])[0] @ d
    np.testing.assert_allclose(eps, [2e-3, 5e-4, 2e-3], rtol=1e-12, atol=1e-17)


def test_cst_is_t_a_bt_d_b_with_poisson():
    """The 2 × 1 right triangle, E = 100, ν = 0.25, t = 0.3: K = t·A·Bᵀ D B, B and D written out."""
    B = 0.5 * np.array([[-1, 0, 1, 0, 0, 0], [0, -2, 0, 0, 0, 2], [-2, -1, 0, 1, 2, 0]])
    c = 100.0 / 0.9375
    D = c * np.array([[1, 0.25, 0], [0.25, 1, 0], [0, 0, 0.375]])
    xy = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(membranes.cst_membrane(xy, 0.3, 100.0, 0.25), 0.3 * 1.0 * B.T @ D @ B, rtol=1e-13)


def test_rotation_of_displacements_is_the_deviatoric_corner_rotation():
    """For a linear field u = a·(1, x, y), v = b·(1, x, y) and corner rotations θ_i, the matrix gives
    θ_i − (b1 − a2)/2 whatever the triangle."""
    a, b = (0.3, 0.02, -0.05), (-0.1, 0.07, 0.01)
    th = np.array([0.2, -0.4, 0.9])
    d = _linear_membrane(GENERAL, a, b, theta=0.0).reshape(3, 3)
    d[:, 2] = th
    T = membranes.rotation_of_displacements(GENERAL[None])[0]
    assert T.shape == (3, 9)
    np.testing.assert_allclose(T @ d.ravel(), th - 0.5 * (0.07 + 0.05), rtol=1e-12)


def test_cst_drilling_spring_by_hand():
    """k = factor·E·A·Tθᵀ Tθ: on the unit right triangle Tθ's column of θ_1 is (1, 0, 0), so K[θ1, θ1] = f·E·A."""
    K = membranes.cst_drilling(RIGHT[None], 100.0)[0]
    assert K[2, 2] == pytest.approx(membranes.CST_DRILLING * 100.0 * 0.5, rel=1e-13)
    assert membranes.CST_DRILLING == 1e-6
    K2 = membranes.cst_drilling(RIGHT[None], 100.0, factor=2.0)[0]
    assert K2[2, 2] == pytest.approx(100.0, rel=1e-13) and K2[2, 5] == pytest.approx(0.0, abs=1e-12)
    # rigid motions (translation and rotation with θ_i = the field's rotation) stay free
    for a, b in (((1, 0, 0), (0, 0, 0)), ((0, 0, 0), (1, 0, 0)), ((0, 0, -1), (0, 1, 0))):
        np.testing.assert_allclose(K2 @ _linear_membrane(RIGHT, a, b), 0.0, atol=1e-12)


def test_cst_membrane_batch_is_cst_plus_its_drilling_spring():
    K = membranes.membrane_batch(RIGHT[None], np.array([1.0]), np.array([0.0]), "cst")[0]
    uv = [0, 1, 3, 4, 6, 7]
    np.testing.assert_allclose(K[np.ix_(uv, uv)], membranes.cst_membrane(RIGHT, 1.0, 1.0, 0.0)
                               + membranes.cst_drilling(RIGHT[None], 1.0)[0][np.ix_(uv, uv)], atol=1e-15)
    assert K[2, 2] == pytest.approx(0.5e-6, rel=1e-12)           # f·E·A of the drilling DOF
    with pytest.raises(FemurbookError, match=r'membrane must be "opt" or "cst", got \'q4\''):
        membranes.membrane_batch(RIGHT[None], np.array([1.0]), np.array([0.0]), "q4")


# x13² + 2·y13 = 0 on the last one: the side lengths enter squared, whatever the signs
@pytest.mark.parametrize("xy", [RIGHT, GENERAL, np.array([[0.0, 0.0], [2.0, 0.5], [-2.0, 2.0]])])
def test_opt_has_three_rigid_modes_and_the_constant_strain_energy(xy):
    """OPT (9 × 9): exactly 3 zero eigenvalues (two translations, the rotation with θ_i = θ), rank 6; a
    linear field with θ_i its rotation stores t·A·εᵀDε and the nodal forces balance."""
    E, nu, t = 200.0, 0.3, 0.7
    K = membranes.opt_membrane(xy, t, E, nu)
    np.testing.assert_allclose(K, K.T, atol=1e-12 * np.abs(K).max())
    w = np.linalg.eigvalsh(K)
    assert np.sum(np.abs(w) < 1e-10 * w.max()) == 3 and w.min() > -1e-10 * w.max()
    a, b = (0.1, 2e-3, -1e-3), (0.2, 3e-3, 5e-4)
    d = _linear_membrane(xy, a, b)
    eps = np.array([2e-3, 5e-4, 2e-3])
    D = E / (1 - nu**2) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])
    assert d @ K @ d == pytest.approx(t * _area(xy) * eps @ D @ eps, rel=1e-11)
    f = (K @ d).reshape(3, 3)
    np.testing.assert_allclose(f[:, :2].sum(axis=0), 0.0, atol=1e-12)
    # the force on each corner is the constant stress lumped over its opposite side: ½ t (y_jm σx + x_mj τ, …)
    s = D @ eps
    for i, (j, m) in enumerate(((1, 2), (2, 0), (0, 1))):
        yjm, xmj = xy[j, 1] - xy[m, 1], xy[m, 0] - xy[j, 0]
        np.testing.assert_allclose(f[i, :2], 0.5 * t * np.array([yjm * s[0] + xmj * s[2], xmj * s[1] + yjm * s[2]]),
                                   rtol=1e-10, atol=1e-13)


def test_opt_higher_order_part_follows_beta0():
    """K(β0) = K_basic + β0·K_h: linear in β0, and the default β0 = max((1 − 4ν²)/2, 0.01)."""
    xy = GENERAL[None]
    E, nu = np.array([10.0]), np.array([0.2])
    K0 = membranes._opt_batch(xy, E, nu, beta0=0.0)[0]
    K1 = membranes._opt_batch(xy, E, nu, beta0=1.0)[0]
    np.testing.assert_allclose(membranes._opt_batch(xy, E, nu)[0], K0 + 0.5 * (1 - 4 * 0.04) * (K1 - K0), rtol=1e-12,
                               atol=1e-12)
    # ν = 0.499: (1 − 4ν²)/2 = 0.001998 < 0.01, so β0 = 0.01
    nu2 = np.array([0.499])
    K0b, K1b = (membranes._opt_batch(xy, E, nu2, beta0=b)[0] for b in (0.0, 1.0))
    np.testing.assert_allclose(membranes._opt_batch(xy, E, nu2)[0], K0b + 0.01 * (K1b - K0b), rtol=1e-12, atol=1e-12)
    # the basic part alone (β0 = 0) keeps the three rigid modes and has rank 3: only the constant strains
    w = np.linalg.eigvalsh(K0)
    assert np.sum(np.abs(w) > 1e-9 * w.max()) == 3
    # the higher-order part acts on the deviatoric rotations only: a corner rotation alone is stiffened by it
    d = np.zeros(9)
    d[2] = 1.0
    assert d @ (K1 - K0) @ d > 0
    np.testing.assert_allclose((K1 - K0) @ _linear_membrane(GENERAL, (0.1, 2e-3, -1e-3), (0.2, 3e-3, 5e-4)), 0.0,
                               atol=1e-12)


def test_opt_lumping_by_hand():
    """On the unit right triangle the translational rows of L are ½(y_jm, ·, x_mj) and the drilling rows
    α_b/12 · (y_jm (y_im − y_ji), x_mj (x_mi − x_ij), 2 (x_mi y_im − x_ij y_ji)) with α_b = 3/2."""
    L = membranes._opt_lumping(RIGHT[None])[0]
    ab = 1.5 / 12
    # node 1 (0,0): j = 2 (1,0), m = 3 (0,1): y23 = -1, x32 = -1; y13 = -1, y21 = 0, x31 = 0, x12 = -1
    np.testing.assert_allclose(L[0:3], [[-0.5, 0, -0.5], [0, -0.5, -0.5], [ab * -1 * (-1 - 0), ab * -1 * (0 + 1), 0]],
                               atol=1e-15)
    # node 2 (1,0): j = 3, m = 1: y31 = 1, x13 = 0; y21 = 0, y32 = 1, x11.. x_mi = x12 = -1, x_ij = x23 = 1
    np.testing.assert_allclose(L[3:6], [[0.5, 0, 0], [0, 0, 0.5], [ab * 1 * (0 - 1), 0, 2 * ab * (-1 * 0 - 1 * 1)]],
                               atol=1e-15)
    assert membranes.OPT_ALPHA_B == 1.5 and membranes.OPT_BETAS == (1.0, 2.0, 1.0, 0.0, 1.0, -1.0, -1.0, -1.0, -2.0)


@pytest.mark.parametrize("membrane", ["cst", "opt"])
def test_membrane_strain_of_a_linear_field(membrane):
    """Mean strain (a1, b2, a2 + b1) whatever the corner rotations (all equal) and the triangle."""
    a, b = (0.1, 2e-3, -1e-3), (0.2, 3e-3, 5e-4)
    for th in (None, 0.37):
        d = _linear_membrane(GENERAL, a, b, theta=th)
        e = membranes.membrane_strain(GENERAL[None], d[None], membrane)
        np.testing.assert_allclose(e[0], [2e-3, 5e-4, 2e-3], rtol=1e-10, atol=1e-15)
    op = membranes.membrane_strain_operator(GENERAL[None], membrane)
    np.testing.assert_allclose(membranes.membrane_strain(GENERAL[None], d[None], membrane, op), e, rtol=1e-15)


def test_material_checks_name_the_element():
    with pytest.raises(FemurbookError, match=r"^E must be positive \(MPa\); element 1 has -2\.0$"):
        membranes._check_material([1.0, -2.0, 0.0], 0.3, 3)
    with pytest.raises(FemurbookError, match=r"^E must be positive \(MPa\); element 1 has 0\.0$"):
        membranes._check_material([1.0, 0.0, -2.0], 0.3, 3)                # zero is not positive either
    with pytest.raises(FemurbookError, match=r"^Poisson's ratio nu must lie in \(-1, 0\.5\); element 2 has 0\.5$"):
        membranes._check_material(1.0, [0.0, 0.49, 0.5], 3)
    with pytest.raises(FemurbookError, match=r"^Poisson's ratio nu must lie in \(-1, 0\.5\); element 0 has -1\.0$"):
        membranes._check_material(1.0, [-1.0, 0.2], 2)
    with pytest.raises(FemurbookError, match=r"^E must be finite$"):
        membranes._check_material([1.0, np.nan], 0.3, 2)
    with pytest.raises(FemurbookError, match=r"^nu must be finite$"):
        membranes._check_material(1.0, np.inf, 2)
    E, nu = membranes._check_material(5.0, [-0.99, 0.0, 0.4999], 3)     # the limits just inside
    np.testing.assert_array_equal(E, [5.0, 5.0, 5.0])
    np.testing.assert_array_equal(nu, [-0.99, 0.0, 0.4999])
    E[0] = 1.0                                                           # its own copy
    assert membranes._batch([[[1, 2]]], 2)[1] is False and membranes._batch([[1, 2]], 2)[1] is True
    assert membranes._batch([1, 2], 1)[0].shape == (1, 2) and membranes._batch([1, 2], 1)[0].dtype == float


# ------------------------------------------------------------------------------------------ plates
def _quadratic_plate(xy, kx, ky, kxy, w0=0.0, gx=0.0, gy=0.0):
    """Nodal [w, θx, θy] of w = w0 + gx x + gy y + ½(kx x² + ky y² + kxy x y) with the Kirchhoff rotations
    θx = w,y and θy = −w,x (β = (θy, −θx) = −∇w)."""
    x, y = xy[:, 0], xy[:, 1]
    w = w0 + gx * x + gy * y + 0.5 * (kx * x**2 + ky * y**2 + kxy * x * y)
    wx = gx + kx * x + 0.5 * kxy * y
    wy = gy + ky * y + 0.5 * kxy * x
    return np.column_stack([w, wy, -wx]).ravel()


def test_quadratic_triangle_derivatives_by_hand():
    """N of the six-node triangle (corners z, ξ, η; midsides 4ξη, 4ηz, 4zξ with z = 1 − ξ − η) at (0.2, 0.3)."""
    dxi, deta = plates._quadratic_derivatives(0.2, 0.3)
    z = 0.5
    np.testing.assert_allclose(dxi, [1 - 4 * z, 4 * 0.2 - 1, 0, 4 * 0.3, -4 * 0.3, 4 * (z - 0.2)], atol=1e-15)
    np.testing.assert_allclose(deta, [1 - 4 * z, 0, 4 * 0.3 - 1, 4 * 0.2, 4 * (z - 0.3), -4 * 0.2], atol=1e-15)


@pytest.mark.parametrize("xy", [RIGHT, GENERAL])
def test_dkt_constant_curvature_patch_and_rigid_modes(xy):
    """DKT is exact for a quadratic w: κ = (β_x,x, β_y,y, β_x,y + β_y,x) = −(kx, ky, kxy) at every point; the
    three rigid motions (w = a + b x + c y) are its only zero modes; U·K·U = t³·A·κᵀ D/12 κ."""
    kx, ky, kxy = 2e-3, -1e-3, 3e-3
    U = _quadratic_plate(xy, kx, ky, kxy, w0=0.4, gx=0.1, gy=-0.2)
    for xi, eta in ((1 / 3, 1 / 3), (0.5, 0.0), (0.1, 0.7), (0.0, 0.0)):
        np.testing.assert_allclose(plates.dkt_curvature_matrix(xy[None], xi, eta)[0] @ U, [-kx, -ky, -kxy],
                                   rtol=1e-10, atol=1e-15)
    E, nu, t = 300.0, 0.3, 0.2
    K = plates.dkt_plate(xy, t, E, nu)
    np.testing.assert_allclose(K, K.T, atol=1e-12 * np.abs(K).max())
    w = np.linalg.eigvalsh(K)
    assert np.sum(np.abs(w) < 1e-10 * w.max()) == 3 and w.min() > -1e-10 * w.max()
    for rigid in ((1, 0, 0), (0, 1, 0), (0, 0, 1)):
        np.testing.assert_allclose(K @ _quadratic_plate(xy, 0, 0, 0, *rigid), 0.0, atol=1e-12 * np.abs(K).max())
    kap = np.array([kx, ky, kxy])
    Db = E * t**3 / (12 * (1 - nu**2)) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])
    assert U @ K @ U == pytest.approx(_area(xy) * kap @ Db @ kap, rel=1e-10)


def test_dkt_strip_in_cylindrical_bending_is_kappa_equals_m_over_d():
    """A 4 × 1 strip of DKT facets clamped at x = 0, θx fixed (cylindrical bending, κy = 0), moment m per unit
    width at x = L: κ = m/D, D = E t³/12(1 − ν²); tip rotation mL/D and deflection mL²/2D (exact: w quadratic)."""
    from femurbook.fe.structure import Structure
    L, b, t, E, nu, m = 4.0, 1.0, 0.1, 1000.0, 0.3, 0.02
    nodes, conn = benchmark_models.rectangle_mesh(L, b, 4, 1)
    s = Structure(nodes)
    s.add_shells(conn, t, E=E, nu=nu)
    s.fix(np.flatnonzero(np.isclose(nodes[:, 0], 0)))
    s.fix(np.arange(len(nodes)), "rx")
    tip = np.flatnonzero(np.isclose(nodes[:, 0], L))
    s.add_moment(tip, [0.0, m * b / 2, 0.0])
    r = s.solve()
    D = E * t**3 / (12 * (1 - nu**2))
    np.testing.assert_allclose(r.rotation[tip, 1], m * L / D, rtol=1e-9)
    np.testing.assert_allclose(r.displacement[tip, 2], -m * L**2 / (2 * D), rtol=1e-9)
    # the surface strain: ±t/2·κ on top and bottom, κ = m/D; the stimulus is its magnitude
    np.testing.assert_allclose(r.shell_strain, 0.5 * t * m / D, rtol=1e-9)
    # w = −m x²/2D, so κx = −w,xx = m/D: the top (+z) stretched. The first four facets have local x along
    # global x; every facet's trace e_xx + e_yy is frame-free
    e = 0.5 * t * m / D
    top, bottom = r.shell_surface_strain["top"], r.shell_surface_strain["bottom"]
    np.testing.assert_allclose(top[:4], [[e, 0, 0]] * 4, rtol=1e-9, atol=1e-9 * e)
    np.testing.assert_allclose(bottom[:4], [[-e, 0, 0]] * 4, rtol=1e-9, atol=1e-9 * e)
    np.testing.assert_allclose(top[:, 0] + top[:, 1], e, rtol=1e-9)
    np.testing.assert_allclose(r.shell_membrane_strain, 0.0, atol=1e-9 * e)


def test_dkmt_shear_parameters_by_hand():
    """φ_k = 2/(k(1 − ν)) (t/L_k)² with k = 5/6: ν = 0.25, t = 0.1 gives 3.2·0.01/L²; sides 2→3, 3→1, 1→2
    of the 3-4-5 triangle (0, 0), (3, 0), (0, 4) have L = 5, 4, 3."""
    xy = np.array([[[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]]])
    np.testing.assert_allclose(plates.dkmt_phi(xy, 0.1, 0.25), [[0.032 / 25, 0.032 / 16, 0.032 / 9]], rtol=1e-13)
    np.testing.assert_allclose(plates.dkmt_phi(xy, 0.1, 0.25, shear_correction=1.0),
                               [[0.032 / 25 * 5 / 6, 0.032 / 16 * 5 / 6, 0.032 / 9 * 5 / 6]], rtol=1e-13)
    assert plates.SHEAR_CORRECTION == pytest.approx(5 / 6, rel=1e-15)
    assert plates.DKMT_SIDES == ((1, 2), (2, 0), (0, 1)) and plates.BENDING_CHOICES == ("dkt", "dkmt")


def test_area_gradients_by_hand():
    """(0, 0), (2, 0), (0, 1): λ1 = 1 − x/2 − y, λ2 = x/2, λ3 = y."""
    g, A = plates._area_gradients(np.array([[[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]]]))
    np.testing.assert_allclose(g[0], [[-0.5, -1.0], [0.5, 0.0], [0.0, 1.0]], atol=1e-15)
    assert A[0] == 1.0


@pytest.mark.parametrize("xy", [RIGHT, GENERAL])
def test_dkmt_patch_zero_phi_and_thin_limit(xy):
    """DKMT with φ = 0 is DKT (γ = 0); for any φ a quadratic w with Kirchhoff rotations gives κ = −(kx, ky, kxy)
    and no transverse shear; as t → 0 its stiffness is t³ times DKT's."""
    U = _quadratic_plate(xy, 2e-3, -1e-3, 3e-3, w0=0.4, gx=0.1, gy=-0.2)
    for xi, eta in ((1 / 3, 1 / 3), (0.5, 0.0), (0.1, 0.7)):
        Bb, Bs = plates.dkmt_strain_matrices(xy[None], np.zeros((1, 3)), xi, eta)
        np.testing.assert_allclose(Bb, plates.dkt_curvature_matrix(xy[None], xi, eta), atol=1e-12)
        np.testing.assert_allclose(Bs, 0.0, atol=1e-15)
        Bb, Bs = plates.dkmt_strain_matrices(xy[None], np.array([[0.3, 1.7, 0.05]]), xi, eta)
        np.testing.assert_allclose(Bb[0] @ U, [-2e-3, 1e-3, -3e-3], rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(Bs[0] @ U, 0.0, atol=1e-15)
    E, nu, t = 300.0, 0.3, 1e-3
    Kd = plates.dkmt_plate(xy, t, E, nu)
    Kk = plates.dkt_plate(xy, t, E, nu)
    np.testing.assert_allclose(Kd, Kk, rtol=0, atol=1e-4 * np.abs(Kk).max())   # φ ~ 3·(t/L)² ~ 1e-5
    # thick: shear softens it but keeps three rigid modes and the curvature patch energy
    t = 0.5
    Kd = plates.dkmt_plate(xy, t, E, nu)
    w = np.linalg.eigvalsh(Kd)
    assert np.sum(np.abs(w) < 1e-10 * w.max()) == 3 and w.min() > -1e-10 * w.max()
    kap = np.array([2e-3, -1e-3, 3e-3])
    Db = E * t**3 / (12 * (1 - nu**2)) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])
    assert U @ Kd @ U == pytest.approx(_area(xy) * kap @ Db @ kap, rel=1e-10)
    assert U @ plates.dkt_plate(xy, t, E, nu) @ U == pytest.approx(_area(xy) * kap @ Db @ kap, rel=1e-10)


def test_dkmt_constant_shear_side_by_hand():
    """A pure transverse shear state w = γ0·x, θ = 0 on one triangle: each side's tangential shear is
    γ_s = φ/(1 + φ)·γ0·C_k (C_k the side's x direction cosine), and the shear energy D_s·γ² grows with φ."""
    xy = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    U = np.zeros(9)
    U[[0, 3, 6]] = xy[0, :, 0]           # w = x, γ0 = 1
    phi = np.array([[1.0, 1.0, 1.0]])    # equal sides' φ: the RT field is then the constant φ/(1+φ)·γ0 e_x
    _, Bs = plates.dkmt_strain_matrices(xy, phi)
    np.testing.assert_allclose(Bs[0] @ U, [0.5, 0.0], atol=1e-14)
    phi = np.array([[3.0, 3.0, 3.0]])
    for xi, eta in ((1 / 3, 1 / 3), (0.5, 0.0), (0.2, 0.6)):
        _, Bs = plates.dkmt_strain_matrices(xy, phi, xi, eta)
        np.testing.assert_allclose(Bs[0] @ U, [0.75, 0.0], atol=1e-14)


def test_plate_input_checks():
    with pytest.raises(FemurbookError, match=r'^bending="dkmt" needs the shell thickness \(mm\): its shear part'):
        plates.check_thickness(None, 2)
    with pytest.raises(FemurbookError, match=r"^thickness must be positive \(mm\); element 1 has 0\.0$"):
        plates.check_thickness([1.0, 0.0], 2)
    with pytest.raises(FemurbookError, match=r"^thickness must be finite$"):
        plates.check_thickness([1.0, np.nan], 2)
    np.testing.assert_array_equal(plates.check_thickness(0.5, 3), [0.5, 0.5, 0.5])
    with pytest.raises(FemurbookError, match=r'^bending must be "dkt" or "dkmt", got \'mitc3\'$'):
        plates.bending_formulation("mitc3")
    dkt, dkmt = plates.bending_formulation("dkt"), plates.bending_formulation("dkmt")
    assert (dkt.name, dkt.shear, dkmt.name, dkmt.shear) == ("dkt", False, "dkmt", True)
    xy = GENERAL[None]
    np.testing.assert_array_equal(dkt.stiffness(xy, None, np.array([5.0]), np.array([0.2])),
                                  plates._dkt_batch(xy, np.array([5.0]), np.array([0.2])))
    Bb, Bs = dkt.strain_matrices(xy, None, None)
    assert Bs is None and np.array_equal(Bb, plates.dkt_curvature_matrix(xy))
    Bb, Bs = dkmt.strain_matrices(xy, np.array([0.2]), np.array([0.3]))
    Bb2, Bs2 = plates.dkmt_strain_matrices(xy, plates.dkmt_phi(xy, 0.2, 0.3))
    assert np.array_equal(Bb, Bb2) and np.array_equal(Bs, Bs2) and np.abs(Bs).max() > 0


# ------------------------------------------------------------------------------------------ shells
def test_local_frame_by_hand():
    """(1, 1, 1), (3, 1, 1), (1, 1, 4): e_x = (1, 0, 0), normal (2,0,0)×(0,0,3) = (0, −6, 0) → e_z = (0, −1, 0),
    e_y = e_z × e_x = (0, 0, 1); local corners (0, 0), (2, 0), (0, 3)."""
    T, xy = shells.local_frame(np.array([[1.0, 1, 1], [3.0, 1, 1], [1.0, 1, 4]]))
    np.testing.assert_allclose(T, [[1, 0, 0], [0, 0, 1], [0, -1, 0]], atol=1e-15)
    np.testing.assert_allclose(xy, [[0, 0], [2, 0], [0, 3]], atol=1e-15)
    Tk, xyk = shells.local_frame(np.array([[[0.0, 0, 0], [0.0, 2, 0], [0.0, 0, 1]]] * 2))
    assert Tk.shape == (2, 3, 3) and xyk.shape == (2, 3, 2)
    np.testing.assert_allclose(Tk[1], [[0, 1, 0], [0, 0, 1], [1, 0, 0]], atol=1e-15)
    with pytest.raises(FemurbookError, match=r"^xyz must have shape \(k, 3, 3\), got \(1, 4, 3\)$"):
        shells.local_frame(np.zeros((1, 4, 3)))
    with pytest.raises(FemurbookError, match=r"^triangle coordinates contain NaN or infinite values$"):
        shells.local_frame(np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, np.inf, 0]]))
    with pytest.raises(GeometryError, match=r"^degenerate triangle \(zero area or repeated node\): element 1$"):
        shells.local_frame(np.array([[[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0]], [[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]]]))
    # a sliver at 1e-6 of the size is still a triangle: (1e-6·1)/1² > 1e-12
    shells.local_frame(np.array([[0.0, 0, 0], [1.0, 0, 0], [0.5, 1e-6, 0]]))


def test_rotation_matrix_is_six_copies_of_the_frame():
    T = np.array([[[0.0, 1, 0], [0.0, 0, 1], [1.0, 0, 0]]])
    R = shells.rotation_matrix(T)[0]
    np.testing.assert_array_equal(R, np.kron(np.eye(6), T[0]))


def _rigid_shell(xyz, c, w):
    """Global element DOFs (18,) of the rigid motion u = c + w × x, θ = w."""
    u = c + np.cross(w, xyz)
    return np.column_stack([u, np.tile(w, (3, 1))]).ravel()


@pytest.mark.parametrize("membrane", ["opt", "cst"])
def test_free_shell_element_has_exactly_six_rigid_modes(membrane):
    """K = t·k_m + t³·k_b of a facet in a skew plane: the six rigid motions u = c + ω × x, θ = ω give no force,
    and there are exactly six zero eigenvalues."""
    xyz = np.array([[0.2, 0.1, -0.3], [1.9, 0.6, 0.4], [0.5, 1.4, 1.1]])
    km, kb = shells.element_matrices(xyz[None], 200.0, 0.3, membrane)
    t = 0.4
    K = t * km[0] + t**3 * kb[0]
    for i in range(3):
        for c, w in ((np.eye(3)[i], np.zeros(3)), (np.zeros(3), np.eye(3)[i])):
            np.testing.assert_allclose(K @ _rigid_shell(xyz, c, w), 0.0, atol=1e-10 * np.abs(K).max())
    ev = np.linalg.eigvalsh(K)
    # the CST's drilling spring is 1e-6 of E·A: far above round-off, far below the others
    assert np.sum(np.abs(ev) < 1e-12 * ev.max()) == 6


def test_flat_shell_blocks_are_the_membrane_and_the_plate():
    """In the z = 0 plane the frame is the identity: k_m holds the membrane at (u_x, u_y, θ_z) and k_b the DKT
    plate at (u_z, θ_x, θ_y) of each node, nothing else."""
    xyz = np.column_stack([GENERAL, np.zeros(3)])
    E, nu = 70.0, 0.25
    km, kb = shells.element_matrices(xyz[None], E, nu, "opt")
    m = [0, 1, 5, 6, 7, 11, 12, 13, 17]
    b = [2, 3, 4, 8, 9, 10, 14, 15, 16]
    assert list(shells.MEMBRANE_DOFS) == m and list(shells.BENDING_DOFS) == b
    np.testing.assert_allclose(km[0][np.ix_(m, m)], membranes.opt_membrane(GENERAL, 1.0, E, nu), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(kb[0][np.ix_(b, b)], plates.dkt_plate(GENERAL, 1.0, E, nu), rtol=1e-12, atol=1e-13)
    km[0][np.ix_(m, m)] = 0.0
    kb[0][np.ix_(b, b)] = 0.0
    assert np.abs(km).max() < 1e-14 and np.abs(kb).max() < 1e-14
    km1, kb1 = shells.element_matrices(xyz, E, nu, "opt")            # one (3, 3) triangle: a batch of one
    assert km1.shape == (1, 18, 18) and kb1.shape == (1, 18, 18)
    np.testing.assert_allclose(km1[0][np.ix_(m, m)], membranes.opt_membrane(GENERAL, 1.0, E, nu), rtol=1e-12, atol=1e-13)
    km_c, kb_d = shells.element_matrices(xyz[None], E, nu, "cst", "dkmt", thickness=[0.3])
    np.testing.assert_allclose(km_c[0][np.ix_(m, m)], membranes.membrane_batch(GENERAL[None], [E], [nu], "cst")[0],
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(kb_d[0][np.ix_(b, b)], plates.dkmt_plate(GENERAL, 0.3, E, nu), rtol=1e-12, atol=1e-13)


def test_principal_strain_and_strain_tensor_by_hand():
    """|c| + r with c = (e_xx + e_yy)/2 and r = √(((e_xx − e_yy)/2)² + (γ/2)²)."""
    e = np.array([[3e-3, -1e-3, 0.0], [0.0, 0.0, 2e-3], [-4e-3, -2e-3, 0.0], [1e-3, 1e-3, 0.0]])
    np.testing.assert_allclose(shells.principal_abs_max(e), [3e-3, 1e-3, 4e-3, 1e-3], rtol=1e-13)
    T = np.array([[[0.0, 1, 0], [0.0, 0, 1], [1.0, 0, 0]]])      # local x = global y, local y = global z
    S = shells.strain_tensor(T, np.array([[1e-3, 2e-3, 6e-4]]))[0]
    want = np.zeros((3, 3))
    want[1, 1], want[2, 2], want[1, 2], want[2, 1] = 1e-3, 2e-3, 3e-4, 3e-4
    np.testing.assert_allclose(S, want, atol=1e-18)


@pytest.mark.parametrize("membrane,bending", [("opt", "dkt"), ("cst", "dkt"), ("opt", "dkmt")])
def test_surface_strains_of_a_membrane_and_a_curvature_field_by_hand(membrane, bending):
    """A facet in the plane x = 0 (local x = global y, local y = global z, normal +x): in-plane stretch and
    quadratic out-of-plane w give top/bottom = ε_m ± (t/2)·κ, κ = −(kx, ky, kxy)."""
    xy = np.array([[0.0, 0.0], [2.0, 0.0], [0.7, 1.3]])
    xyz = np.column_stack([np.full(3, 5.0), xy[:, 0] - 1.0, xy[:, 1] + 2.0])   # local (x, y, z) = global (y, z, x)
    T0 = np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], float)
    T, lxy = shells.local_frame(xyz)
    np.testing.assert_allclose(T, T0, atol=1e-15)
    np.testing.assert_allclose(lxy, xy, atol=1e-15)
    a, b = (0.0, 2e-3, -1e-3), (0.0, 3e-3, 5e-4)
    mem = _linear_membrane(xy, a, b).reshape(3, 3)
    kx, ky, kxy = 4e-3, -1e-3, 2e-3
    ben = _quadratic_plate(xy, kx, ky, kxy).reshape(3, 3)
    # local DOFs (u, v, w, θx, θy, θz) → global: u_g = T0ᵀ u_l
    ul = np.column_stack([mem[:, 0], mem[:, 1], ben[:, 0], ben[:, 1], ben[:, 2], mem[:, 2]])
    ug = np.hstack([ul[:, :3] @ T0, ul[:, 3:] @ T0]).ravel()
    t = 0.2
    out = shells.surface_strains(xyz[None], [t], ug[None], membrane, bending, nu=0.3)
    em0 = np.array([2e-3, 5e-4, 2e-3])
    k0 = -np.array([kx, ky, kxy])
    em, kap = em0, k0
    tol = dict(rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(out["curvature"][0], kap, **tol)
    np.testing.assert_allclose(out["top"][0], em + t / 2 * kap, **tol)
    np.testing.assert_allclose(out["bottom"][0], em - t / 2 * kap, **tol)
    Eg = np.zeros((3, 3))
    Eg[1, 1], Eg[2, 2], Eg[1, 2] = em0[0], em0[1], em0[2] / 2
    Eg[2, 1] = Eg[1, 2]
    np.testing.assert_allclose(out["membrane"][0], Eg, **tol)
    top, bot = em0 + t / 2 * k0, em0 - t / 2 * k0
    np.testing.assert_allclose(out["max_abs_principal"][0],
                               max(shells.principal_abs_max(top), shells.principal_abs_max(bot)), rtol=1e-9)
    if bending == "dkmt":
        np.testing.assert_allclose(out["transverse_shear"], 0.0, atol=1e-14)
    else:
        assert "transverse_shear" not in out
    geo = shells.recovery_geometry(xyz[None], membrane, bending)
    assert ("Bb" in geo) == (bending == "dkt")
    again = shells.surface_strains(xyz[None], [t], ug[None], membrane, bending, nu=0.3, geometry=geo)
    for k in ("top", "bottom", "curvature", "max_abs_principal"):
        np.testing.assert_allclose(again[k], out[k], rtol=1e-14, atol=1e-18)
    with pytest.raises(FemurbookError, match=r'^membrane must be "opt" or "cst", got \'q4\'$'):
        shells.surface_strains(xyz[None], [t], ug[None], "q4", bending)


# ------------------------------------------------------------------------------------------ beams
def _beam_local(L, EA, EIy, EIz, GJ):
    """The 12 × 12 local frame-element stiffness (Przemieniecki 1968, ch. 5) entry by entry; DOFs
    u v w θx θy θz at a, then at b; θy = −w′."""
    k = np.zeros((12, 12))
    e = {(0, 0): EA / L, (0, 6): -EA / L, (6, 6): EA / L,
         (3, 3): GJ / L, (3, 9): -GJ / L, (9, 9): GJ / L,
         (1, 1): 12 * EIz / L**3, (1, 5): 6 * EIz / L**2, (1, 7): -12 * EIz / L**3, (1, 11): 6 * EIz / L**2,
         (5, 5): 4 * EIz / L, (5, 7): -6 * EIz / L**2, (5, 11): 2 * EIz / L,
         (7, 7): 12 * EIz / L**3, (7, 11): -6 * EIz / L**2, (11, 11): 4 * EIz / L,
         (2, 2): 12 * EIy / L**3, (2, 4): -6 * EIy / L**2, (2, 8): -12 * EIy / L**3, (2, 10): -6 * EIy / L**2,
         (4, 4): 4 * EIy / L, (4, 8): 6 * EIy / L**2, (4, 10): 2 * EIy / L,
         (8, 8): 12 * EIy / L**3, (8, 10): 6 * EIy / L**2, (10, 10): 4 * EIy / L}
    for (i, j), v in e.items():
        k[i, j] = k[j, i] = v
    return k


def test_circle_section_and_reference_axis_by_hand():
    s = beams.circle_section(2.0)
    assert s["A"] == pytest.approx(4 * np.pi) and s["I"] == pytest.approx(4 * np.pi) and s["J"] == pytest.approx(8 * np.pi)
    s = beams.circle_section([1.0, 3.0])
    np.testing.assert_allclose(s["I"], [np.pi / 4, 81 * np.pi / 4])
    np.testing.assert_array_equal(beams.reference_axis([[3, -1, 2], [1, 1, 5], [0, 0, 1], [5, 0, 0], [2, -3, 1]]),
                                  [1, 0, 0, 1, 2])


def test_local_frames_by_hand():
    """Along x: g = y (tie y, z → y), z = x × y = z, y = z × x = y: the identity. Along z: g = x,
    z = ẑ × x̂ = ŷ, y = ŷ × ẑ = x̂. Along y: g = x, z = ŷ × x̂ = −ẑ, y = −ẑ × ŷ = x̂."""
    F = beams.local_frames(np.array([[2.0, 0, 0], [0, 0, 3.0], [0, 2.0, 0]]))
    np.testing.assert_allclose(F[0], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(F[1], [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(F[2], [[0, 1, 0], [1, 0, 0], [0, 0, -1]], atol=1e-15)
    r = 1 / np.sqrt(2)
    F = beams.local_frames([1.0, 0, 0], orientation=[0.5, 1.0, 1.0])      # its part along the beam is removed
    np.testing.assert_allclose(F[0], [[1, 0, 0], [0, r, -r], [0, r, r]], atol=1e-15)
    with pytest.raises(FemurbookError, match=r"^the orientation vector is parallel to a beam: it cannot fix the local z"):
        beams.local_frames([[1.0, 0, 0]], orientation=[3.0, 0, 0])
    L, Fg = beams.beam_geometry(np.array([[0.0, 0, 0], [2.0, 0, 0], [0.0, 3, 4]]), np.array([[0, 1], [2, 0]]))
    np.testing.assert_allclose(L, [2.0, 5.0])
    np.testing.assert_allclose(Fg[1, 0], [0, -0.6, -0.8])


def test_local_stiffness_is_the_textbook_matrix():
    L, EA, EIy, EIz, GJ = 2.0, 10.0, 3.0, 5.0, 7.0
    np.testing.assert_allclose(beams.local_stiffness(L, EA, EIy, EIz, GJ)[0], _beam_local(L, EA, EIy, EIz, GJ),
                               rtol=1e-14, atol=1e-14)
    k = beams.local_stiffness([1.0, 4.0], [1.0, 2.0], 0.0, 0.0, 0.0)
    assert k.shape == (2, 12, 12) and k[1, 0, 0] == 0.5 and k[1, 6, 0] == -0.5


def test_to_global_is_t_transpose_k_t():
    R = beams.local_frames([[0.0, 2.0, 0.0]])[0]
    k = _beam_local(2.0, 10.0, 3.0, 5.0, 7.0)
    T = np.kron(np.eye(4), R)
    np.testing.assert_allclose(beams.to_global(k[None], R[None])[0], T.T @ k @ T, atol=1e-12)


def _cantilever_tip(K, F):
    """Tip DOFs of a beam clamped at node a under tip load F (6,): the lower-right 6 × 6 block solved."""
    return np.linalg.solve(K[6:, 6:], F)


def test_cantilever_closed_forms_in_a_skew_direction():
    """L = 3 along (1, 2, 2)/3, E = 1000, G = 400, A = 2, I = 0.5, J = 0.8: axial PL/EA, torsion TL/GJ, tip force
    PL³/3EI and rotation PL²/2EI, tip moment ML/EI and deflection ML²/2EI."""
    xa, xb = np.zeros(3), np.array([1.0, 2.0, 2.0])
    E, G, A, I, J, L = 1000.0, 400.0, 2.0, 0.5, 0.8, 3.0
    K = beams.beam3e(xa, xb, E, G, A, I, I, J)
    ex = xb / 3
    p = np.array([2.0, -1.0, 0.0]) / np.sqrt(5)                           # ⟂ to the beam
    P = 5.0
    u = _cantilever_tip(K, np.r_[P * ex, 0, 0, 0])
    np.testing.assert_allclose(u[:3], P * L / (E * A) * ex, rtol=1e-12, atol=1e-15)
    u = _cantilever_tip(K, np.r_[0, 0, 0, P * ex])
    np.testing.assert_allclose(u[3:], P * L / (G * J) * ex, rtol=1e-12, atol=1e-15)
    u = _cantilever_tip(K, np.r_[P * p, 0, 0, 0])
    np.testing.assert_allclose(u[:3], P * L**3 / (3 * E * I) * p, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(u[3:], P * L**2 / (2 * E * I) * np.cross(ex, p), rtol=1e-12, atol=1e-12)
    q = np.cross(ex, p)                                                   # the moment axis
    u = _cantilever_tip(K, np.r_[0, 0, 0, P * q])
    np.testing.assert_allclose(u[3:], P * L / (E * I) * q, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(u[:3], P * L**2 / (2 * E * I) * np.cross(q, ex), rtol=1e-12, atol=1e-12)


def test_cantilever_along_x_tells_iy_from_iz_and_its_section_forces():
    """Along x (frame = identity): a load along y bends about z (EIz), along z about y (EIy)."""
    xa, xb = np.zeros(3), np.array([2.0, 0, 0])
    E, G, A, Iy, Iz, J, L, P = 100.0, 40.0, 1.0, 2.0, 5.0, 3.0, 2.0, 1.5
    K = beams.beam3e(xa, xb, E, G, A, Iy, Iz, J)
    np.testing.assert_allclose(K, _beam_local(L, E * A, E * Iy, E * Iz, G * J), rtol=1e-13, atol=1e-13)
    u = _cantilever_tip(K, np.r_[0, P, 0, 0, 0, 0])
    np.testing.assert_allclose(u, [0, P * L**3 / (3 * E * Iz), 0, 0, 0, P * L**2 / (2 * E * Iz)], atol=1e-14)
    u = _cantilever_tip(K, np.r_[0, 0, P, 0, 0, 0])
    np.testing.assert_allclose(u, [0, 0, P * L**3 / (3 * E * Iy), 0, -P * L**2 / (2 * E * Iy), 0], atol=1e-14)
    # section forces of the tip load along y: shear P at both ends, moment P·L at the root and 0 at the tip;
    # with an axial pull N as well, tension at both ends
    u = _cantilever_tip(K, np.r_[2.0, P, 0, 0, 0, 0])
    s = beams.beam3s(xa, xb, np.r_[np.zeros(6), u], E, G, A, Iy, Iz, J)
    np.testing.assert_allclose(s, [[2.0, P, 0, 0, 0, P * L], [2.0, P, 0, 0, 0, 0]], atol=1e-12)
    # a tip torque Tq: the section torque is Tq at both ends (G·J = 120, twist Tq·L/GJ)
    u = _cantilever_tip(K, np.r_[0, 0, 0, 0.6, 0, 0])
    assert u[3] == pytest.approx(0.6 * L / (G * J), rel=1e-12)
    np.testing.assert_allclose(beams.beam3s(xa, xb, np.r_[np.zeros(6), u], E, G, A, Iy, Iz, J),
                               [[0, 0, 0, 0.6, 0, 0], [0, 0, 0, 0.6, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(beams.beam3s(xa, xb, np.r_[np.zeros(9), 0.1, 0, 0], E, G, A, Iy, Iz, J)[1],
                               [0, 0, 0, G * J * 0.1 / L, 0, 0], atol=1e-12)
    # a skew beam: the same forces in its own axes
    R = beams.local_frames([[1.0, 2.0, 2.0]])[0]
    Ks = beams.beam3e(xa, np.array([2.0, 4.0, 4.0]) / 3, E, G, A, Iy, Iz, J)
    us = _cantilever_tip(Ks, np.r_[R.T @ [2.0, P, 0], 0, 0, 0])
    np.testing.assert_allclose(beams.beam3s(xa, np.array([2.0, 4.0, 4.0]) / 3, np.r_[np.zeros(6), us],
                                            E, G, A, Iy, Iz, J), s, atol=1e-11)


def test_unit_matrices_are_ea_and_ei_terms_of_a_circle():
    """K = E·A·K_axial + E·I·K_flex, K_flex = bending (EI = 1) + torsion GJ/E·I = 2I·/(2(1 + ν))/I = 1/(1 + ν)."""
    nodes = np.array([[0.0, 0, 0], [2.0, 0, 0]])
    L, F = beams.beam_geometry(nodes, np.array([[0, 1]]))
    ka, kf = beams.unit_matrices(L, F, 0.25)
    np.testing.assert_allclose(ka[0], _beam_local(2.0, 1.0, 0, 0, 0), atol=1e-15)
    np.testing.assert_allclose(kf[0], _beam_local(2.0, 0, 1.0, 1.0, 0.8), atol=1e-15)


def test_curvatures_of_a_cubic_and_the_surface_strain_by_hand():
    """Along x, v = αx² + βx³ and w = γx² + δx³ (θz = v′, θy = −w′): κz = 2α, 2α + 6βL; κy = 2γ, 2γ + 6δL."""
    L, al, be, ga, de = 2.0, 1e-3, -2e-4, 3e-4, 5e-4
    u = np.zeros(12)
    u[7], u[11] = al * L**2 + be * L**3, 2 * al * L + 3 * be * L**2
    u[8], u[10] = ga * L**2 + de * L**3, -(2 * ga * L + 3 * de * L**2)
    u[6], u[9] = 4e-3, 0.01                                         # stretch and twist at b
    length, frames = np.array([L]), np.eye(3)[None]
    kz, ky = beams.curvatures(length, beams.local_displacements(frames, u[None]))
    np.testing.assert_allclose(kz[0], [2 * al, 2 * al + 6 * be * L], rtol=1e-12)
    np.testing.assert_allclose(ky[0], [2 * ga, 2 * ga + 6 * de * L], rtol=1e-12)
    r = 0.5
    out = beams.surface_strains(length, frames, np.array([r]), u[None])
    assert out["axial"][0] == pytest.approx(2e-3, rel=1e-12)
    bend = r * np.hypot([2 * al, 2 * al + 6 * be * L], [2 * ga, 2 * ga + 6 * de * L])
    np.testing.assert_allclose(out["bending"][0], bend, rtol=1e-12)
    assert out["surface"][0] == pytest.approx(2e-3 + bend.max(), rel=1e-12)
    assert out["torsion"][0] == pytest.approx(r * 0.01 / L, rel=1e-12)
    u[6] = -4e-3                                                     # compression: the surface strain is negative
    assert beams.surface_strains(length, frames, np.array([r]), u[None])["surface"][0] == pytest.approx(
        -(2e-3 + bend.max()), rel=1e-12)


def test_the_axial_tie_decides_the_sign():
    """L = 1, r = 1, θz = ∓½ at the ends: κ = 1 at both, r|κ| = 1. An axial strain −1e-9 is a tie (+), −2e-9 is not."""
    assert beams.AXIAL_TIE == 1e-9
    length, frames, r = np.array([1.0]), np.eye(3)[None], np.array([1.0])
    u = np.zeros(12)
    u[5], u[11] = -0.5, 0.5
    out = beams.surface_strains(length, frames, r, u[None])
    np.testing.assert_allclose(out["bending"][0], [1.0, 1.0], rtol=1e-15)
    assert out["surface"][0] == 1.0
    for ax, sign in ((-1e-9, 1.0), (-2e-9, -1.0), (1e-3, 1.0)):
        u[6] = ax
        assert beams.surface_strains(length, frames, r, u[None])["surface"][0] == pytest.approx(sign * (abs(ax) + 1.0),
                                                                                                rel=1e-15)


def test_end_forces_are_k_times_u():
    """end_forces of a circular beam along x against the textbook matrix with EA = Eπr², EI = Eπr⁴/4,
    GJ = E/(2(1 + ν))·πr⁴/2; and of a skew beam against beam3e."""
    rng = np.random.default_rng(3)
    u = rng.normal(size=(1, 12))
    E, nu, r, L = 50.0, 0.3, 0.7, 2.5
    EA, EI, GJ = E * np.pi * r**2, E * np.pi * r**4 / 4, E / (2 * 1.3) * np.pi * r**4 / 2
    f = beams.end_forces(np.array([L]), np.eye(3)[None], E, nu, np.array([r]), u)
    np.testing.assert_allclose(f[0], _beam_local(L, EA, EI, EI, GJ) @ u[0], rtol=1e-12, atol=1e-12)
    nodes = np.array([[0.3, 0.1, 0.2], [1.3, 2.1, 2.2]])
    Ls, F = beams.beam_geometry(nodes, np.array([[0, 1]]))
    K = beams.beam3e(nodes[0], nodes[1], E, E / 2.6, np.pi * r**2, np.pi * r**4 / 4, np.pi * r**4 / 4, np.pi * r**4 / 2)
    np.testing.assert_allclose(beams.end_forces(Ls, F, E, nu, np.array([r]), u)[0], K @ u[0], rtol=1e-11, atol=1e-11)


# ------------------------------------------------------------------------------------------ solids
TET = np.array([[0.0, 0, 0], [2.0, 0, 0], [0.0, 3, 0], [0.0, 0, 4]])   # V = 2·3·4/6 = 4


def _tet_b_by_hand():
    """B (6 × 12) of TET: ∇L1 = (−1/2, −1/3, −1/4), ∇L2 = (1/2, 0, 0), ∇L3 = (0, 1/3, 0), ∇L4 = (0, 0, 1/4);
    Voigt rows xx, yy, zz, xy, yz, zx."""
    g = np.array([[-1 / 2, -1 / 3, -1 / 4], [1 / 2, 0, 0], [0, 1 / 3, 0], [0, 0, 1 / 4]])
    B = np.zeros((6, 12))
    for a, (gx, gy, gz) in enumerate(g):
        B[:, 3 * a:3 * a + 3] = [[gx, 0, 0], [0, gy, 0], [0, 0, gz], [gy, gx, 0], [0, gz, gy], [gz, 0, gx]]
    return B


def test_elasticity_matrix_by_hand():
    """E = 100, ν = 0.25: λ = Eν/((1 + ν)(1 − 2ν)) = 40, μ = E/2(1 + ν) = 40."""
    D = solids.elasticity_matrix(100.0, 0.25)[0]
    want = np.zeros((6, 6))
    want[:3, :3] = 40.0
    want[[0, 1, 2], [0, 1, 2]] = 120.0
    want[[3, 4, 5], [3, 4, 5]] = 40.0
    np.testing.assert_allclose(D, want, rtol=1e-14)
    assert solids.elasticity_matrix([1.0, 2.0], 0.0).shape == (2, 6, 6)


def test_linear_tet_volume_and_stiffness_by_hand():
    """K = V·Bᵀ D B with V = 4 and B, D written out (per MPa of E, ν = 0.25)."""
    conn = np.array([[0, 1, 2, 3]])
    np.testing.assert_allclose(solids.volumes(TET, conn), [4.0], rtol=1e-14)
    B = _tet_b_by_hand()
    Bq, det = solids.strain_operators(TET[None], solids.RULES[4][0])
    np.testing.assert_allclose(Bq[0, 0], B, atol=1e-15)
    assert det[0, 0] == pytest.approx(24.0)
    D = solids.elasticity_matrix(100.0, 0.25)[0] / 100.0
    np.testing.assert_allclose(solids.unit_matrices(TET[None], 0.25)[0], 4.0 * B.T @ D @ B, rtol=1e-12, atol=1e-15)
    w = np.linalg.eigvalsh(solids.unit_matrices(TET[None], 0.25)[0])
    assert np.sum(np.abs(w) < 1e-12 * w.max()) == 6
    # a linear field's strain at the centroid
    Gm = np.array([[1e-3, 2e-3, 0.0], [0.0, -1e-3, 5e-4], [3e-4, 0.0, 2e-3]])       # du_a/dx_b
    ue = (TET @ Gm.T + [0.1, 0.2, 0.3]).ravel()
    e = solids.centroid_strains(TET[None], ue[None])[0]
    np.testing.assert_allclose(e, [1e-3, -1e-3, 2e-3, 2e-3, 5e-4, 3e-4], rtol=1e-12, atol=1e-16)


def test_ten_node_tet_shape_functions_and_rules():
    """N_i is 1 at its own node and 0 at the other nine; dN/d(ξ, η, ζ) matches a central difference of N;
    the four-point rule's weights sum to 1/6."""
    Lc = np.vstack([np.eye(4), [0.5 * (np.eye(4)[a] + np.eye(4)[b]) for a, b in solids.MID_EDGES]])
    np.testing.assert_allclose(solids.shape_functions(Lc, 10), np.eye(10), atol=1e-15)
    np.testing.assert_allclose(solids.shape_functions(Lc[:4], 4), np.eye(4), atol=1e-15)
    p = np.array([0.2, 0.15, 0.35])
    h = 1e-6

    def N(q):
        return solids.shape_functions(np.array([[1 - q.sum(), *q]]), 10)[0]

    dN = solids.shape_derivatives(np.array([[1 - p.sum(), *p]]), 10)[0]
    fd = np.column_stack([(N(p + h * np.eye(3)[d]) - N(p - h * np.eye(3)[d])) / (2 * h) for d in range(3)])
    np.testing.assert_allclose(dN, fd, atol=1e-8)
    np.testing.assert_allclose(solids.shape_derivatives(np.array([[0.25] * 4]), 4)[0],
                               [[-1, -1, -1], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    for nn in (4, 10):
        pts, w = solids.RULES[nn]
        assert w.sum() == pytest.approx(1 / 6, rel=1e-15) and np.allclose(pts.sum(axis=1), 1.0)


def test_ten_node_tet_quadratic_field_and_energy():
    """A quadratic displacement on a 10-node tet (straight edges): strain at the centroid exact, volume 4,
    six rigid modes, and the energy ∫ εᵀDε dV equal to the exact quadratic rule V(−1/20 Σ corners + 1/5 Σ mid-edges)."""
    nodes, conn = solids.quadratic_tets(TET, np.array([[0, 1, 2, 3]]))
    xyz = nodes[conn]
    np.testing.assert_allclose(solids.volumes(nodes, conn), [4.0], rtol=1e-13)
    Q = np.array([1e-3, -2e-3, 5e-4])

    def field(x):
        """u = G x + s (Q·x)(c·x), s = (1, ½, −1), c = (1, −1, 2)·1e-2: quadratic."""
        Gm = np.array([[1e-3, 2e-3, 0.0], [0.0, -1e-3, 5e-4], [3e-4, 0.0, 2e-3]])
        c = np.array([1.0, -1.0, 2.0]) * 1e-2
        return x @ Gm.T + (x @ Q)[:, None] * (x @ c)[:, None] * np.array([1.0, 0.5, -1.0])

    def grad(x):
        Gm = np.array([[1e-3, 2e-3, 0.0], [0.0, -1e-3, 5e-4], [3e-4, 0.0, 2e-3]])
        c = np.array([1.0, -1.0, 2.0]) * 1e-2
        s = np.array([1.0, 0.5, -1.0])
        return Gm + np.outer(s, Q * (x @ c) + c * (x @ Q))

    def voigt(H):
        return np.array([H[0, 0], H[1, 1], H[2, 2], H[0, 1] + H[1, 0], H[1, 2] + H[2, 1], H[2, 0] + H[0, 2]])

    ue = field(xyz[0]).ravel()
    np.testing.assert_allclose(solids.centroid_strains(xyz, ue[None])[0], voigt(grad(TET.mean(axis=0))),
                               rtol=1e-10, atol=1e-16)
    K = solids.unit_matrices(xyz, 0.3)[0]
    w = np.linalg.eigvalsh(K)
    assert np.sum(np.abs(w) < 1e-12 * w.max()) == 6
    D = solids.elasticity_matrix(1.0, 0.3)[0]
    e = [voigt(grad(x)) @ D @ voigt(grad(x)) for x in xyz[0]]
    exact = 4.0 * (-sum(e[:4]) / 20 + sum(e[4:]) / 5)
    assert ue @ K @ ue == pytest.approx(exact, rel=1e-10)


def test_quadratic_tets_share_the_mid_edge_nodes_in_sorted_edge_order():
    nodes = np.vstack([TET, [[1.0, 1.0, 1.0]]])
    tets = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
    n2, c2 = solids.quadratic_tets(nodes, tets)
    assert n2.shape == (14, 3)                 # 5 corners and the 9 distinct edges
    # sorted edges (0,1) (0,2) (0,3) (1,2) (1,3) (1,4) (2,3) (2,4) (3,4) → 5 … 13
    np.testing.assert_array_equal(c2, [[0, 1, 2, 3, 5, 8, 6, 7, 9, 11], [1, 2, 3, 4, 8, 11, 9, 10, 12, 13]])
    np.testing.assert_allclose(n2[10], 0.5 * (nodes[1] + nodes[4]))
    np.testing.assert_allclose(n2[6], [0.0, 1.5, 0.0])


def test_check_tets_names_the_bad_element_and_recover_by_hand():
    nodes = np.vstack([TET, [[0.0, 0.0, 0.0]]])
    solids.check_tets(TET, np.array([[0, 1, 2, 3]]))
    with pytest.raises(FemurbookError, match=r"^solid element 1 \(nodes \[0, 2, 1, 3\]\) is inside out \(swap its "
                                             r"second and third corner\): its corner 4 must lie on the positive side"):
        solids.check_tets(nodes, np.array([[0, 1, 2, 3], [0, 2, 1, 3]]))
    flat = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0], [1.0, 1, 0]])
    with pytest.raises(FemurbookError, match=r"^solid element 0 \(nodes \[0, 1, 2, 3\]\) is degenerate \(flat or "
                                             r"collapsed\): its corner 4"):
        solids.check_tets(flat, np.array([[0, 1, 2, 3]]))
    # the threshold is 1e-9·s³, s the largest corner offset from the centroid, whatever the position
    far = TET / 4 + [1e4, -3e4, 2e4]
    solids.check_tets(far, np.array([[0, 1, 2, 3]]))
    # each element against its own size: a 1e-3 copy of TET beside TET is no sliver
    both = np.vstack([TET, TET * 1e-3 + [5.0, 5.0, 5.0]])
    solids.check_tets(both, np.array([[0, 1, 2, 3], [4, 5, 6, 7]]))
    # legs 100 and a height h: 6V = 1e4·h against 1e-9·75³ = 4.2e-4 (s = 75 from the centroid (25, 25, h/4))
    for h, ok in ((1e-6, True), (1e-8, False)):
        sliver = np.array([[0.0, 0, 0], [100.0, 0, 0], [0.0, 100, 0], [0.0, 0, h]])
        if ok:
            solids.check_tets(sliver, np.array([[0, 1, 2, 3]]))
        else:
            with pytest.raises(FemurbookError, match="is degenerate"):
                solids.check_tets(sliver, np.array([[0, 1, 2, 3]]))
    # von Mises: uniaxial σ → σ, pure shear τ → √3 τ, hydrostatic → 0
    s = np.array([[100.0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 10.0, 0], [5.0, 5.0, 5.0, 0, 0, 0], [0, 0, 0, 0, 0, 10.0]])
    np.testing.assert_allclose(solids.von_mises(s), [100.0, 10 * np.sqrt(3), 0.0, 10 * np.sqrt(3)], atol=1e-12)
    # a uniaxial strain ε_xx = 1e-3 (u = 1e-3·x) with ν = 0.25, E = 100: σ = (λ + 2μ, λ, λ)·ε = (0.12, 0.04, 0.04)
    ue = np.column_stack([1e-3 * TET[:, 0], np.zeros(4), np.zeros(4)]).ravel()
    out = solids.recover(TET[None], 100.0, 0.25, ue[None])
    np.testing.assert_allclose(out["solid_strain"][0], [1e-3, 0, 0, 0, 0, 0], atol=1e-18)
    np.testing.assert_allclose(out["solid_stress"][0], [0.12, 0.04, 0.04, 0, 0, 0], rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(out["solid_von_mises"], [0.08], rtol=1e-12)
    empty = solids.recover(np.zeros((0, 4, 3)), 100.0, 0.25, np.zeros((0, 12)))
    assert empty["solid_stress"].shape == (0, 6) and empty["solid_von_mises"].shape == (0,)


# ------------------------------------------------------------------------------------------ element sets
def _dofs(n):
    return np.arange(6 * n).reshape(n, 6)


def test_bar_set_by_hand():
    """A 3-4-5 bar (1, 2, 3)→(4, 6, 3), E = 200, A = 2: E·A/L = 80 N/mm along n = (0.6, 0.8, 0); and a bar along z."""
    nodes = np.array([[1.0, 2, 3], [4.0, 6, 3], [0.0, 0, 0], [0.0, 0, 2]])
    bs = elements.BarSet(nodes, np.array([[0, 1], [2, 3]]), 200.0)
    assert (len(bs), bs.kind, bs.element, bs.values, bs.adapted, bs.rotational, bs.linear) == (
        2, "bars", "bar", ("area", "E"), True, False, True)
    np.testing.assert_array_equal(bs.edof(_dofs(4), 3), [[0, 1, 2, 6, 7, 8], [12, 13, 14, 18, 19, 20]])
    np.testing.assert_array_equal(bs.edof(_dofs(4), 2), [[0, 1, 6, 7], [12, 13, 18, 19]])
    area = np.array([2.0, 0.5])
    nn = np.array([[0.36, 0.48, 0], [0.48, 0.64, 0], [0, 0, 0]])
    K0 = 80.0 * np.block([[nn, -nn], [-nn, nn]])
    zz = np.zeros((3, 3))
    zz[2, 2] = 50.0                                          # 200·0.5/2
    K1 = np.block([[zz, -zz], [-zz, zz]])
    np.testing.assert_allclose(bs.matrices(area), [K0, K1], atol=1e-12)
    np.testing.assert_allclose(bs.matrices(area, np.array([1])), [K1], atol=1e-12)
    np.testing.assert_allclose(bs.coefficients(area)[0], [400.0, 100.0])
    np.testing.assert_allclose(bs.unit_terms()[0][0], K0 / 400.0, atol=1e-15)
    u = np.array([[0, 0, 0, 0.03, 0.04, 0.2], [0, 0, 0, 0, 0, -0.002]])
    np.testing.assert_allclose(bs.nodal_forces(area, u), [K0 @ u[0], K1 @ u[1]], atol=1e-12)
    np.testing.assert_allclose(bs.nodal_forces(area, u[1:], np.array([1])), [K1 @ u[1]], atol=1e-12)
    rec = bs.recover(area, u)
    np.testing.assert_allclose(rec["strain"], [0.01, -0.001], rtol=1e-12)
    np.testing.assert_allclose(rec["force"], [4.0, -0.1], rtol=1e-12)


def test_shell_set_is_t_km_plus_t_cubed_kb():
    """Two flat facets in z = 0 (CST): K = t·k_m + t³·k_b; the membrane block of the unit right triangle is the CST
    written out above times t, the bending block t³·DKT."""
    nodes = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0], [1.0, 1, 0]])
    conn = np.array([[0, 1, 2], [1, 3, 2]])
    ss = elements.ShellSet(nodes, conn, 1.0, 0.0, np.array([1.0, 1.0]), "cst", "dkt")
    assert (ss.kind, ss.element, ss.values, ss.adapted, ss.rotational, ss.linear) == (
        "shells", "shell", ("thickness", "E", "nu"), True, True, True)
    np.testing.assert_array_equal(ss.edof(_dofs(4), 3)[1], np.r_[6:12, 18:24, 12:18])
    t = np.array([2.0, 0.5])
    K = ss.matrices(t)
    uv = [0, 1, 6, 7, 12, 13]
    cst = np.array([[0.75, 0.25, -0.5, -0.25, -0.25, 0.0], [0.25, 0.75, 0.0, -0.25, -0.25, -0.5],
                    [-0.5, 0.0, 0.5, 0.0, 0.0, 0.0], [-0.25, -0.25, 0.0, 0.25, 0.25, 0.0],
                    [-0.25, -0.25, 0.0, 0.25, 0.25, 0.0], [0.0, -0.5, 0.0, 0.0, 0.0, 0.5]])
    drill = membranes.cst_drilling(RIGHT[None], 1.0)[0]          # the CST's 1e-6·E·A spring also ties u, v
    np.testing.assert_allclose(K[0][np.ix_(uv, uv)], 2.0 * (cst + drill[np.ix_([0, 1, 3, 4, 6, 7], [0, 1, 3, 4, 6, 7])]),
                               atol=1e-14)
    np.testing.assert_allclose(K[0][np.ix_(uv, uv)], 2.0 * cst, atol=1e-5)
    b = [2, 3, 4, 8, 9, 10, 14, 15, 16]
    np.testing.assert_allclose(K[0][np.ix_(b, b)], plates.dkt_plate(RIGHT, 2.0, 1.0, 0.0), rtol=1e-12, atol=1e-14)
    km, kb = shells.element_matrices(nodes[conn], 1.0, 0.0, "cst")
    np.testing.assert_allclose(K, t[:, None, None] * km + t[:, None, None] ** 3 * kb, rtol=1e-13, atol=1e-15)
    c = ss.coefficients(t)
    np.testing.assert_array_equal(c[0], t)
    np.testing.assert_array_equal(c[1], t**3)
    assert len(ss.unit_terms()) == 2
    # after keep_only the kept elements come back unchanged, the others rebuilt
    ss.keep_only(np.array([1]))
    np.testing.assert_array_equal(ss.matrices(t, np.array([1])), K[1:])
    np.testing.assert_array_equal(ss.matrices(t), K)
    np.testing.assert_array_equal(ss.matrices(t, np.array([0])), K[:1])
    u = np.zeros((2, 18))
    u[:, 0::6] = nodes[conn][:, :, 0] * 1e-3                 # u_x = 1e-3·x: uniaxial stretch
    np.testing.assert_allclose(ss.nodal_forces(t, u), np.einsum("eij,ej->ei", K, u), atol=1e-15)
    rec = ss.recover(t, u)
    np.testing.assert_allclose(rec["strain"], [1e-3, 1e-3], rtol=1e-12)
    np.testing.assert_allclose(rec["membrane_strain"][:, 0, 0], 1e-3, rtol=1e-12)
    np.testing.assert_allclose(rec["surface_strain"]["top"][0], [1e-3, 0, 0], atol=1e-15)
    np.testing.assert_allclose(rec["surface_strain"]["bottom"][0], [1e-3, 0, 0], atol=1e-15)


def test_shell_set_with_transverse_shear_rebuilds_at_the_new_thickness():
    nodes = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0], [1.0, 1, 0]])
    conn = np.array([[0, 1, 2], [1, 3, 2]])
    ss = elements.ShellSet(nodes, conn, 10.0, 0.3, np.array([0.2, 0.2]), "opt", "dkmt")
    assert ss.linear is False
    t = np.array([0.4, 0.1])
    K = ss.matrices(t)
    km, kb = shells.element_matrices(nodes[conn], 10.0, 0.3, "opt", "dkmt", thickness=t)
    np.testing.assert_allclose(K, t[:, None, None] * km + kb, rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(ss.kb_thickness, t)
    np.testing.assert_array_equal(ss.matrices(t, np.array([1])), K[1:])
    t *= 2.0                                                 # the caller's array changed in place: rebuilt
    np.testing.assert_array_equal(ss.kb_thickness, [0.4, 0.1])
    km2, kb2 = shells.element_matrices(nodes[conn], 10.0, 0.3, "opt", "dkmt", thickness=t)
    np.testing.assert_allclose(ss.matrices(t), t[:, None, None] * km2 + kb2, rtol=1e-13, atol=1e-15)
    t /= 2.0
    ss.keep_only(np.array([0]))                              # a set that rebuilds keeps everything
    np.testing.assert_array_equal(ss.matrices(t), K)
    rec = ss.recover(t, np.zeros((2, 18)))
    np.testing.assert_array_equal(rec["strain"], [0.0, 0.0])


def test_beam_set_by_hand():
    """Beams along x and along z, r = 0.5 and 1, E = 80, ν = 0.25: K = E·πr²·K_axial + E·πr⁴/4·K_flex."""
    nodes = np.array([[0.0, 0, 0], [2.0, 0, 0], [2.0, 0, 3.0]])
    bs = elements.BeamSet(nodes, np.array([[0, 1], [1, 2]]), 80.0, 0.25)
    assert (bs.kind, bs.element, bs.values, bs.adapted, bs.rotational, bs.stiffens_rotations, bs.sparse_terms) == (
        "beams", "beam", ("radius", "E", "nu"), True, True, True, True)
    np.testing.assert_array_equal(bs.edof(_dofs(3), 3)[1], np.r_[6:18])
    r = np.array([0.5, 1.0])
    cA, cI = bs.coefficients(r)
    np.testing.assert_allclose(cA, 80 * np.pi * r**2)
    np.testing.assert_allclose(cI, 80 * np.pi * r**4 / 4)
    EA, EI = 80 * np.pi * 0.25, 80 * np.pi * 0.0625 / 4
    K0 = _beam_local(2.0, EA, EI, EI, 80 / 2.5 * np.pi * 0.0625 / 2)
    K = bs.matrices(r)
    np.testing.assert_allclose(K[0], K0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(bs.matrices(r, np.array([0])), [K0], rtol=1e-12, atol=1e-12)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(2, 12)) * 1e-3
    np.testing.assert_allclose(bs.nodal_forces(r, u), np.einsum("eij,ej->ei", K, u), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(bs.nodal_forces(r, u[1:], np.array([1])), [K[1] @ u[1]], rtol=1e-10, atol=1e-12)
    u = np.zeros((2, 12))
    u[0, 6] = 2e-3                                            # the first beam stretched by 1e-3
    rec = bs.recover(r, u)
    np.testing.assert_allclose(rec["axial_strain"], [1e-3, 0.0], atol=1e-18)
    np.testing.assert_allclose(rec["force"], [EA * 1e-3, 0.0], rtol=1e-12)
    np.testing.assert_allclose(rec["strain"], [1e-3, 0.0], atol=1e-18)
    assert rec["bending_strain"].shape == (2, 2)


def test_solid_set_by_hand():
    nodes = np.vstack([TET, [[2.0, 3.0, 4.0]]])
    ss = elements.SolidSet(nodes, np.array([[0, 1, 2, 3], [1, 4, 2, 3]]), 0.25)
    assert (ss.kind, ss.element, ss.values, ss.adapted, ss.rotational, ss.nodes_per_element) == (
        "solids", "solid", ("E", "nu"), False, False, (4, 10))
    np.testing.assert_array_equal(ss.edof(_dofs(5), 3)[0], [0, 1, 2, 6, 7, 8, 12, 13, 14, 18, 19, 20])
    B = _tet_b_by_hand()
    D = solids.elasticity_matrix(1.0, 0.25)[0]
    E = np.array([100.0, 3.0])
    K = ss.matrices(E)
    np.testing.assert_allclose(K[0], 400.0 * B.T @ D @ B, rtol=1e-12, atol=1e-13)
    np.testing.assert_array_equal(ss.matrices(E, np.array([1])), K[1:])
    np.testing.assert_array_equal(ss.coefficients(E)[0], E)
    ue = np.column_stack([1e-3 * nodes[ss.conn][:, :, 0], np.zeros((2, 4)), np.zeros((2, 4))])
    ue = np.stack([ue[:, :4], ue[:, 4:8], ue[:, 8:]], axis=2).reshape(2, 12)
    rec = ss.recover(E, ue)
    np.testing.assert_allclose(rec["stress"][:, 0], [0.12, 3.0 * 1.2e-3], rtol=1e-10)


def test_element_set_interface_defaults():
    es = elements.ElementSet()
    es.conn = np.array([[0, 2]])
    assert len(es) == 1 and es.kind == "?" and es.element == "?" and es.adapted is False and es.linear is True
    assert es.rotational is False and es.stiffens_rotations is False and es.sparse_terms is False
    np.testing.assert_array_equal(es.edof(_dofs(3), 3), [np.r_[0:6, 12:18]])
    for f in (es.unit_terms, lambda: es.coefficients(None), lambda: es.recover(None, None)):
        with pytest.raises(NotImplementedError):
            f()
    assert es.keep_only([0]) is None


# ------------------------------------------------------------------------------------------ benchmark models
def test_rectangle_mesh_and_lumped_pressure_by_hand():
    """2 × 1 mesh of a 2 × 1 rectangle: node (i, j) = i·2 + j, cells split from (i, j) to (i+1, j+1)."""
    nodes, conn = benchmark_models.rectangle_mesh(2.0, 1.0, 2, 1)
    np.testing.assert_allclose(nodes, [[0, 0, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0], [2, 0, 0], [2, 1, 0]])
    np.testing.assert_array_equal(conn, [[0, 2, 3], [2, 4, 5], [0, 3, 1], [2, 5, 3]])
    _, c22 = benchmark_models.rectangle_mesh(1.0, 1.0, 2, 2)      # cells in the order (0,0) (0,1) (1,0) (1,1)
    np.testing.assert_array_equal(c22[:4], [[0, 3, 4], [1, 4, 5], [3, 6, 7], [4, 7, 8]])
    np.testing.assert_array_equal(c22[4:], [[0, 4, 1], [1, 5, 2], [3, 7, 4], [4, 8, 5]])
    # q = 3 N/mm² on triangles of area ½: q·A/3 = ½ N to each corner per triangle, along the +z normal
    F = benchmark_models.lumped_pressure(nodes, conn, 3.0)
    np.testing.assert_allclose(F, [[0, 0, 0.5 * k] for k in (2, 1, 3, 3, 1, 2)], atol=1e-15)
    F = benchmark_models.lumped_pressure(nodes, conn, 3.0, direction=[0, -1, 0])
    np.testing.assert_allclose(F, [[0, -0.5 * k, 0] for k in (2, 1, 3, 3, 1, 2)], atol=1e-15)
    n2, c2 = benchmark_models.cylinder_mesh(2.0, 5.0, np.pi / 6, 1, 1)
    np.testing.assert_allclose(n2, [[0, 0, 2], [0, 1, np.sqrt(3)], [5, 0, 2], [5, 1, np.sqrt(3)]], atol=1e-15)
    from femurbook.fe.geometry import triangle_normals
    assert np.all(triangle_normals(n2, c2)[:, 2] > 0)


def test_square_plate_supports_and_loads():
    """n = 4, a = 2: centre node (2, 2) = 12; the reactions carry the whole load q·a² (or P); "hard" fixes the
    rotation about each edge's normal, "clamped" every DOF of the edges."""
    with pytest.raises(FemurbookError, match=r"^the plate mesh needs an even number of cells per side, got 3$"):
        benchmark_models.square_plate(3)
    with pytest.raises(FemurbookError, match=r'^support must be "simple", "hard" or "clamped", got \'free\'$'):
        benchmark_models.square_plate(2, support="free")
    w = {}
    for support in ("simple", "hard", "clamped"):
        for load in ("uniform", "point"):
            s, c = benchmark_models.square_plate(4, support, load)
            assert c == 12
            r = s.solve()
            np.testing.assert_allclose(r.reactions[:, 2].sum(), 4e-4, rtol=1e-9)
            np.testing.assert_allclose(r.reactions[:, :2].sum(axis=0), 0.0, atol=1e-15)   # a transverse load only
            x, y = s.nodes[:, 0], s.nodes[:, 1]
            xe, ye = np.isclose(x, 0) | np.isclose(x, 2), np.isclose(y, 0) | np.isclose(y, 2)
            np.testing.assert_array_equal(r.displacement[xe | ye], 0.0)
            mid_x = xe & ~ye                                   # edge nodes along x = const, not corners
            if support == "simple":
                assert np.all(np.abs(r.rotation[mid_x, 0]) > 0) and np.all(np.abs(r.rotation[mid_x, 1]) > 0)
            if support == "hard":
                np.testing.assert_array_equal(r.rotation[xe, 0], 0.0)
                np.testing.assert_array_equal(r.rotation[ye, 1], 0.0)
                assert np.all(np.abs(r.rotation[mid_x, 1]) > 0)
            if support == "clamped":
                np.testing.assert_array_equal(r.rotation[xe | ye], 0.0)
            w[support, load] = -r.displacement[c, 2]
    # D = E t³/12(1 − ν²) = 1.6e-6 N·mm: Navier's centre deflections α q a⁴/D = 4.06 (α = 0.00406) and
    # α P a²/D = 11.6 (α = 0.0116); clamped 1.26 and 5.6. The 4 × 4 mesh is within 12 % of each
    for (sup, load), ref in {("simple", "uniform"): 4.06, ("simple", "point"): 11.6, ("clamped", "uniform"): 1.26,
                             ("clamped", "point"): 5.6}.items():
        assert w[sup, load] == pytest.approx(ref, rel=0.12)


def test_straight_cantilever_against_beam_theory():
    """ν = 0, L = 6, b = 0.2, t = 0.1, E = 1e7, unit loads. Extension PL/EA = 3e-5 (the CST's uniform stress is
    exact); in-plane PL³/3EI with I = t b³/12: 0.108; out-of-plane with I = b t³/12: 0.432; twist TL/GJ with the
    Kirchhoff strip's J = b t³/3 and G = E/2: 0.018."""
    for membrane in ("cst", "opt"):
        _, r, v = benchmark_models.straight_cantilever("extension", membrane=membrane, nu=0.0)
        assert v == pytest.approx(3e-5, rel=1e-9 if membrane == "cst" else 1e-3)
    _, r, v = benchmark_models.straight_cantilever("in-plane", nu=0.0)
    assert v == pytest.approx(0.108, rel=0.01)
    _, r, v = benchmark_models.straight_cantilever("out-of-plane", nu=0.0)
    assert v == pytest.approx(0.432, rel=0.005)
    np.testing.assert_allclose(r.reactions[:, 2].sum(), -1.0, rtol=1e-9)       # the unit load, split over the tip
    _, r, v = benchmark_models.straight_cantilever("twist", nu=0.0)
    assert v == pytest.approx(0.018, rel=0.02)
    np.testing.assert_allclose(r.reactions[:, 2].sum(), 0.0, atol=1e-9)         # a couple: no net force
    with pytest.raises(FemurbookError, match=r"^unknown cantilever load 'bend'$"):
        benchmark_models.straight_cantilever("bend")


def test_scordelis_lo_roof_8x8():
    """The converged quarter-roof value 0.3024 (MacNeal & Harder 1985); an 8 × 8 OPT/DKT mesh is within 2 %, and
    the self-weight q·(curved area) = 90·25·(2π/9)·25 is carried by the diaphragm."""
    _, r, v = benchmark_models.scordelis_lo(8)
    assert v == pytest.approx(0.3024, rel=0.02)
    area = 25.0 * np.radians(40.0) * 25.0
    np.testing.assert_allclose(r.reactions[:, 2].sum(), 90.0 * area, rtol=0.01)


def test_a_facet_is_refused_by_its_shape_not_its_size():
    """A triangle is refused when |(x1 − x0) × (x2 − x0)| ≤ 1e-12·max(|x1 − x0|, |x2 − x0|)²: the sine of its
    angles, whatever its size, and each triangle of a batch by its own sides."""
    def ok(*tris):
        shells.local_frame(np.array(tris, dtype=float))

    def refused(*tris):
        with pytest.raises(GeometryError, match="degenerate triangle"):
            shells.local_frame(np.array(tris, dtype=float))

    ok([[0, 0, 0], [1e-7, 0, 0], [0, 1e-7, 0]])                     # tiny but well shaped
    ok([[0, 0, 0], [1e3, 0, 0], [0, 1e-7, 0]])                      # |n| = 1e-4 > 1e-12·1e6
    refused([[0, 0, 0], [1e3, 0, 0], [0, 1e-11, 0]])                # |n| = 1e-8 < 1e-6
    # the sides from node 1: (1, 0) and (2, h): the threshold is 1e-12·2² = 4e-12 against |n| = h
    refused([[0, 0, 0], [1, 0, 0], [2, 2e-12, 0]])
    ok([[0, 0, 0], [1, 0, 0], [2, 8e-12, 0]])
    ok([[0, 0, 0], [1e3, 0, 0], [0, 1e3, 0]], [[0, 0, 0], [5e-4, 0, 0], [0, 5e-4, 0]])


def test_surface_strains_defaults_one_facet_and_a_bad_thickness():
    """One (3, 3) facet in z = 0 with the defaults (OPT, DKT): u_x = 1e-3·x gives 1e-3 on both faces; a
    non-finite thickness is named."""
    xyz = np.array([[0.0, 0, 0], [2.0, 0, 0], [0.0, 1, 0]])
    ue = np.zeros(18)
    ue[0::6] = 1e-3 * xyz[:, 0]
    out = shells.surface_strains(xyz, 0.5, ue)
    np.testing.assert_allclose(out["top"], [[1e-3, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(out["max_abs_principal"], [1e-3], rtol=1e-12)
    assert "transverse_shear" not in out
    with pytest.raises(FemurbookError, match=r"^thickness must be finite$"):
        shells.surface_strains(xyz, np.nan, ue)


def test_beam_surface_strains_of_two_beams_each_by_its_own_ends():
    """Two beams along x, L = 1, r = 1: θz = ∓½ (κ = 1) and θz = ∓1 (κ = 2). The tie is |ε| ≤ 1e-9·r|κ|:
    ε = −1.5e-9 is a tie on the second beam (2e-9) and not on the first (1e-9)."""
    u = np.zeros((2, 12))
    u[0, 5], u[0, 11], u[1, 5], u[1, 11] = -0.5, 0.5, -1.0, 1.0
    u[:, 6] = -1.5e-9
    out = beams.surface_strains(np.ones(2), np.tile(np.eye(3), (2, 1, 1)), np.ones(2), u)
    np.testing.assert_allclose(out["bending"], [[1.0, 1.0], [2.0, 2.0]], rtol=1e-15)
    np.testing.assert_allclose(out["surface"], [-(1.0 + 1.5e-9), 2.0 + 1.5e-9], rtol=1e-15)
