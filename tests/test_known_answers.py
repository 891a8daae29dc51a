"""Known answers worked out by hand: the refinement's promise and a run's history row.

Every expected value here comes from a closed form or exact rational arithmetic
(``fractions.Fraction``) written out in the test, never from the code under test.
"""
import math
from fractions import Fraction

import numpy as np
import pytest

from femurbook import Structure
from femurbook.method.mechanostat import PAPER, convergence
from femurbook.method.observers import Timer
from femurbook.method.record import HISTORY_COLUMNS, TIMING_COLUMNS, _record, response

EPS = Fraction(2) ** -52  # the unit round-off of double precision, ε


# ------------------------------------------------------------------ the refinement's promise
def chain(k, tip_load):
    """Bars along x, 1 mm apart, E = 1 MPa, area k_i mm² (so bar i has stiffness k_i N/mm);
    node 0 fixed, the others free in x only, ``tip_load`` N on the last node."""
    n = len(k)
    s = Structure(np.column_stack([np.arange(n + 1.0), np.zeros(n + 1), np.zeros(n + 1)]))
    s.add_bars(np.column_stack([np.arange(n), np.arange(1, n + 1)]), np.asarray(k, float), E=1.0)
    s.fix([0], "all")
    s.fix(np.arange(1, n + 1), "y z")
    s.add_load([n], [tip_load, 0.0, 0.0])
    return s


def chain_stiffness(k):
    """The chain's stiffness matrix by hand, exact: node j couples to j - 1 and j + 1."""
    n = len(k)
    K = [[Fraction(0)] * n for _ in range(n)]
    for i, ki in enumerate(k):  # bar i joins node i (fixed if i = 0) and node i + 1
        ki = Fraction(ki)
        K[i][i] += ki
        if i:
            K[i - 1][i - 1] += ki
            K[i - 1][i] -= ki
            K[i][i - 1] -= ki
    return K


def exact_promise(K, u, f):
    """What refinement promises for ‖f − K u‖/‖f‖, evaluated exactly from its definition:
    max(1e-13, γ_m ‖|K||u| + |f|‖ / ‖f‖) with γ_m = mε/(1 − mε), m = the longest row's
    non-zeros plus one (the row's inner product and the subtraction of f; Higham §3.5).
    Also returns the exact relative residual of the double-precision u."""
    n = len(K)
    u = [Fraction(float(x)) for x in u]
    f = [Fraction(float(x)) for x in f]
    m = max(sum(1 for v in row if v != 0) for row in K) + 1
    gamma = m * EPS / (1 - m * EPS)
    r2 = sum((f[i] - sum(K[i][j] * u[j] for j in range(n))) ** 2 for i in range(n))
    a2 = sum((sum(abs(K[i][j]) * abs(u[j]) for j in range(n)) + abs(f[i])) ** 2 for i in range(n))
    f_norm = math.sqrt(sum(x * x for x in f))
    floor = float(gamma) * math.sqrt(a2) / f_norm
    return max(1e-13, floor), math.sqrt(r2) / f_norm, floor


def test_assembled_chain_is_the_hand_matrix():
    k = [1, 10**6, 10**6, 10**6]
    K = chain(k, 1.0).stiffness().toarray()
    assert np.array_equal(K, np.array(chain_stiffness(k), float))


def test_residual_bound_is_the_round_off_floor_on_an_ill_conditioned_chain():
    """A soft root bar (1 N/mm) under stiff ones (10⁶ N/mm): ‖|K||u|‖ ≈ 4·10⁶ ‖f‖, so the
    floor γ₄·‖|K||u| + |f|‖/‖f‖ (≈ 10⁻⁹) is far above 10⁻¹³ and is the promise."""
    k = [1, 10**6, 10**6, 10**6]
    s = chain(k, 1.0)
    r = s.solve()
    u = r.displacement[1:, 0]
    # closed form: the tip force passes every bar, u_j = Σ_{i<j} F/k_i
    assert np.allclose(u, np.cumsum(1.0 / np.array(k, float)), rtol=1e-9, atol=0)
    bound, exact_residual, floor = exact_promise(chain_stiffness(k), u, [0, 0, 0, 1.0])
    assert floor > 1e-11  # the floor, not the tolerance, decides here
    assert r.residual_bound == pytest.approx(bound, rel=1e-12)
    assert exact_residual <= r.residual_bound
    # the residual the solve reports is ‖f − K u‖ evaluated in double precision: within the floor
    assert abs(r.residual - exact_residual) <= floor


def test_residual_bound_is_the_tolerance_on_a_well_conditioned_chain():
    """Equal bars: u_j = j·F/k exactly, the floor (≈ 10⁻¹⁵) is under 10⁻¹³, the promise is 10⁻¹³."""
    k = [4, 4, 4, 4, 4]
    r = chain(k, 2.0).solve()
    u = r.displacement[1:, 0]
    assert np.allclose(u, 0.5 * np.arange(1, 6), rtol=1e-14, atol=0)
    bound, exact_residual, floor = exact_promise(chain_stiffness(k), u, [0, 0, 0, 0, 2.0])
    assert floor < 1e-13 and bound == 1e-13
    assert r.residual_bound == bound
    assert exact_residual <= r.residual_bound
    assert abs(r.residual - exact_residual) <= max(floor, 1e-16)


# ------------------------------------------------------------------ one history row by hand
def fake_result(bar_strain, shell_strain, displacement, rotation, beam_strain=()):
    """A Result with these strains as its kinds' stimuli (no solve behind it)."""
    from femurbook.fe.result import Result

    r = Result(displacement=np.asarray(displacement, float), rotation=np.asarray(rotation, float),
               reactions=np.zeros((len(displacement), 6)), residual=2e-15, residual_bound=1e-13,
               timings={"assembly": 0.5})
    r.bar_strain, r.shell_strain = np.asarray(bar_strain, float), np.asarray(shell_strain, float)
    r.beam_strain = np.asarray(beam_strain, float)
    return r


def history_row(i, r, radius, thickness, prev_radius, prev_thickness, lengths, areas, loads, params, kind="bars"):
    """The row the loop records for a single-case state: the record, its convergence test, the response."""
    test = None if prev_radius is None else convergence(prev_radius, radius, prev_thickness, thickness, params)
    row = _record(i, r, radius, thickness, test, lengths, areas, params, kind)
    row.update(response([loads], [r]))
    return row


def test_history_row_by_hand():
    """21 effective bars with |ε| = 100, 200, … 2100 µε (shuffled, signs mixed) and two removed
    bars with huge strains; 5 shells. np.percentile's linear rule on 21 sorted values puts
    p05 at index 0.05·20 = 1, p50 at index 10, p95 at index 19: 200, 1100, 2000 µε."""
    rng = np.random.default_rng(4)
    strains = np.arange(1, 22) * 100e-6 * np.where(np.arange(21) % 3 == 0, -1.0, 1.0)
    order = rng.permutation(21)
    bar_strain = np.concatenate([strains[order], [9.0, -9.0]])  # the two removed bars carry 9 (ignored)
    radius = np.concatenate([np.where(np.arange(21) % 2 == 0, 0.1, 2.0), [0.001, 0.001]])
    lengths = np.arange(1.0, 24.0)  # mm
    thickness = np.array([0.1, 0.5, 1.0, 2.0, 10.0])
    areas = np.array([2.0, 4.0, 1.0, 3.0, 0.5])  # mm²
    shell_strain = np.array([-300e-6, 100e-6, 500e-6, -200e-6, 400e-6])
    displacement = np.zeros((4, 3))
    displacement[1] = [3.0, 4.0, 0.0]    # |u| = 5 mm
    displacement[2] = [0.0, 0.0, -6.0]   # |u| = 6 mm: the largest
    displacement[3] = [-1.0, 2.0, 2.0]   # |u| = 3 mm
    rotation = np.zeros((4, 3))
    rotation[3] = [0.0, 0.5, 0.0]
    loads = np.zeros((4, 6))
    loads[1, :3] = [10.0, 0.0, 0.0]      # F·u = 30 N·mm
    loads[2, :3] = [0.0, 1.0, 2.0]       # F·u = -12 N·mm
    loads[3, 3:] = [0.0, 4.0, 0.0]       # M·θ = 2 N·mm
    r = fake_result(bar_strain, shell_strain, displacement, rotation)
    prev_radius = radius.copy()
    prev_radius[0] = 2.0  # one bar of 23 changed section, none of the shells
    row = history_row(3, r, radius, thickness, prev_radius, thickness.copy(), lengths, areas, loads, PAPER)

    assert row["iteration"] == 3
    assert row["effective_bars"] == 21
    assert row["effective_fraction"] == pytest.approx(21 / 23, rel=1e-15)
    # Σ π r² L over the 21 effective bars: r = 0.1 at even index i (L = i + 1), 2.0 at odd
    i = np.arange(21)
    v_trab = sum(math.pi * (0.1 if j % 2 == 0 else 2.0) ** 2 * (j + 1) for j in i)
    assert row["trabecular_volume_mm3"] == pytest.approx(v_trab, rel=1e-13)
    assert row["cortical_volume_mm3"] == pytest.approx(0.2 + 2.0 + 1.0 + 6.0 + 5.0, rel=1e-15)
    assert row["bars_unchanged"] == pytest.approx(22 / 23, rel=1e-15)
    assert row["shells_unchanged"] == 1.0
    assert row["effective_change"] == 0.0
    assert row["converged"] is False  # 22/23 = 95.7 % < 99 % unchanged
    assert row["bar_strain_p05"] == pytest.approx(200e-6, rel=1e-12)
    assert row["bar_strain_p50"] == pytest.approx(1100e-6, rel=1e-12)
    assert row["bar_strain_p95"] == pytest.approx(2000e-6, rel=1e-12)
    assert row["bar_strain_max"] == pytest.approx(2100e-6, rel=1e-12)
    # shells |ε| sorted 100 200 300 400 500 µε: index 0.05·4 = 0.2 → 120, index 2 → 300, index 3.8 → 480
    assert row["shell_strain_p05"] == pytest.approx(120e-6, rel=1e-12)
    assert row["shell_strain_p50"] == pytest.approx(300e-6, rel=1e-12)
    assert row["shell_strain_p95"] == pytest.approx(480e-6, rel=1e-12)
    assert row["shell_strain_max"] == pytest.approx(500e-6, rel=1e-12)
    # lazy zone 1000-1500 µε, bounds included: 1000, 1100, … 1500 = 6 of the 21 effective bars
    assert row["bars_in_lazy_zone"] == pytest.approx(6 / 21, rel=1e-15)
    assert row["compliance_Nmm"] == pytest.approx(30.0 - 12.0 + 2.0, rel=1e-15)
    assert row["max_displacement_mm"] == 6.0
    assert row["residual"] == 2e-15 and row["residual_bound"] == 1e-13
    assert set(row) <= set(HISTORY_COLUMNS) - set(TIMING_COLUMNS)  # the timings are the Timer's
    timed = Timer().solve(lambda structure: (r, {}))(None)[1]
    assert timed["assembly_time_s"] == 0.5
    assert np.isnan(timed["factor_time_s"])  # a timing the solve did not report
    assert set(timed) == set(TIMING_COLUMNS) - {"update_time_s", "checkpoint_time_s"}


def test_first_history_row_has_no_change_columns():
    """State 0 has nothing to compare with: the change columns are NaN, not converged."""
    r = fake_result([1e-3, -2e-3], [5e-4], np.ones((2, 3)), np.zeros((2, 3)))
    row = history_row(0, r, np.array([0.1, 0.1]), np.array([1.0]), None, None, np.ones(2), np.ones(1),
                  np.zeros((2, 6)), PAPER)
    assert np.isnan(row["bars_unchanged"]) and np.isnan(row["shells_unchanged"])
    assert np.isnan(row["effective_change"]) and row["converged"] is False
    assert row["max_displacement_mm"] == pytest.approx(math.sqrt(3), rel=1e-15)
    assert row["bars_in_lazy_zone"] == 0.5  # 1000 µε is the zone's low bound, included


# ------------------------------------------------------------------ femur_summary on a hand-made structure
# Femur frame, mm: head centre at the origin, head radius 10, z along the shaft (proximal),
# proximal end z = 10, distal end z = -90 (length 100), shaft axis through (-30, 0, ·).
HEAD_R = 10.0
LANDMARKS = {"head_centre": np.zeros(3), "head_radius": HEAD_R, "shaft_direction": np.array([0.0, 0.0, 1.0]),
             "proximal_end": 10.0, "distal_end": -90.0, "shaft_point": np.array([-30.0, 0.0, -40.0])}
JOINT_FORCE = np.array([0.0, 0.0, -1.0])
S2 = 1.0 / math.sqrt(2.0)
#: the bars: (end a, end b, strain); sections (state 0, last state); -1 = removed
BARS = [
    ((0, -20, 0), (0, 20, 0), +1e-3, 10, 255),         # B0 head, through the centre, across the force: tension
    ((0, 4, -20), (0, 4, 20), -1e-3, 10, 100),         # B1 head, 4 mm off the centre, along the force
    ((-20 * S2, -20 * S2, 0), (20 * S2, 20 * S2, 0), -5e-3, 10, -1),  # B2 head, removed at the end
    ((12, 0, 0), (12, 0, -8), -2e-3, 10, 50),          # B3 proximal, along the shaft: compression
    ((12, 0, -8), (18, 0, -8), +5e-4, 10, 20),         # B4 proximal, across the shaft: tension
    ((-15, 5, -12), (-15, 11, -12), -1e-4, 10, 30),    # B5 just below the proximal fifth (z = -12 < -10)
    ((-30, 0, -60), (-30, 0, 10), -1e-3, 40, 60),      # B6 on the shaft axis, through the canal
    ((-25, 0, -60), (-25, 0, 10), -1e-3, 10, 70),      # B7 5 mm off the axis: outside the canal
]


def flat_triangle(c, s):
    """A triangle in the plane x = c_x with centroid c and area 9 s²/2."""
    c = np.asarray(c, float)
    return [c + [0, 2 * s, -s], c + [0, -s, 2 * s], c + [0, -s, -s]], 4.5 * s * s


def shaft_triangle(x0, x1, y1, za, zb):
    """A triangle on the shaft's outer cylinder (radius 10 about x = -30, y = 0): vertices
    (x0, 0, za), (x1, y1, za), (x0, 0, zb); its two edges are perpendicular."""
    v = [np.array([x0, 0.0, za]), np.array([x1, y1, za]), np.array([x0, 0.0, zb])]
    return v, 0.5 * math.hypot(x1 - x0, y1) * abs(zb - za)


#: the shells: (vertices and area, thickness section at the end, where it lies)
SHELLS = [
    (flat_triangle((0, 0, 5), 0.2), 40, "head"),          # S0 5 mm from the centre
    (flat_triangle((10.5, 0, 0), 0.3), 80, "head"),       # S1 1.05 head radii
    (flat_triangle((12, 0, 0), 0.25), 120, "neck"),       # S2 1.2 head radii, proximal 10 %
    (flat_triangle((18, 0, 0), 0.25), 160, "none"),       # S3 1.8 head radii: beyond the neck
    (flat_triangle((12, 0, -10), 0.25), 200, "none"),     # S4 1.56 head radii but 20 % down the femur
    (shaft_triangle(-20, -30, 10, -52, -40), 30, "diaphysis"),    # S5 centroid z = -48 (48 % down)
    (shaft_triangle(-40, -30, -10, -40, -30), 90, "diaphysis"),   # S6 centroid z = -36.7 (46.7 % down)
    (shaft_triangle(-20, -30, 10, -70, -55), 250, "none"),         # S7 centroid z = -65: 75 % down
    (shaft_triangle(-20, -30, 10, -25, -10), 5, "none"),           # S8 centroid z = -20: 30 % down
]


def radius_of(k):
    """Bar section k: 256 radii equally spaced over 0.1-2.0 mm (the paper's); -1 is 0.001 mm."""
    return 0.001 if k < 0 else 0.1 + 1.9 * k / 255


def thickness_of(k):
    """Shell section k: 256 thicknesses equally spaced over 0.1-10 mm."""
    return 0.1 + 9.9 * k / 255


def hand_structure():
    from femurbook.method.record import AdaptationResult

    nodes, bars = [], []
    for a, b, *_ in BARS:
        for p in (a, b):
            if not any(np.array_equal(p, q) for q in nodes):
                nodes.append(np.array(p, float))
        bars.append([next(i for i, q in enumerate(nodes) if np.array_equal(q, np.array(p, float))) for p in (a, b)])
    shells = []
    for (verts, _), *_ in SHELLS:
        shells.append(list(range(len(nodes), len(nodes) + 3)))
        nodes.extend(verts)
    bar_sections = np.array([[b[3] for b in BARS], [b[4] for b in BARS]], np.int16)
    shell_sections = np.array([[0] * len(SHELLS), [s[1] for s in SHELLS]], np.int16)
    result = AdaptationResult(
        params=PAPER, history={"trabecular_volume_mm3": np.array([5.0, 77.0, 123.5]),
                               "cortical_volume_mm3": np.array([6.0, 99.0, 456.25])},
        bar_sections=bar_sections, shell_sections=shell_sections,
        bar_strain=np.array([b[2] for b in BARS]), shell_strain=np.zeros(len(SHELLS)), converged=True)
    return np.array(nodes), np.array(bars), np.array(shells), result


def test_hand_structure_is_what_it_says():
    nodes, bars, shells, _ = hand_structure()
    assert len(nodes) == 15 + 27 and len(bars) == 8 and len(shells) == 9
    for (verts, area), *_ in SHELLS:  # the areas above against the cross product
        assert 0.5 * np.linalg.norm(np.cross(verts[1] - verts[0], verts[2] - verts[0])) == pytest.approx(area)


def test_femur_summary_by_hand():
    from femurbook.results.summary import femur_summary

    nodes, bars, shells, result = hand_structure()
    s = femur_summary(nodes, bars, shells, LANDMARKS, result, load_direction=JOINT_FORCE)
    approx = lambda v: pytest.approx(v, rel=1e-8)  # the summary keeps 9 significant digits
    A = [math.pi * radius_of(b[4]) ** 2 for b in BARS]
    A0 = [math.pi * radius_of(b[3]) ** 2 for b in BARS]

    assert s["iterations"] == 1 and s["converged"] is True
    assert s["effective_bars"] == 7 and s["total_bars"] == 8 and s["total_shells"] == 9 and s["nodes"] == 42
    assert s["effective_fraction"] == approx(7 / 8)
    assert s["trabecular_volume_mm3"] == 123.5 and s["cortical_volume_mm3"] == 456.25

    # 15 bar nodes, B3 and B4 share one: degrees 1 ×14 and 2 ×1; B2's two nodes lose their bar
    assert s["connectivity_base"] == {"mean": approx(16 / 15), "sd": approx(math.sqrt(14) / 15)}
    assert s["connectivity_converged"] == {"mean": approx(14 / 13), "sd": approx(math.sqrt(12) / 13), "nodes": 13}
    assert s["connectivity_converged_all_nodes"] == {"mean": approx(14 / 15), "sd": approx(math.sqrt(44) / 15),
                                                     "nodes": 15}

    # head spheres: B0 passes the centre (2R inside), B1 passes 4 mm off it (2√(R² − 16)); at 15 mm
    # B3 lies wholly inside (8 mm: 12² + 8² < 15²) and B4 from x = 12 to √(15² − 8²); B2 is removed
    for R in (5, 10, 15):
        inside = A[0] * 2 * R + A[1] * 2 * math.sqrt(R * R - 16)
        if R == 15:
            inside += A[3] * 8 + A[4] * (math.sqrt(225 - 64) - 12)
        assert s["bvtv"][str(R)] == approx(inside / (4 / 3 * math.pi * R**3)), R

    t = [thickness_of(sh[1]) for sh in SHELLS]
    a = [sh[0][1] for sh in SHELLS]
    c = s["cortex"]
    assert c["head_mm"] == approx((t[0] * a[0] + t[1] * a[1]) / (a[0] + a[1]))
    assert c["neck_mm"] == approx(t[2])
    assert c["diaphysis_mm"] == approx((t[5] * a[5] + t[6] * a[6]) / (a[5] + a[6]))
    assert c["diaphysis_over_head"] == approx(c["diaphysis_mm"] / c["head_mm"])
    # the profile: 22 bins of 100/22 mm from z = -90; bin of a centroid at z: floor((z + 90)·22/100)
    width = 100 / 22
    assert c["profile_z_mm"] == [approx(-90 + (k + 0.5) * width) for k in range(22)]
    by_bin = {20: [0], 19: [1, 2, 3], 17: [4], 9: [5], 11: [6], 5: [7], 15: [8]}  # z = 5, 0, -10, -48, -36.7, -65, -20
    expected = [None] * 22
    for k, members in by_bin.items():
        expected[k] = approx(sum(t[i] * a[i] for i in members) / sum(a[i] for i in members))
    assert c["profile_thickness_mm"] == expected

    # the canal: z from 10 - 65 = -55 to 10 - 40 = -30; the shaft's shell nodes there lie at radius 10,
    # so the canal radius is 4 mm: B6 runs 25 mm inside it, B7 (5 mm off the axis) none
    m = s["medullary_canal"]
    assert m["shaft_outer_radius_mm"] == approx(10.0) and m["radius_mm"] == approx(4.0)
    assert m["z_range_mm"] == [approx(-55.0), approx(-30.0)]
    assert m["bvtv"] == approx(A[6] * 25 / (math.pi * 16 * 25))
    assert m["bvtv_base"] == approx(A0[6] * 25 / (math.pi * 16 * 25))
    assert m["head_bvtv_10"] == s["bvtv"]["10"]

    assert s["wards_triangle"] is None  # no bar node within 3 mm of the coronal grid: no probe

    # groups in the head against the joint force (z): B0 across (90°) in tension, B1 along (0°) compressed
    gh = s["groups"]["head_vs_joint_force"]
    assert gh["tension"] == {"volume_mm3": approx(A[0] * 40), "bars": 1, "mean_angle_deg": approx(90.0)}
    assert gh["compression"] == {"volume_mm3": approx(A[1] * 40), "bars": 1, "mean_angle_deg": 0.0}
    assert gh["compression_fraction"] == approx(A[1] / (A[0] + A[1]))
    # proximal fifth (midpoints above z = -10) outside the head, against the shaft axis: B3 along, B4 across
    gp = s["groups"]["proximal_vs_shaft_axis"]
    assert gp["tension"] == {"volume_mm3": approx(A[4] * 6), "bars": 1, "mean_angle_deg": approx(90.0)}
    assert gp["compression"] == {"volume_mm3": approx(A[3] * 8), "bars": 1, "mean_angle_deg": 0.0}
    assert gp["compression_fraction"] == approx(A[3] * 8 / (A[3] * 8 + A[4] * 6))

    nm = s["null_models"]
    assert nm["wards_triangle"] is None and nm["neck_compression_along_shaft"] is None
    assert nm["principal_tensile"] is None
    # the head's three bars lie at 90°, 0° and 90° to the force; B2's (volume 0, compression) pair
    # adds no volume wherever it is dealt, so every shuffled compressive angle is 0° or 90°
    pc = nm["principal_compressive"]
    assert pc["observed"] == 0.0 and pc["bars"] == 1
    assert set(pc["null"]) <= {0.0, 90.0}
    assert len(pc["null"]) == 20  # the default shuffles
    assert pc["threshold"] == min(pc["null"]) - 10.0 and pc["passes"] == (0.0 < pc["threshold"])
    ht = nm["head_tension_across"]
    assert ht["observed"] == approx(90.0) and ht["bars"] == 1
    assert ht["threshold"] == approx(max(ht["null"]) + 10.0) and ht["passes"] is False  # 90° cannot beat 90° + 10°


def test_history_row_follows_its_own_parameters():
    """Sizes 0.2-2 mm (near-zero 0.01 mm) and 50 % unchanged for convergence: a 0.15 mm bar is
    removed under these limits (below 0.2 − half a step), not under the paper's (0.1 mm minimum)."""
    from femurbook.method.mechanostat import AdaptationParameters
    from femurbook.method.sections import SizeLimits

    params = AdaptationParameters(bar_radius=SizeLimits(0.2, 2.0, 256, near_zero=0.01), unchanged_fraction=0.5,
                                  initial_bar_radius=0.2)
    radius = np.array([0.15, 0.2, 2.0, 2.0])
    r = fake_result([1e-2, 1100e-6, -1200e-6, 3000e-6], [1e-3, 2e-3], np.zeros((2, 3)), np.zeros((2, 3)))
    thickness = np.array([1.0, 2.0])
    prev_thickness = np.array([1.0, 4.0])  # one of the two shells changed section
    row = history_row(1, r, radius, thickness, radius.copy(), prev_thickness, np.ones(4), np.ones(2), np.zeros((2, 6)),
                  params)
    assert row["effective_bars"] == 3 and row["effective_fraction"] == 0.75
    assert row["trabecular_volume_mm3"] == pytest.approx(math.pi * (0.04 + 4.0 + 4.0), rel=1e-13)
    assert row["shells_unchanged"] == 0.5 and row["bars_unchanged"] == 1.0
    assert row["converged"] is True  # 50 % of the shells kept theirs: enough under these parameters
    assert row["bar_strain_max"] == pytest.approx(3000e-6, rel=1e-12)  # the removed bar's 1 % is left out
    assert row["bars_in_lazy_zone"] == pytest.approx(2 / 3, rel=1e-15)
    assert row["cortical_volume_mm3"] == 3.0


def test_history_row_without_bars_or_without_shells():
    none = fake_result(np.zeros(0), [5e-4], np.ones((2, 3)), np.zeros((2, 3)))
    row = history_row(0, none, np.zeros(0), np.array([1.0]), None, None, np.zeros(0), np.ones(1), np.zeros((2, 6)),
                  PAPER)
    assert row["effective_bars"] == 0 and np.isnan(row["effective_fraction"])
    assert all(np.isnan(row[f"bar_strain_{q}"]) for q in ("p05", "p50", "p95", "max"))
    assert np.isnan(row["bars_in_lazy_zone"]) and row["trabecular_volume_mm3"] == 0.0
    assert row["shell_strain_max"] == pytest.approx(5e-4, rel=1e-15)
    bare = fake_result([1e-3], np.zeros(0), np.ones((2, 3)), np.zeros((2, 3)))
    row = history_row(0, bare, np.array([0.1]), np.zeros(0), None, None, np.ones(1), np.zeros(0), np.zeros((2, 6)),
                  PAPER)
    assert all(np.isnan(row[f"shell_strain_{q}"]) for q in ("p05", "p50", "p95", "max"))
    assert row["bar_strain_max"] == pytest.approx(1e-3, rel=1e-15) and row["cortical_volume_mm3"] == 0.0


def test_history_row_of_beams_reads_the_beam_stimulus():
    r = fake_result(np.zeros(0), np.zeros(0), np.ones((2, 3)), np.zeros((2, 3)), beam_strain=[-2e-3, 1e-3])
    row = history_row(0, r, np.array([0.1, 0.1]), np.zeros(0), None, None, np.ones(2), np.zeros(0), np.zeros((2, 6)),
                  PAPER, kind="beams")
    assert row["bar_strain_max"] == 2e-3 and row["bar_strain_p50"] == pytest.approx(1.5e-3, rel=1e-12)
    assert row["bars_in_lazy_zone"] == 0.5


def test_femur_summary_moves_with_the_femur_and_fills_in_default_landmarks():
    """The same hand-made structure moved by (5, -7, 3) mm with its landmarks: every number is
    unchanged (but the profile's and the canal's z, which move by 3 mm). And left to their
    defaults, the head centre (origin) and shaft direction (z) give the same summary as given."""
    from femurbook.femur import TABLE1
    from femurbook.results.summary import femur_summary

    nodes, bars, shells, result = hand_structure()
    ref = femur_summary(nodes, bars, shells, LANDMARKS, result, load_direction=JOINT_FORCE)
    shift = np.array([5.0, -7.0, 3.0])
    moved = dict(LANDMARKS, head_centre=shift, proximal_end=13.0, distal_end=-87.0,
                 shaft_point=LANDMARKS["shaft_point"] + shift)
    s = femur_summary(nodes + shift, bars, shells, moved, result, load_direction=JOINT_FORCE)
    for key in ("effective_bars", "connectivity_converged", "bvtv", "groups", "null_models"):
        assert s[key] == ref[key], key
    for key in ("head_mm", "neck_mm", "diaphysis_mm"):
        assert s["cortex"][key] == pytest.approx(ref["cortex"][key], rel=1e-8), key
    assert s["cortex"]["profile_thickness_mm"] == ref["cortex"]["profile_thickness_mm"]
    assert s["cortex"]["profile_z_mm"] == [pytest.approx(z + 3.0) for z in ref["cortex"]["profile_z_mm"]]
    assert s["medullary_canal"]["bvtv"] == pytest.approx(ref["medullary_canal"]["bvtv"], rel=1e-8)
    assert s["medullary_canal"]["z_range_mm"] == [pytest.approx(-52.0), pytest.approx(-27.0)]

    defaults = {k: v for k, v in LANDMARKS.items() if k not in ("head_centre", "shaft_direction")}
    assert femur_summary(nodes, bars, shells, defaults, result, load_direction=JOINT_FORCE) == ref
    # no load direction: the paper's joint contact force (Table 1)
    paper = femur_summary(nodes, bars, shells, LANDMARKS, result)
    assert paper == femur_summary(nodes, bars, shells, LANDMARKS, result, load_direction=TABLE1["joint_contact"])
    assert paper["groups"]["head_vs_joint_force"] != ref["groups"]["head_vs_joint_force"]  # not along -z


def _close(a, b, path=""):
    """Two summaries equal, floats to 1e-7 (a rotated femur moves every coordinate's last bits)."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float) and (np.isnan(a) or np.isnan(b)):
        assert np.isnan(a) and np.isnan(b), path
    elif isinstance(a, float):
        assert a == pytest.approx(b, rel=1e-7, abs=1e-9), path
    else:
        assert a == b, path


def test_femur_summary_in_another_frame_and_with_default_landmarks():
    """Turned by 40° about (1, 1, 1), with its landmarks and load turned alike (and its bars and
    shells given as floats), the hand-made femur has the same summary. Landmarks left out take
    their stated defaults: head radius 23 mm, the ends at the highest and lowest node (z = 20
    and -70 mm here), the shaft point at the nodes' mean x and y."""
    from femurbook.results.summary import femur_summary

    nodes, bars, shells, result = hand_structure()
    ref = femur_summary(nodes, bars, shells, LANDMARKS, result, load_direction=JOINT_FORCE)
    k = np.ones(3) / np.sqrt(3.0)
    a = np.radians(40.0)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    R = np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K  # Rodrigues
    turned = dict(LANDMARKS, head_centre=R @ LANDMARKS["head_centre"], shaft_direction=R @ [0.0, 0.0, 1.0],
                  shaft_point=R @ LANDMARKS["shaft_point"])
    s = femur_summary(nodes @ R.T, bars.astype(float), shells.astype(float), turned, result,
                      load_direction=R @ JOINT_FORCE)
    _close(s, ref)

    def without(*keys, **given):
        d = {k: v for k, v in LANDMARKS.items() if k not in keys}
        return femur_summary(nodes, bars, shells, d, result, load_direction=JOINT_FORCE), \
            femur_summary(nodes, bars, shells, dict(d, **given), result, load_direction=JOINT_FORCE)

    for keys, given in ((("head_radius",), dict(head_radius=23.0)),
                        (("proximal_end", "distal_end"), dict(proximal_end=20.0, distal_end=-70.0)),
                        (("shaft_point",), dict(shaft_point=np.array([nodes[:, 0].mean(), nodes[:, 1].mean(), 0.0])))):
        left_out, stated = without(*keys, **given)
        _close(left_out, stated)
        with pytest.raises(AssertionError):  # and the default does change the answer here
            _close(left_out, ref)


def test_femur_summary_neck_centre_narrows_the_neck():
    """With a neck centre the neck is also within 0.9 head radii (9 mm) of it: S2 at (12, 0, 0)
    stays in the neck of a centre at (12, 0, 5) and leaves that of a centre at (12, 0, 10)."""
    from femurbook.results.summary import femur_summary

    nodes, bars, shells, result = hand_structure()
    near = femur_summary(nodes, bars, shells, dict(LANDMARKS, neck_centre=np.array([12.0, 0, 5.0])), result,
                         load_direction=JOINT_FORCE)
    assert near["cortex"]["neck_mm"] == pytest.approx(thickness_of(SHELLS[2][1]), rel=1e-8)
    far = femur_summary(nodes, bars, shells, dict(LANDMARKS, neck_centre=np.array([12.0, 0, 10.0])), result,
                        load_direction=JOINT_FORCE)
    assert np.isnan(far["cortex"]["neck_mm"])
