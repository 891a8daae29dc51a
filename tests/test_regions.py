"""The femur's named regions (femurbook.results.regions): each rule on points placed by hand
either side of its boundaries, in a frame written out here."""
import numpy as np
import pytest

from femurbook.femur.landmarks import HEAD_RADIUS
from femurbook.results import regions

R = 20.0  # head radius, mm
LM = {"head_centre": np.zeros(3), "head_radius": R, "shaft_direction": np.array([0.0, 0.0, 1.0]),
      "shaft_point": np.array([-40.0, 0.0, -100.0]), "proximal_end": 10.0, "distal_end": -390.0,
      "neck_centre": np.array([-20.0, 0.0, -15.0]), "neck_direction": np.array([0.8, 0.0, 0.6])}
NODES = np.array([[0.0, 0.0, 10.0], [0.0, 0.0, -390.0]])


def f():
    return regions.frame(NODES, LM)


def test_frame_reads_the_landmarks_and_falls_back_once():
    fr = f()
    assert fr.length == 400.0 and fr.head_radius == R
    np.testing.assert_allclose(fr.from_top(np.array([[0, 0, 10.0], [0, 0, -190.0], [0, 0, -390.0]])), [0, 0.5, 1])
    bare = regions.frame(np.array([[2.0, 4.0, 5.0], [4.0, 8.0, -95.0]]), None)
    assert bare.head_radius == HEAD_RADIUS and bare.neck_centre is None and bare.neck_direction is None
    assert (bare.z_top, bare.z_bot) == (5.0, -95.0)
    np.testing.assert_array_equal(bare.shaft_point, [3.0, 6.0, 0.0])
    assert regions.neck(np.zeros((1, 3)), bare) is None


def test_head_and_its_cortex():
    p = np.array([[0, 0, 19.9], [0, 0, 20.1], [21.9, 0, 0], [0, 22.1, 0]])
    assert regions.head(p, f()).tolist() == [True, False, False, False]
    assert regions.head_cortex(p, f()).tolist() == [True, True, True, False]  # 1.1 R = 22 mm


def test_diaphysis_is_35_to_70_percent_of_the_length_from_the_top():
    z = 10.0 - 400.0 * np.array([0.34, 0.36, 0.69, 0.71])
    p = np.column_stack([np.zeros(4), np.zeros(4), z])
    assert regions.diaphysis(p, f()).tolist() == [False, True, True, False]
    assert regions.proximal(np.array([[0, 0, 10 - 79.0], [0, 0, 10 - 81.0]]), f()).tolist() == [True, False]


def test_neck_is_a_cylinder_on_the_neck_axis_outside_the_head():
    nc, nd = LM["neck_centre"], LM["neck_direction"]
    across = np.array([0.0, 1.0, 0.0])  # perpendicular to the neck axis
    p = np.array([nc, nc - 9.9 * nd, nc - 10.1 * nd, nc + 15.9 * across, nc + 16.1 * across])  # away from the head
    assert regions.neck(p, f()).tolist() == [True, True, False, True, False]  # 0.5 R along, 0.8 R round
    inside_head = np.array([[0.0, 0.0, -19.0]])
    assert not regions.neck(inside_head, f())[0]


def test_calcar_is_medial_below_the_neck():
    # medial of the shaft axis (x > -40), 1.5 to 3 head radii (30 to 60 mm) below the head centre
    p = np.array([[-30.0, 0, -45.0], [-50.0, 0, -45.0], [-30.0, 0, -29.0], [-30.0, 0, -61.0]])
    assert regions.calcar(p, f()).tolist() == [True, False, False, False]


def test_canal_spans_40_to_65_percent_with_40_percent_of_the_shaft_radius():
    # a tube of radius 15 mm round the shaft axis, surface nodes at every height
    th = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    z = np.linspace(-390.0, 10.0, 41)
    ring = np.array([[-40 + 15 * np.cos(t), 15 * np.sin(t), zz] for zz in z for t in th])
    shells = np.arange(len(ring) - len(ring) % 3).reshape(-1, 3)
    c = regions.canal(ring, shells, f())
    assert (c.z0, c.z1) == (10.0 - 0.65 * 400.0, 10.0 - 0.40 * 400.0)
    assert c.outer_radius == pytest.approx(15.0, rel=1e-12) and c.radius == pytest.approx(6.0, rel=1e-12)
    np.testing.assert_allclose(c.origin, [-40.0, 0.0, 0.0])


def test_near_box_keeps_the_bars_reaching_the_probes():
    nodes = np.array([[0.0, 0, 0], [1, 0, 0], [10, 0, 0], [11, 0, 0], [5.5, 0, 0]])
    bars = np.array([[0, 1], [2, 3], [1, 4]])
    near = regions.near_box(nodes, bars, np.array([[3.0, 0, 0], [4.0, 0, 0]]), 1.5)
    assert near.tolist() == [False, False, True]  # the box 1.5-5.5 mm: only the bar from 1 to 5.5 mm reaches it


def test_the_proximal_box_and_the_slices_it_bounds():
    lo, hi = regions.proximal_box({"head_radius": 20.0, "greater_trochanter_lateral": [-70.0, 5.0, -30.0]})
    np.testing.assert_array_equal(lo, [-78.0, -60.0, -96.0])  # the trochanter 8 mm inside, 4.8 R below
    np.testing.assert_array_equal(hi, [28.0, 60.0, 28.0])
    lo, hi = regions.proximal_box(None)  # no landmarks: the fallback head, the trochanter 3.2 R lateral
    assert lo[0] == -3.2 * HEAD_RADIUS - 8.0 and hi[2] == HEAD_RADIUS + 8.0
    from femurbook.results.figures import slice_limits

    lm = {"head_radius": 20.0, "greater_trochanter_lateral": [-40.0, 0.0, 0.0]}  # inside 2.5 R: the box holds the neck
    assert slice_limits(lm) == ((-58.0, 28.0), (-96.0, 28.0))
