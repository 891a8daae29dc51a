"""The neck and Ward's-triangle probes and the anatomy null models on hand-built bones.

Every bone here is a box of shells (the cortex) on a lattice fine enough that a probe point's
distance to the cortex nodes is its distance to the nearest face, plus interior nodes (the
trabecular ground structure) put where they make a probe point count as "in the bone" or not.
The expected probe sets are worked out below from the definitions in femurbook.results.anatomy
(grid, neck half-space, head sphere, cortex distance, node distance), by hand for each bone.
"""
from types import SimpleNamespace

import numpy as np
import pytest

from femurbook.results.anatomy import NULL_MARGINS, anatomy_null_models, neck_probes, wards_probes


def box_cortex(lo, hi, h):
    """Closed triangulated surface of the box [lo, hi] (mm), its faces on a lattice of step h (mm)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n = np.round((hi - lo) / h).astype(int)
    assert np.allclose(lo + n * h, hi), "the lattice must fit the box"
    pts, tris, base = [], [], 0
    for ax in range(3):
        u, v = [a for a in range(3) if a != ax]
        iu, iv = np.meshgrid(np.arange(n[u] + 1), np.arange(n[v] + 1), indexing="ij")
        i, j = np.meshgrid(np.arange(n[u]), np.arange(n[v]), indexing="ij")
        i, j = i.ravel(), j.ravel()
        k = lambda a, b: a * (n[v] + 1) + b  # noqa: E731
        for side in (lo[ax], hi[ax]):
            P = np.zeros((iu.size, 3))
            P[:, ax], P[:, u], P[:, v] = side, lo[u] + iu.ravel() * h, lo[v] + iv.ravel() * h
            tris += [base + np.column_stack([k(i, j), k(i + 1, j), k(i + 1, j + 1)]),
                     base + np.column_stack([k(i, j), k(i + 1, j + 1), k(i, j + 1)])]
            pts.append(P)
            base += len(P)
    nodes, inv = np.unique(np.round(np.vstack(pts), 9), axis=0, return_inverse=True)
    return nodes, inv.ravel()[np.vstack(tris)]


def plane_nodes(xs, y, zs):
    x, z = np.meshgrid(np.asarray(xs, float), np.asarray(zs, float), indexing="ij")
    return np.column_stack([x.ravel(), np.full(x.size, float(y)), z.ravel()])


def bone(lo, hi, h, *inner):
    cortex, shells = box_cortex(lo, hi, h)
    return np.vstack([cortex, *inner]), shells


def as_set(points):
    return {tuple(float(c) for c in p) for p in np.asarray(points)}


# ------------------------------------------------------------------ neck probes
# Landmarks A: head centre H = (6, 3, 8), head radius 4 mm, shaft axis (0, 0, -1), shaft point
# (42, 3, 50). H - shaft point = (-36, 0, -42); without its axial part (-36, 0, 0): the plane's
# across direction is -x. Grid g = -16, -14, ..., 4 (from -4 head radii to one head radius, step 2):
# probe (U, Z) sits at H + U·(-x) + Z·(0, 0, -1) = (6 - U, 3, 8 - Z): x = 2..22, z = 4..24, y = 3.
# Neck: centre (8, 3, 8), direction +x (given as (3, 0, 0)): kept where x - 8 > -4, i.e. x >= 6
# (x = 4 is on the boundary, out).  Head sphere: out where (x - 6)² + (z - 8)² <= 16.
# Probe 5 mm: kept more than 6 mm from the cortex and less than 3.75 mm from some node.
LM_A = dict(head_centre=[6.0, 3.0, 8.0], head_radius=4.0, neck_centre=[8.0, 3.0, 8.0], neck_direction=[3.0, 0, 0],
            shaft_direction=[0, 0, -1.0], shaft_point=[42.0, 3.0, 50.0])
GRID_X, GRID_Z = range(2, 23, 2), range(4, 25, 2)


def test_neck_probes_by_hand():
    """Bone A: the box x -3..33, y -4..10, z -7..35 (every grid point and every point of a wider
    grid 7 mm or more from the cortex; y: 7 mm either side). Interior nodes in the plane y = 3 at
    even x -2..32 and z = -6..16 (even), 23.75 and 28: a probe at z = 20 is 3.75 mm from the nearest
    node (z = 23.75), on the boundary, out; z = 18, 22, 24: 2, 1.75 and 0.25 mm, in."""
    nodes, shells = bone([-3, -4, -7], [33, 10, 35], 1.0,
                         plane_nodes(range(-2, 33, 2), 3.0, [*range(-6, 17, 2), 23.75, 28.0]))
    expected = {(float(x), 3.0, float(z)) for x in GRID_X for z in GRID_Z
                if x >= 6 and z != 20 and (x - 6) ** 2 + (z - 8) ** 2 > 16}
    assert len(expected) == 9 * 10 - 9  # 9 x-columns, 10 z-rows, 9 of them in the head disc
    got = neck_probes(nodes, shells, LM_A)
    assert got.shape == (81, 3) and as_set(got) == expected
    # spacing and probe radius given: a 4 mm grid (g = -16..4 step 4: x = 2, 6, ..., 22; z = 4, 8, ..., 24),
    # probe 4 mm: cortex distance > 5, node distance < 3: z = 20 (3.75 mm) still out, z = 24 (0.25) in
    expected4 = {(float(x), 3.0, float(z)) for x in range(2, 23, 4) for z in range(4, 25, 4)
                 if x >= 6 and z != 20 and (x - 6) ** 2 + (z - 8) ** 2 > 16}
    assert as_set(neck_probes(nodes, shells, LM_A, probe=4.0, spacing=4.0)) == expected4


def test_neck_probes_keep_away_from_the_cortex_and_inside_the_bone():
    """Bone B: the box x 0..33, y -4..10, z 12..35. x = 6 and z = 18 are 6 mm from the cortex, on the
    boundary, out; y is 7 mm from the cortex everywhere. Interior nodes at even x 2..32, z 14..34 in
    y = 3, and nodes outside the box at z = 4 (x = 6..22): those grid points are near a node and
    8 mm from the cortex, but outside the closed surface."""
    nodes, shells = bone([0, -4, 12], [33, 10, 35], 1.0, plane_nodes(range(2, 33, 2), 3.0, range(14, 35, 2)),
                         plane_nodes(range(6, 23, 2), 3.0, [4.0]))
    expected = {(float(x), 3.0, float(z)) for x in range(8, 23, 2) for z in (20, 22, 24)}
    got = neck_probes(nodes, shells, LM_A)
    assert got.shape == (24, 3) and as_set(got) == expected


def test_neck_probes_default_landmarks():
    """Only the neck and the head radius given: head centre at the origin, shaft axis z, shaft point
    40 mm lateral (-x): across +x, probe (U, Z) at (U, 0, Z), U, Z = -16..4. Neck centre at the
    origin along +z: kept where Z > -4 (Z >= -2). Box x, z -24..12, y -7..7; interior nodes at even
    x, z -22..10 in y = 0 (every grid point on a node)."""
    nodes, shells = bone([-24, -7, -24], [12, 7, 12], 1.0, plane_nodes(range(-22, 11, 2), 0.0, range(-22, 11, 2)))
    lm = dict(head_radius=4.0, neck_centre=[0.0, 0.0, 0.0], neck_direction=[0.0, 0.0, 1.0])
    expected = {(float(u), 0.0, float(z)) for u in range(-16, 5, 2) for z in (-2, 0, 2, 4) if u * u + z * z > 16}
    assert len(expected) == 44 - 12
    got = neck_probes(nodes, shells, lm)
    assert got.shape == (32, 3) and as_set(got) == expected


@pytest.mark.parametrize("landmarks", [None, {}, dict(head_radius=4.0, neck_centre=[0, 0, 0]),
                                       dict(head_radius=4.0, neck_direction=[0, 0, 1])])
def test_neck_probes_need_the_neck(landmarks):
    nodes, shells = bone([-24, -8, -24], [12, 8, 12], 4.0, plane_nodes(range(-20, 9, 2), 0.0, range(-20, 9, 2)))
    got = neck_probes(nodes, shells, landmarks)
    assert got.shape == (0, 3) and got.dtype == float


# ------------------------------------------------------------------ Ward's-triangle probes
# Landmarks W: head centre (0, 2, 10), head radius 5, shaft point (-10, 2, -30). Grid (2.5 mm) in
# y = 2: x from min(-10, 0) - 5 = -15 up to (not including) max(-10, 0) + 5 = 5: -15, ..., 2.5;
# z from 10 - 3·5 = -5 up to (not including) 10 + 0.2·5 = 11: -5, ..., 10.
# Probe 4 mm: kept more than 5 mm from the cortex, less than 3 mm from a node, outside the head.
LM_W = dict(head_centre=[0.0, 2.0, 10.0], head_radius=5.0, shaft_point=[-10.0, 2.0, -30.0])


def wards_bone(*extra):
    """The box x -20..12.5, y -5.5..9.5, z -15..22.5 on a 2.5 mm lattice (y faces 7.5 mm from the
    probes; the lattice holds y = 2). Interior nodes in y = 2 at x -17.5..10 and z 0..20 (step 2.5)
    and z = -8: a probe at z = -5 is 3 mm from the nearest node, on the boundary, out."""
    xs = np.arange(-17.5, 10.1, 2.5)
    return bone([-20, -5.5, -15], [12.5, 9.5, 22.5], 2.5, plane_nodes(xs, 2.0, [*np.arange(0, 20.1, 2.5), -8.0]),
                *extra)


def test_wards_probes_by_hand():
    """x = -15 is 5 mm from the cortex (x = -20), out; z = -5 is 3 mm from a node, out.
    Head sphere (radius 5 about (0, 10)): out are (0, 5), (0, 7.5), (0, 10), (±2.5, 7.5), (±2.5, 10)
    and (-5, 10): 8 points, two of them on the sphere. Bars' nodes sit at y = 6 or below y = -2:
    4 mm or more from the probe plane, so they never make a point count as in the bone.
    Probe box: x -12.5..2.5, y 2, z -2.5..10, widened by 4 mm: x -16.5..6.5, y -2..6, z -6.5..14."""
    ends = np.array([
        [0, 6, 0], [1, 6, 0],            # 0: well inside the box
        [0, 6, 0], [1, 6, 0],            # 1: the same, removed
        [-20.5, 6, 0], [-16.5, 6, 0],    # 2: its end on the box's low x face: in
        [-20.5, 6, 0], [-16.75, 6, 0],   # 3: 0.25 mm short of it: out
        [0, 6, 14], [0, 6, 15],          # 4: its end on the high z face: in
        [0, 6, 14.25], [0, 6, 15],       # 5: out
        [-30, 6, 0], [30, 6, 0],         # 6: across the whole box, no end in it: in
        [-16.5, 6, 0], [-20.5, 6, 0],    # 7: bar 2 the other way round: in
        [0, 6.25, 0], [0, 8, 0],         # 8: above the high y face: out
        [6.5, 6, 0], [8, 6, 0],          # 9: on the high x face: in
        [0, -2.5, 0], [0, -2, 0],        # 10: on the low y face: in
    ], float)
    nodes, shells = wards_bone(ends)
    first = len(nodes) - len(ends)
    bars = first + np.arange(len(ends)).reshape(-1, 2)
    active = np.ones(len(bars), bool)
    active[1] = False
    head_disc = {(0, 5), (0, 7.5), (0, 10), (2.5, 7.5), (2.5, 10), (-2.5, 7.5), (-2.5, 10), (-5, 10)}
    expected = {(x, 2.0, z) for x in np.arange(-12.5, 2.6, 2.5) for z in np.arange(-2.5, 10.1, 2.5)
                if (x, z) not in head_disc}
    assert len(expected) == 7 * 6 - 8
    points, near = wards_probes(nodes, bars, shells, LM_W, active)
    assert points.shape == (34, 3) and as_set(points) == expected
    assert near.tolist() == [True, False, True, False, True, False, True, True, False, True, True]
    # a larger probe (5 mm): cortex distance > 6 (7.5 and more: x = -15 is still out), node distance
    # < 3.75 (z = -5 now in), a box widened by 5 mm (bar 3 reaches x = -16.75 >= -17.5: in)
    p5, near5 = wards_probes(nodes, bars, shells, LM_W, active, probe=5.0)
    assert as_set(p5) == expected | {(x, 2.0, -5.0) for x in np.arange(-12.5, 2.6, 2.5)}
    assert near5[:4].tolist() == [True, False, True, True] and near5[5]
    # a smaller probe (3.5 mm): cortex distance > 4.5 (x = -15, 5 mm from the cortex, now in),
    # node distance < 2.625 (z = -5, 3 mm from a node, still out)
    p35, _ = wards_probes(nodes, bars, shells, LM_W, active, probe=3.5)
    assert as_set(p35) == expected | {(-15.0, 2.0, z) for z in np.arange(-2.5, 10.1, 2.5)}


def test_wards_probes_without_bone_in_the_plane():
    """No interior nodes: nothing is near a node, so there is no probe and no bar can reach one."""
    cortex, shells = box_cortex([-20, -5.5, -15], [12.5, 9.5, 22.5], 2.5)
    bars = np.array([[0, 1], [1, 2], [2, 3]])
    points, near = wards_probes(cortex, bars, shells, LM_W, np.ones(3, bool))
    assert points.shape == (0, 3) and near.shape == (3,) and near.dtype == bool and not near.any()


# ------------------------------------------------------------------ the null models
# Landmarks N: head (6, 3, 8), radius 5, the shaft as in A (across -x, axis -z); neck centre (6, 7, 8)
# along +y (given as (0, 5, 0)): every grid point has (p - neck centre)·y = -4 > -5, so the neck
# half-space keeps all of them; the neck region of the checks is |y - 7| < 2.5 and within 4 mm of
# the line x = 6, z = 8, outside the head.
LM_N = dict(head_centre=[6.0, 3.0, 8.0], head_radius=5.0, neck_centre=[6.0, 7.0, 8.0], neck_direction=[0, 5.0, 0],
            shaft_direction=[0, 0, -1.0], shaft_point=[42.0, 3.0, 50.0])
PROBES_N = np.array([[8.0, 3, 24], [20.0, 3, 24], [14.0, 3, 22]])


def null_bone():
    """Bone A's box; no interior lattice. Three marker nodes 3.5 mm above the probe points P1, P2,
    P3 make exactly these three count as in the bone (their grid neighbours are √(3.5² + 2²) = 4.03 mm
    from the marker, out). 1, 2 and 3 bars along y through P1, P2, P3, 12 mm long: 10 mm of each
    inside its 5 mm probe sphere (their lines are 6.3 mm or more from the other probe centres).
    Head and neck bars, 2 mm long, all of radius 0.5 mm (same volume), ends 3 mm or more off the
    probe plane: the grid points within 3.75 mm of an end are all inside the head sphere."""
    cortex, shells = box_cortex([-3, -4, -7], [33, 10, 35], 1.0)
    markers = PROBES_N + [0, 3.5, 0]
    through = []
    for p, k in zip(PROBES_N, (1, 2, 3)):
        through += [[p - [0, 6, 0], p + [0, 6, 0]]] * k
    named = {   # (end a, end b, strain, active)
        "h1": ([6, 0, 7], [6, 0, 9], -1e-3, True),        # head, along z: 0° to the joint force, compressive
        "h2": ([5, 0, 8], [7, 0, 8], 1e-3, True),         # head, along x: 90°, tensile
        "hx": ([6, -1, 8.5], [6, 1, 8.5], -1e-3, False),  # head, along y, removed
        "h3": ([5, -2, 8], [7, -2, 8], -1e-3, True),      # midpoint 5 mm from the head centre: not in the head
        "n5": ([5, 6, 8], [7, 6, 8], 1e-3, True),         # in the neck slab but inside the head: head only
        "n1": ([7, 8.5, 7], [7, 8.5, 9], -1e-3, True),    # neck (1 mm off its line), along z: 0° to the shaft
        "n2": ([6, 7.5, 8], [6, 9.5, 8], 1e-3, True),     # neck, along y: 90° to the shaft, 0° to the neck
        "n3": ([5, 9.5, 8], [7, 9.5, 8], -1e-3, True),    # midpoint y = 9.5: on the slab's edge, out
        "n4": ([9, 8.5, 8], [11, 8.5, 8], 1e-3, True),    # midpoint 4 mm from the neck line: out
    }
    ends = [np.array(t, float) for t in through] + [np.array([a, b], float) for a, b, _, _ in named.values()]
    ends = np.vstack(ends)
    nodes = np.vstack([cortex, markers, ends])
    first = len(cortex) + len(markers)
    bars = first + np.arange(len(ends)).reshape(-1, 2)
    strain = np.r_[np.full(6, -1e-3), [s for _, _, s, _ in named.values()]]
    active = np.r_[np.ones(6, bool), [a for _, _, _, a in named.values()]]
    result = SimpleNamespace(effective=active, bar_radius=np.full(len(bars), 0.5), bar_strain=strain)
    return nodes, bars, shells, result


def test_null_model_checks_by_hand():
    """Ward's triangle: BV/TV of probe i = n_i · (π 0.5²) · 10 / (4/3 π 5³) = n_i · 0.015, n = 1, 2, 3:
    lowest 0.015 (at P1), mean 0.03, ratio 0.5. Every bar in the probe box has the same volume, so
    every shuffle is the structure itself: null ratios 0.5, threshold 0.9 · 0.5 = 0.45, not passed.
    Head (joint force along -z): compressive h1 at 0°, tensile h2 and n5 at 90°, the removed hx
    shuffled as an empty bar. A shuffle puts the compressive bone on h1 (0°) or on a 90° bar;
    the two tensile ones on (h2, n5): 90°, or on h1 and a 90° bar: 45°.
    Neck: compressive n1 (0° to the shaft axis), tensile n2 (0° to the neck axis); a shuffle
    keeps them or swaps them: 0° or 90°. With 20 shuffles every outcome named turns up (the
    least likely miss, no compressive bone on h1 in 20 shuffles, has a probability of 0.75^20 = 0.3 %)."""
    nodes, bars, shells, result = null_bone()
    out = anatomy_null_models(nodes, bars, shells, LM_N, result, load_direction=[0, 0, -2.0])
    assert out["shuffles"] == 20 and out["seed"] == 0 and out["margins"] == NULL_MARGINS
    assert out["margins"] is not NULL_MARGINS
    w = out["wards_triangle"]
    assert w["probes"] == 3 and w["probe_radius_mm"] == 5.0 and w["kind"] == "below"
    assert w["at_mm"] == [8.0, 3.0, 24.0]
    assert w["minimum_bvtv"] == pytest.approx(0.015, rel=1e-12) and w["mean_bvtv"] == pytest.approx(0.03, rel=1e-12)
    assert w["observed"] == pytest.approx(0.5, rel=1e-12)
    assert w["null"] == pytest.approx([0.5] * 20, rel=1e-12)
    assert w["threshold"] == pytest.approx(0.45, rel=1e-12) and w["passes"] is False

    def check(name, observed, outcomes, threshold_of, kind, bars_n):
        c = out[name]
        assert c["observed"] == pytest.approx(observed, abs=1e-9), name
        assert set(np.round(c["null"], 9)) == set(outcomes), name
        assert len(c["null"]) == 20
        assert c["threshold"] == pytest.approx(threshold_of(np.array(c["null"])), abs=1e-9), name
        assert c["kind"] == kind and c["bars"] == bars_n, name
        below = kind == "below"
        assert c["passes"] is bool(c["observed"] < c["threshold"] if below else c["observed"] > c["threshold"])
        return c

    lo, hi = (lambda n: n.min() - 10.0), (lambda n: n.max() + 10.0)
    c = check("principal_compressive", 0.0, {0.0, 90.0}, lo, "below", 1)
    assert c["threshold"] == pytest.approx(-10.0) and c["passes"] is False
    c = check("head_tension_across", 90.0, {45.0, 90.0}, hi, "above", 2)
    assert c["threshold"] == pytest.approx(100.0) and c["passes"] is False
    c = check("neck_compression_along_shaft", 0.0, {0.0, 90.0}, lo, "below", 1)
    assert c["threshold"] == pytest.approx(-10.0)
    c = check("principal_tensile", 0.0, {0.0, 90.0}, lo, "below", 1)
    assert c["threshold"] == pytest.approx(-10.0)


def test_null_model_margins_and_shuffles_are_followed():
    """Margins 0 ° and a factor 2: Ward's threshold 2 · 0.5 = 1 > 0.5, passed; the compressive head
    check: threshold = lowest shuffled angle (0°) - 0, and 0 < 0 is not passed. 3 shuffles, seed 5."""
    nodes, bars, shells, result = null_bone()
    m = {"angle_deg": 0.0, "wards_ratio_factor": 2.0}
    out = anatomy_null_models(nodes, bars, shells, LM_N, result, load_direction=[0, 0, 1.0], shuffles=3, seed=5,
                              margins=m)
    assert out["shuffles"] == 3 and out["seed"] == 5 and out["margins"] == m
    assert out["wards_triangle"]["threshold"] == pytest.approx(1.0) and out["wards_triangle"]["passes"] is True
    assert len(out["wards_triangle"]["null"]) == 3 and len(out["principal_tensile"]["null"]) == 3
    c = out["principal_compressive"]
    assert c["threshold"] == pytest.approx(min(c["null"])) and c["observed"] == 0.0
    assert c["passes"] is (0.0 < c["threshold"])
    t = out["head_tension_across"]
    assert t["threshold"] == pytest.approx(max(t["null"])) and t["passes"] is False


def test_null_models_default_to_the_table1_joint_force():
    """Without a load direction the joint force of Table 1, (-520, 0, -2445) N: the compressive
    head bar h1 (along z) is at arccos(2445 / √(520² + 2445²)) = 12.007° to it."""
    nodes, bars, shells, result = null_bone()
    out = anatomy_null_models(nodes, bars, shells, LM_N, result, shuffles=2)
    expected = np.degrees(np.arccos(2445.0 / np.hypot(520.0, 2445.0)))
    assert out["principal_compressive"]["observed"] == pytest.approx(expected, rel=1e-9)
    assert expected == pytest.approx(12.0067, abs=1e-4)


def test_null_models_without_the_neck():
    """No neck landmarks: no neck probes (so no Ward's check) and no neck checks; the head checks stay."""
    nodes, bars, shells, result = null_bone()
    lm = {k: v for k, v in LM_N.items() if k not in ("neck_centre", "neck_direction")}
    out = anatomy_null_models(nodes, bars, shells, lm, result, load_direction=[0, 0, -1.0], shuffles=2)
    assert out["wards_triangle"] is None
    assert out["neck_compression_along_shaft"] is None and out["principal_tensile"] is None
    assert out["principal_compressive"]["observed"] == pytest.approx(0.0, abs=1e-9)
    only_nc = dict(lm, neck_centre=[6.0, 7.0, 8.0])
    out = anatomy_null_models(nodes, bars, shells, only_nc, result, load_direction=[0, 0, -1.0], shuffles=2)
    assert out["principal_tensile"] is None and out["wards_triangle"] is None


# ------------------------------------------------------------------ the defaults and the edge cases
def marker_bone(points, lo, hi):
    """A box cortex (1 mm lattice) and one node 3.5 mm off each of ``points`` along y: those points
    are 3.5 mm from a node (in the bone), their 2 mm grid neighbours √(3.5² + 2²) = 4.03 mm (out)."""
    cortex, shells = box_cortex(lo, hi, 1.0)
    return np.vstack([cortex, np.asarray(points, float) + [0, 3.5, 0]]), shells


def test_neck_probes_default_head_radius_is_23_mm():
    """No head radius: 23 mm. Grid g = -92..24 (step 2) about the head at the origin; the probe
    (-20, 0, -12) is √(400 + 144) = 23.32 mm from the head centre: outside a 23 mm head (kept),
    inside a 24 mm one. Neck centre at the origin along -x: -(x) = 20 > -23."""
    nodes, shells = marker_bone([[-20.0, 0, -12]], [-30, -8, -22], [-10, 8, -2])
    lm = dict(neck_centre=[0.0, 0, 0], neck_direction=[-1.0, 0, 0])
    assert as_set(neck_probes(nodes, shells, lm)) == {(-20.0, 0.0, -12.0)}
    assert neck_probes(nodes, shells, dict(lm, head_radius=24.0)).shape == (0, 3)


def test_neck_probes_with_the_shaft_point_on_the_shaft_axis():
    """Bone C of test_neck_probes_default_landmarks. A shaft point on the axis through the head
    leaves no across direction: +x is taken, the grid of the default landmarks. A shaft point
    0.5 mm medial of the axis makes it -x: probe (U, Z) at (-U, 0, Z); the box (x < 12) keeps
    x <= 4 (U >= -4) and the head disc leaves 8 points."""
    nodes, shells = bone([-24, -7, -24], [12, 7, 12], 1.0, plane_nodes(range(-22, 11, 2), 0.0, range(-22, 11, 2)))
    lm = dict(head_radius=4.0, neck_centre=[0.0, 0.0, 0.0], neck_direction=[0.0, 0.0, 1.0])
    expected = {(float(u), 0.0, float(z)) for u in range(-16, 5, 2) for z in (-2, 0, 2, 4) if u * u + z * z > 16}
    assert as_set(neck_probes(nodes, shells, dict(lm, shaft_point=[0.0, 0.0, -50.0]))) == expected
    mirrored = {(float(-u), 0.0, float(z)) for u in range(-4, 5, 2) for z in (-2, 0, 2, 4) if u * u + z * z > 16}
    assert len(mirrored) == 8
    assert as_set(neck_probes(nodes, shells, dict(lm, shaft_point=[0.5, 0.0, -50.0]))) == mirrored


def test_wards_probes_with_the_shaft_medial_of_the_head():
    """Shaft point x = 5 > 0: x from min(5, 0) - 5 = -5 to (not including) 5 + 5 = 10: -5..7.5;
    7.5 is 5 mm from the cortex (x = 12.5), out. Head disc: 9 of the 5 × 6 points. Bars given
    as 0/1 active flags: the mask is still boolean. Bars below the probe box in y (-5..-3 against
    -2) and in z (-10..-8 against -6.5): out."""
    ends = np.array([[0, 6, 0], [1, 6, 0], [0, -5, 0], [0, -3, 0], [0, 6, -10], [0, 6, -8]], float)
    nodes, shells = wards_bone(ends)
    bars = len(nodes) - len(ends) + np.arange(len(ends)).reshape(-1, 2)
    lm = dict(LM_W, shaft_point=[5.0, 2.0, -30.0])
    disc = {(0, 5), (0, 7.5), (0, 10), (2.5, 7.5), (2.5, 10), (-2.5, 7.5), (-2.5, 10), (-5, 10), (5, 10)}
    expected = {(x, 2.0, z) for x in np.arange(-5, 5.1, 2.5) for z in np.arange(-2.5, 10.1, 2.5) if (x, z) not in disc}
    points, near = wards_probes(nodes, bars, shells, lm, [1, 1, 1])
    assert len(expected) == 21 and as_set(points) == expected
    assert near.dtype == bool and near.tolist() == [True, False, False]


def test_density_null_default_seed_and_determinism():
    """Two probes of radius 2 mm, bars of 1 and 3 mm² along y through them (4 mm of each inside)
    and a third of 7 mm² through neither: observed min/mean = 1/2. A shuffle deals the three
    volumes over the three bars; the shuffles are the same for the same seed (0 by default) and
    differ for another."""
    from femurbook.results.anatomy import density_minimum_null

    nodes = np.array([[0.0, -5, 0], [0.0, 5, 0], [10.0, -5, 0], [10.0, 5, 0], [20.0, -5, 0], [20.0, 5, 0]])
    bars = [[0, 1], [2, 3], [4, 5]]
    cands = [[0.0, 0, 0], [10.0, 0, 0]]
    a = density_minimum_null(nodes, bars, [1.0, 3.0, 7.0], cands, 2.0)
    b = density_minimum_null(nodes, bars, [1.0, 3.0, 7.0], cands, 2.0, seed=0)
    np.testing.assert_array_equal(a["null"], b["null"])
    # the possible ratios: the probes get two of the three volumes 1, 3, 7 (4 mm of bar each):
    # min/mean of (1, 3), (3, 1): 0.5; (1, 7), (7, 1): 0.25; (3, 7), (7, 3): 0.6
    assert set(np.round(a["null"], 12)) <= {0.5, 0.25, 0.6} and len(set(np.round(a["null"], 12))) > 1
    assert a["observed"] == pytest.approx(0.5)
    c = density_minimum_null(nodes, bars, [1.0, 3.0, 7.0], cands, 2.0, seed=5)
    assert not np.array_equal(a["null"], c["null"])
    # no bars at all: no bone anywhere, the ratio is undefined
    none = density_minimum_null(nodes, np.zeros((0, 2), int), [], cands, 2.0)
    assert np.isnan(none["observed"]) and none["minimum"] == 0.0


def null_bone_with(extra, active=False):
    """:func:`null_bone` plus the bars ``extra`` (pairs of ends, radius 0.5 mm, compressive)."""
    nodes, bars, shells, result = null_bone()
    ends = np.asarray(extra, float).reshape(-1, 3)
    new = len(nodes) + np.arange(len(ends)).reshape(-1, 2)
    k = len(new)
    result = SimpleNamespace(effective=np.r_[result.effective, np.full(k, active)],
                             bar_radius=np.r_[result.bar_radius, np.full(k, 0.5)],
                             bar_strain=np.r_[result.bar_strain, np.full(k, -1e-3)])
    return np.vstack([nodes, ends]), np.vstack([bars, new]), shells, result


@pytest.mark.parametrize("extra, in_box", [
    ([[1, 7.5, 24], [3, 7.5, 24]], True),       # its high x end on the box's low x face (3): in
    ([[14, 7.5, 29], [14, 7.5, 31]], True),     # its low z end on the box's high z face (29): in
    ([[14, 12, 24], [16, 12, 24]], False),      # 4 mm above the box's high y face (8): out
    ([[14, 7.5, 29.5], [14, 7.5, 31]], False),  # 0.5 mm beyond the high z face: out
])
def test_wards_null_shuffles_the_removed_bars_of_the_probe_box(extra, in_box):
    """The probe box of bone N: probes x 8..20, y 3, z 22..24, widened by 5 mm: x 3..25, y -2..8,
    z 17..29. A removed bar in it is shuffled as an empty bar: when it changes places with a
    probe's bar, that probe loses 10 mm of bar: ratios 0 (P1 empty), 1/(5/3) = 0.6 (P2 or P3 one
    short). A removed bar outside the box takes no part: every shuffle is the structure."""
    nodes, bars, shells, result = null_bone_with(extra)
    out = anatomy_null_models(nodes, bars, shells, LM_N, result, load_direction=[0, 0, -1.0])
    null = set(np.round(out["wards_triangle"]["null"], 12))
    assert out["wards_triangle"]["observed"] == pytest.approx(0.5)
    if in_box:
        assert null <= {0.0, 0.5, 0.6} and null - {0.5}
        assert out["wards_triangle"]["threshold"] == pytest.approx(0.9 * min(out["wards_triangle"]["null"]))
        again = anatomy_null_models(nodes, bars, shells, LM_N, result, load_direction=[0, 0, -1.0])
        assert again["wards_triangle"]["null"] == out["wards_triangle"]["null"]      # seeded: the same shuffles
        other = anatomy_null_models(nodes, bars, shells, LM_N, result, load_direction=[0, 0, -1.0], seed=3)
        assert other["wards_triangle"]["null"] != out["wards_triangle"]["null"]      # another seed, others
    else:
        assert null == {0.5}


def test_null_model_boundaries_and_seeds():
    """Margins 0 and a factor 1: Ward's threshold 0.5 = the observed ratio, and a check passes only
    when strictly beyond its threshold; the compressive head bar (0°) against a threshold of the
    lowest shuffled angle, 0°: not passed. Another seed deals other shuffles."""
    nodes, bars, shells, result = null_bone()
    m = {"angle_deg": 0.0, "wards_ratio_factor": 1.0}
    out = anatomy_null_models(nodes, bars, shells, LM_N, result, load_direction=[0, 0, 1.0], margins=m)
    w = out["wards_triangle"]
    assert w["threshold"] == w["observed"] and w["passes"] is False
    c = out["principal_compressive"]
    assert c["threshold"] == 0.0 and c["observed"] == pytest.approx(0.0, abs=1e-12) and c["passes"] is False
    other = anatomy_null_models(nodes, bars, shells, LM_N, result, load_direction=[0, 0, 1.0], seed=5)
    assert other["principal_tensile"]["null"] != out["principal_tensile"]["null"]
    assert other["principal_compressive"]["null"] != out["principal_compressive"]["null"]


def test_null_models_default_landmarks():
    """No head centre, head radius or shaft axis: the origin, 23 mm and z. A tetrahedron far away is
    the cortex (no neck probes, no Ward's check). Joint force along z. Head: a compressive bar
    along z at 10 mm from the centre (0°) and one along x at 23.5 mm (outside: it would add 90°).
    Neck (centre (0, 0, 40) along x; |x| < 11.5, within 18.4 mm of the axis, outside the head):
    a compressive bar along z 1 mm off the neck line (0° to the shaft axis) and a tensile one along
    x (0° to the neck axis). A shaft axis along x makes the neck's compressive bar 90° to it."""
    tet = np.array([[500.0, 0, 0], [510.0, 0, 0], [500.0, 10, 0], [500.0, 0, 10]])
    shells = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])
    ends = np.array([[0, 0, 9], [0, 0, 11], [-1, 23.5, 0], [1, 23.5, 0],
                     [0, 1, 39], [0, 1, 41], [-1, 0, 45], [1, 0, 45]], float)
    nodes = np.vstack([tet, ends])
    bars = 4 + np.arange(8).reshape(-1, 2)
    result = SimpleNamespace(effective=np.ones(4, bool), bar_radius=np.full(4, 0.5),
                             bar_strain=np.array([-1e-3, -1e-3, -1e-3, 1e-3]))
    lm = dict(neck_centre=[0.0, 0, 40], neck_direction=[1.0, 0, 0])
    out = anatomy_null_models(nodes, bars, shells, lm, result, load_direction=[0, 0, 1.0], shuffles=4)
    assert out["wards_triangle"] is None
    assert out["principal_compressive"]["observed"] == pytest.approx(0.0, abs=1e-9)
    assert out["principal_compressive"]["bars"] == 1
    assert out["neck_compression_along_shaft"]["observed"] == pytest.approx(0.0, abs=1e-9)
    assert out["principal_tensile"]["observed"] == pytest.approx(0.0, abs=1e-9)
    out_x = anatomy_null_models(nodes, bars, shells, dict(lm, shaft_direction=[1.0, 0, 0]), result,
                                load_direction=[0, 0, 1.0], shuffles=4)
    assert out_x["neck_compression_along_shaft"]["observed"] == pytest.approx(90.0)
