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


@pytest.mark.parametrize("xy", [RIGHT, GENERAL])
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
