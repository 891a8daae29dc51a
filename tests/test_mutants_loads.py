"""Known answers for femurbook.femur.loads (Table 1 on the surface) and femurbook.femur.loadcases
(activities, placement, free supports), on tiny hand-built surfaces.

Table 1, the published %BW numbers and the body weight are inputs; every expected value below is
worked out by hand from them (sums, unit conversions, distances, equilibrium).
"""
from types import SimpleNamespace

import numpy as np
import pytest

from femurbook.errors import FemurbookError, ParameterError
from femurbook.femur import loads

# ------------------------------------------------------------------ loads.py: Table 1 on a surface
JCF = np.array([-520.0, 0.0, -2445.0])
W = -JCF / np.linalg.norm(JCF)                # where the joint force comes from (head surface side)
E1 = np.array([0.0, 1.0, 0.0])                # across it (W has no y part)
E2 = np.cross(W, E1)


def towards(angle_deg, radius, azimuth_deg=0.0):
    """A point ``radius`` mm from the head centre, ``angle_deg`` off W, at an azimuth about W."""
    a, b = np.radians(angle_deg), np.radians(azimuth_deg)
    return radius * (np.cos(a) * W + np.sin(a) * (np.cos(b) * E1 + np.sin(b) * E2))


def table1_surface():
    """Head radius 20 mm. In the 15° cone about W and nearer than 1.3·20 = 26 mm: three points 5° off
    W at 19 mm, two on W at 21 and 23 mm (their median: 19 mm, so the patch is centred on 19·W).
    Out of it: one on W at 26 mm (the distance limit itself), 16° off W at 24 mm, 20° off at 24 mm
    and 16° off at 25 mm. Trochanter (x < shaft x = -20, z > -0.25·200 = -50): tip (-40, 0, 10),
    lateral point (-55, 0, -25) (within 40 mm below the tip), (-70, 0, -35) 45 mm below: not a
    candidate for the lateral point, and (-90, 0, -60) below the proximal quarter.
    Last, 15.5° off W at 25 mm: out of the cone (in a 16° one it would raise the median to 20 mm).
    The shaft point's y (-60) is not its x: only x = -20 bounds the trochanter.
    Nodes 0 and 1 are interior (not on the surface); surface ids run from 2."""
    pts = [towards(5, 19, 0), towards(5, 19, 120), towards(5, 19, 240), towards(0, 21), towards(0, 23),
           towards(0, 26), towards(16, 24), towards(20, 24), towards(16, 25),
           [-40.0, 0, 10], [-55.0, 0, -25], [-70.0, 0, -35], [-90.0, 0, -60], towards(15.5, 25)]
    nodes = np.vstack([[[0.0, 0, 0], [-40.0, 0, -20]], pts])
    surface = np.arange(2, len(nodes))
    lm = dict(head_radius=20.0, shaft_point=np.array([-20.0, -60.0, -100.0]), length=200.0)
    return nodes, surface, lm


def test_apply_loads_by_hand():
    nodes, surface, lm = table1_surface()
    g = loads.apply_loads(nodes, surface, lm)
    np.testing.assert_allclose(g["_jcf_target"], 19.0 * W, rtol=1e-12)
    # distances to 19·W: the 5° ring 2·19·sin 2.5° = 1.658, W at 21: 2, at 23: 4, at 26: 7, then
    # 16° at 24 mm: √(24² + 19² - 2·24·19·cos 16°) = 7.77 (20° at 24: 8.94, 16° at 25: 8.53)
    assert 2 * 19 * np.sin(np.radians(2.5)) == pytest.approx(1.658, abs=1e-3)
    assert np.sqrt(24**2 + 19**2 - 2 * 24 * 19 * np.cos(np.radians(16))) == pytest.approx(7.767, abs=1e-3)
    ids, f = g["joint_contact"]
    assert sorted(ids.tolist()) == [2, 3, 4, 5, 6, 7, 8]
    assert ids[-2:].tolist() == [7, 8]          # nearest first: ... W at 26 mm (7 mm), then 16° at 24 mm
    np.testing.assert_allclose(f, [-520 / 7, 0.0, -2445 / 7], rtol=1e-12)
    assert loads.JCF_NODES == 7
    ab_ids, ab = g["abductors"]
    it_ids, it = g["iliotibial_band"]
    assert ab_ids.tolist() == [11] and it_ids.tolist() == [12]
    assert ab.tolist() == [428.0, 0.0, 1175.0] and it.tolist() == [0.0, 0.0, -625.0]
    assert sorted(g) == ["_jcf_target", "abductors", "iliotibial_band", "joint_contact"]
    # the Table 1 total: (-520 + 428, 0, -2445 + 1175 - 625) = (-92, 0, -1895) N
    total = 7 * f + ab + it
    np.testing.assert_allclose(total, [-92.0, 0.0, -1895.0], rtol=1e-12)


def test_apply_loads_without_a_cone_centres_on_the_head_radius():
    """No surface point within 15° of W: the patch is centred one head radius out, at 20·W. Its
    nearest: 16° at 24 mm (√(24² + 20² - 960 cos 16°) = 7.29 mm), 15.5° at 25 mm (7.84), 16° at
    25 mm (7.98), 20° at 24 mm (8.60), then three of the four trochanter points (45 mm and more)."""
    nodes, surface, lm = table1_surface()
    keep = surface[6:]
    g = loads.apply_loads(nodes, keep, lm)
    np.testing.assert_allclose(g["_jcf_target"], 20.0 * W, rtol=1e-12)
    assert g["joint_contact"][0].tolist() == [8, 15, 10, 9, 11, 12, 13]


def test_table1_is_read_only_and_its_numbers():
    assert loads.TABLE1["joint_contact"].tolist() == [-520.0, 0.0, -2445.0]
    for f in loads.TABLE1.values():
        assert not f.flags.writeable
    assert loads.FIX_DISTANCE == 10.0


def test_fixed_nodes_by_hand():
    nodes = np.array([[0, 0, 3.0], [0, 0, 12.0], [0, 0, 12.999], [0, 0, 13.0], [5, 5, 30.0], [1, 1, 4.0]])
    assert loads.fixed_nodes(nodes).tolist() == [0, 1, 2, 5]        # z < 3 + 10; 13 itself is out
    assert loads.fixed_nodes(nodes, 1.5).tolist() == [0, 5]
    assert loads.fixed_nodes(nodes, distance=1.0).tolist() == [0]


def test_check_loads_by_hand():
    ok = SimpleNamespace(total_load=lambda: np.array([-92.0, 0.0, -1895.0]))
    assert loads.check_loads(ok).tolist() == [-92.0, 0.0, -1895.0]
    # the tolerance of the zero y component: 1e-9 of the largest component, 1.895e-6 N
    near = SimpleNamespace(total_load=lambda: np.array([-92.0, 1e-6, -1895.0]))
    assert loads.check_loads(near).tolist() == [-92.0, 0.0, -1895.0]
    off = SimpleNamespace(total_load=lambda: np.array([-92.0, 1e-5, -1895.0]))
    with pytest.raises(FemurbookError) as err:
        loads.check_loads(off)
    assert str(err.value) == f"applied loads sum to {off.total_load()}, Table 1 to {np.array([-92.0, 0.0, -1895.0])}"


# ------------------------------------------------------------------ loadcases.py: the load cases
from femurbook.femur import loadcases as lc  # noqa: E402
from femurbook.femur.load_sources import BODY_WEIGHT, HELLER_2005, ORTHOLOAD_2016, SOURCES  # noqa: E402

SITES_TEXT = ("hip_contact, abductors, iliotibial_band, tensor_fasciae_latae_proximal, tensor_fasciae_latae_distal, "
              "vastus_lateralis, vastus_medialis")


@pytest.mark.parametrize("forces, cycles, message", [
    ({"hip_contact": [0, 0, -1], "knee": [0, 0, 1]}, None,
     f"load case 'c': unknown site 'knee'; sites are {SITES_TEXT}"),
    ({"hip_contact": [0, 0]}, None, "load case 'c': the force at hip_contact must be 3 finite numbers (N)"),
    ({"hip_contact": [0, 0, np.nan]}, None, "load case 'c': the force at hip_contact must be 3 finite numbers (N)"),
    ({"hip_contact": [0, 0, -1], "abductors": [1, 2, "a"]}, None,
     "load case 'c': the force at abductors must be 3 finite numbers (N)"),
    ({"hip_contact": "abc"}, None, "load case 'c': the force at hip_contact must be 3 finite numbers (N)"),
    ({"hip_contact": [0, 0, -100001.0]}, None, "load case 'c': a force of 1e+05 N at hip_contact is beyond any force "
                                                "a femur carries (at most 1e+05 N): are the units N?"),
    ({"hip_contact": [0, 0, -1], "abductors": [0, 3e5, 4e5]}, None,
     "load case 'c': a force of 5e+05 N at abductors is beyond any force a femur carries (at most 1e+05 N): "
     "are the units N?"),
    ({"abductors": [0, 0, 1]}, None, "load case 'c' has no hip contact force"),
    ({"hip_contact": [0, 0, -1]}, 0, "load case 'c': cycles per day must be positive, got 0"),
    ({"hip_contact": [0, 0, -1]}, -2.0, "load case 'c': cycles per day must be positive, got -2.0"),
    ({"hip_contact": [0, 0, -1]}, float("inf"), "load case 'c': cycles per day must be positive, got inf"),
    ({"hip_contact": [0, 0, -1]}, float("nan"), "load case 'c': cycles per day must be positive, got nan"),
])
def test_load_case_refuses_bad_forces(forces, cycles, message):
    with pytest.raises(ParameterError) as err:
        lc.LoadCase("c", forces, cycles=cycles)
    assert str(err.value) == message


def test_load_case_by_hand():
    c = lc.LoadCase("c", {"hip_contact": [0, 0, -100000], "abductors": (3.0, -2.0, 5.0)}, "src", 1e-9)
    assert c.hip_contact.dtype == float and c.hip_contact.tolist() == [0.0, 0.0, -100000.0]  # 1e5 N: accepted
    assert c.total().tolist() == [3.0, -2.0, -99995.0]
    assert c.to_dict() == {"name": "c", "source": "src", "cycles": 1e-9,
                           "forces_N": {"hip_contact": [0.0, 0.0, -100000.0], "abductors": [3.0, -2.0, 5.0]},
                           "percent_bw": {}, "total_N": [3.0, -2.0, -99995.0]}
    assert lc.LoadCase("d", {"hip_contact": [0, 0, 1]}).cycles is None
    assert lc.LoadCase("d", {"hip_contact": [0, 0, 1]}).source == ""
    # percent_bw does not take part in equality
    assert lc.LoadCase("d", {"hip_contact": [0, 0, 1]}, percent_bw={"x": 1}) == lc.LoadCase("d", {"hip_contact": [0, 0, 1]})


def test_activities_by_hand():
    st = lc.activity("stance")
    assert st.name == "stance" and st.source == SOURCES["stance"] and st.cycles is None and st.percent_bw == {}
    assert {k: v.tolist() for k, v in st.forces.items()} == {
        "hip_contact": [-520.0, 0.0, -2445.0], "abductors": [428.0, 0.0, 1175.0], "iliotibial_band": [0.0, 0.0, -625.0]}
    assert lc.activity("stance", 700.0, cycles=3.0).cycles == 3.0
    assert lc.activity("walking", 1000.0).to_dict()["percent_bw"] == {
        k: [float(v) for v in pct] for k, pct in HELLER_2005["walking"].items()}
    # %BW times the body weight / 100: 1,000 N makes every number ten times its %BW
    w = lc.activity("walking", 1000.0, 2.0)
    assert w.source == SOURCES["walking"] and w.cycles == 2.0 and sorted(w.forces) == sorted(HELLER_2005["walking"])
    for site, pct in HELLER_2005["walking"].items():
        np.testing.assert_allclose(w.forces[site], 10.0 * np.array(pct), rtol=1e-15)
        assert w.percent_bw[site].tolist() == list(pct)
    # OrthoLoad (right femur, x lateral) into our left femur: x changes sign; 800 N: 8 × %BW
    s = lc.activity("sit_to_stand", 800)
    x, y, z = ORTHOLOAD_2016["sit_to_stand"]
    np.testing.assert_allclose(s.forces["hip_contact"], [-8 * x, 8 * y, 8 * z], rtol=1e-15)
    assert list(s.forces) == ["hip_contact"] and s.percent_bw["hip_contact"].tolist() == [-x, y, z]
    d = lc.activity("stairs")
    for site, pct in HELLER_2005["stairs"].items():
        np.testing.assert_allclose(d.forces[site], np.array(pct) * BODY_WEIGHT / 100.0, rtol=1e-15)
    with pytest.raises(ParameterError) as err:
        lc.activity("running")
    assert str(err.value) == "unknown activity 'running'; choose from stance, walking, stairs, sit_to_stand"
    with pytest.raises(ParameterError, match="^body weight must be a force in N, got True$"):
        lc.activity("walking", True)


def test_default_body_weight_by_hand():
    """|(-520, 0, -2445)| / |(73.6, -15.0, -248.8)| × 100 = 2499.69 / 259.90 × 100 = 961.8 N."""
    assert BODY_WEIGHT == pytest.approx(np.hypot(520, 2445) / np.sqrt(73.6**2 + 15**2 + 248.8**2) * 100, rel=1e-12)
    assert BODY_WEIGHT == pytest.approx(961.8, abs=0.1)


@pytest.mark.parametrize("bw, message", [
    (True, "body weight must be a force in N, got True"),
    (np.True_, "body weight must be a force in N, got np.True_"),
    ("800", "body weight must be a force in N, got '800'"),
    (None, "body weight must be a force in N, got None"),
    (float("nan"), "body weight must be a positive force in N, got nan"),
    (float("inf"), "body weight must be a positive force in N, got inf"),
    (0, "body weight must be a positive force in N, got 0"),
    (-700.0, "body weight must be a positive force in N, got -700.0"),
    (80, "body weight 80 N is not a person's weight (in kg? 80 kg is 785 N): give it in N, between 100 and 5000 N "
         "(the paper's patient: 962 N)"),
    (10.2, "body weight 10.2 N is not a person's weight (in kg? 10.2 kg is 100 N): give it in N, between 100 and "
           "5000 N (the paper's patient: 962 N)"),
    (10.0, "body weight 10 N is not a person's weight: give it in N, between 100 and 5000 N (the paper's patient: "
           "962 N)"),
    (99.99, "body weight 99.99 N is not a person's weight (in kg? 99.99 kg is 981 N): give it in N, between 100 and "
            "5000 N (the paper's patient: 962 N)"),
    (0.5, "body weight 0.5 N is not a person's weight: give it in N, between 100 and 5000 N (the paper's patient: "
          "962 N)"),
    (100 / 9.81, "body weight 10.1937 N is not a person's weight (in kg? 10.1937 kg is 100 N): give it in N, between "
                 "100 and 5000 N (the paper's patient: 962 N)"),
    (5000.5, "body weight 5000.5 N is not a person's weight: give it in N, between 100 and 5000 N (the paper's "
             "patient: 962 N)"),
])
def test_body_weight_is_checked(bw, message):
    """lo / 9.81 = 10.19 kg: a weight from there up to 100 is read as kilograms in the hint."""
    with pytest.raises(ParameterError) as err:
        lc.check_body_weight(bw)
    assert str(err.value) == message


def test_body_weight_limits_and_types():
    assert lc.check_body_weight(100) == 100.0 and type(lc.check_body_weight(100)) is float
    assert lc.check_body_weight(5000.0) == 5000.0
    assert lc.check_body_weight(np.int64(700)) == 700.0 and lc.check_body_weight(np.float32(650.0)) == 650.0
    assert lc.BODY_WEIGHT_RANGE == (100.0, 5000.0) and lc.MAX_SITE_FORCE == 1e5


def test_is_paper_stance():
    st = lc.activity("stance")
    assert lc.is_paper_stance(st) and lc.is_paper_stance(lc.LoadCase("x", dict(st.forces), cycles=5.0))
    assert not lc.is_paper_stance(lc.activity("walking"))
    more = dict(st.forces, vastus_lateralis=np.zeros(3))
    assert not lc.is_paper_stance(lc.LoadCase("x", more))
    other = dict(st.forces, abductors=np.array([428.0, 0.0, 1175.5]))
    assert not lc.is_paper_stance(lc.LoadCase("x", other))
    fewer = {k: v for k, v in st.forces.items() if k != "iliotibial_band"}
    assert not lc.is_paper_stance(lc.LoadCase("x", fewer))


def test_parse_activities_by_hand():
    cases = lc.parse_activities(" stance, walking ,,", 1000.0, {"walking": 4.0})
    assert [c.name for c in cases] == ["stance", "walking"] and [c.cycles for c in cases] == [None, 4.0]
    np.testing.assert_allclose(cases[1].hip_contact, 10.0 * np.array(HELLER_2005["walking"]["hip_contact"]))
    assert [c.name for c in lc.parse_activities("stairs")] == ["stairs"]
    np.testing.assert_allclose(lc.parse_activities("stairs")[0].hip_contact,
                               np.array(HELLER_2005["stairs"]["hip_contact"]) * BODY_WEIGHT / 100.0)
    for text in ("", " , ", None.__class__.__name__ and ","):
        with pytest.raises(ParameterError) as err:
            lc.parse_activities(text)
        assert str(err.value) == "no activity named; choose from stance, walking, stairs, sit_to_stand"
    with pytest.raises(ParameterError) as err:
        lc.parse_activities("stance,walking, stance")
    assert str(err.value) == "an activity is named twice in 'stance,walking, stance'"
    with pytest.raises(ParameterError) as err:
        lc.parse_activities("stance", cycles={"walking": 1.0, "stairs": 2.0})
    assert str(err.value) == "cycles given for stairs, walking, which is not among the loads"


def test_describe_by_hand():
    lines = lc.describe().split("\n")
    assert len(lines) == 4
    # |(-520, 0, -2445)| = 2499.7 N, printed to the newton in a field of 6
    assert lines[0] == f"stance        hip contact   2500 N  ({SOURCES['stance']})"
    bw = BODY_WEIGHT / 100.0
    for line, name, pct in ((lines[1], "walking", HELLER_2005["walking"]["hip_contact"]),
                            (lines[2], "stairs", HELLER_2005["stairs"]["hip_contact"])):
        size = bw * np.sqrt(sum(v * v for v in pct))
        assert line == f"{name:<13} hip contact {round(size):6d} N  ({SOURCES[name]})"
    assert lines[3].startswith("sit_to_stand  hip contact ")


# ------------------------------------------------------------------ loadcases.py: placement
def test_pick_ties_go_to_the_lower_id():
    """Scores closer than TIE_MM = 1e-6 mm are tied: 1.0 and 1.0 + 1e-7 round alike, 1.0 + 2e-6 not."""
    assert lc._pick([5, 3, 9, 1], [2.0, 1.0, 1.0 + 1e-7, 0.5]).tolist() == [1]
    assert lc._pick([5, 3, 9, 1], [2.0, 1.0 + 1e-7, 1.0, 0.5], 3).tolist() == [1, 3, 9]
    assert lc._pick([9, 3], [1.0, 1.0 + 1e-7], 2).tolist() == [3, 9]
    assert lc._pick([9, 3], [1.0, 1.0 + 2e-6], 2).tolist() == [9, 3]
    assert lc._pick(np.array([4, 2]), [-3.0, -1.0]).tolist() == [4]
    assert lc.TIE_MM == 1e-6 and lc.POINT_CONTACT_NODES == 7 and lc.CONTACT_HALF_ANGLE == 60.0


def test_shell_node_areas_by_hand():
    """Two triangles of 6 mm² on the rectangle (0..2) × (0..6): a third of each at its nodes."""
    nodes = np.array([[0, 0, 0], [2, 0, 0], [0, 6, 0], [2, 6, 0], [9, 9, 9.0]])
    shells = np.array([[0, 1, 2], [1, 3, 2]])
    assert lc._shell_node_areas(nodes, shells, 5).tolist() == pytest.approx([2.0, 4.0, 4.0, 2.0, 0.0])
    assert lc._shell_node_areas(nodes, shells, 6).shape == (6,)


HEAD = np.array([1.0, 2.0, 3.0])


def cap_model(fixed=()):
    """A 10 × 10 mm patch of 8 triangles (3 × 3 nodes at x, y = -5, 0, 5) 10 mm above the head centre
    HEAD, head radius 10; nodes 0 and 1 are off the surface. With each quad split along its
    (i, j)-(i+1, j+1) diagonal, a node's area (a third of its triangles, 12.5 mm² each): centre
    6 triangles, 25 mm²; edge midpoints 3, 12.5 mm²; corners (-5, -5) and (5, 5) 2, 25/3 mm²;
    corners (5, -5) and (-5, 5) 1, 25/6 mm². Node number 2 + 3 i + j for x = -5 + 5 i, y = -5 + 5 j."""
    xs = np.array([-5.0, 0.0, 5.0])
    grid = np.array([[x, y, 10.0] for x in xs for y in xs]) + HEAD
    nodes = np.vstack([[[50.0, 50, 50], [-50.0, -50, -50]], grid])
    k = lambda i, j: 2 + 3 * i + j  # noqa: E731
    shells = np.array([t for i in range(2) for j in range(2)
                       for t in ([k(i, j), k(i + 1, j), k(i + 1, j + 1)], [k(i, j), k(i + 1, j + 1), k(i, j + 1)])])
    lm = {"head_centre": HEAD, "head_radius": 10.0}
    return SimpleNamespace(nodes=nodes, shells=shells, landmarks=lm, fixed=np.asarray(fixed, int))


AREA = {2: 25 / 3, 3: 12.5, 4: 25 / 6, 5: 12.5, 6: 25.0, 7: 12.5, 8: 25 / 6, 9: 12.5, 10: 25 / 3}


def test_point_contact_by_hand():
    """Force (0, 0, -700) N: it comes from +z. Only the centre node is within 15° of the pole
    (the edge nodes are at atan(5/10) = 26.6°): depth 10, target the centre. Its 7 nearest: itself,
    the four edge nodes (5 mm), then two of the four corners (7.07 mm, tied): the lower numbers 2, 4."""
    m = cap_model()
    ids, f = lc.head_contact(m, [0, 0, -700.0])
    assert ids.tolist() == [6, 3, 5, 7, 9, 2, 4]
    np.testing.assert_allclose(f, np.tile([0, 0, -100.0], (7, 1)))
    # the head centre defaults to the origin: the patch is then (1, 2, 13) mm away, its nodes
    # 11.6-15.5 mm out and 9°-33° off the pole; none inside 1.3 r and 15°: target 10 (0, 0, 1),
    # the nearest the centre node (1, 2, 3) away (its 7 the centre, 2 edges, ... as listed)
    m.landmarks = {"head_radius": 10.0}
    ids0, _ = lc.head_contact(m, [0, 0, -700.0])
    p = m.nodes[2:]
    d = np.linalg.norm(p - [0, 0, 10.0], axis=1)
    assert ids0.tolist() == (2 + np.lexsort((np.arange(9), np.round(d / 1e-6))))[:7].tolist()


def test_point_contact_places_table1_like_loads():
    """The Table 1 surface of test_apply_loads_by_hand about a head centre at HEAD, as shell nodes:
    the same seven nodes, nearest first, ties (the 5° ring) to the lower number; the force
    given, 2 × Table 1's joint force, in seven equal parts."""
    nodes, surface, lm = table1_surface()
    shells = np.array([[2, 3, 4], [5, 6, 7], [8, 9, 10], [11, 12, 13], [14, 15, 2]])
    m = SimpleNamespace(nodes=nodes + HEAD, shells=shells, landmarks={"head_centre": HEAD, "head_radius": 20.0})
    ids, f = lc.head_contact(m, 2 * JCF)
    assert ids.tolist() == [2, 3, 4, 5, 6, 7, 8]
    np.testing.assert_allclose(f, np.tile(2 * JCF / 7, (7, 1)), rtol=1e-12)


def test_distributed_contact_by_hand():
    """Cosine law: share ∝ node area × cos(angle from the pole), cos = 10 / distance: centre 1,
    edges 10/√125, corners 10/√150; every node within 60° and 1.3 r = 13 mm (corners 12.2 mm)."""
    m = cap_model()
    f = np.array([0, 0, -900.0])
    ids, forces = lc.head_contact(m, f, "distributed")
    assert ids.tolist() == list(range(2, 11))
    cos = {i: 10 / np.sqrt(100 + 25 * ((i - 2) // 3 - 1) ** 2 + 25 * ((i - 2) % 3 - 1) ** 2) for i in AREA}
    w = np.array([AREA[i] * cos[i] for i in range(2, 11)])
    np.testing.assert_allclose(forces, np.outer(w / w.sum(), f), rtol=1e-12)
    np.testing.assert_allclose(forces.sum(axis=0), f, rtol=1e-12)
    # within 30° (cos 30° = 0.866): the corners (cos 0.816) drop out, the edges (0.894) stay
    ids30, f30 = lc.head_contact(m, f, "distributed", 30.0)
    assert ids30.tolist() == [3, 5, 6, 7, 9]
    w30 = np.array([AREA[i] * cos[i] for i in (3, 5, 6, 7, 9)])
    np.testing.assert_allclose(f30, np.outer(w30 / w30.sum(), f), rtol=1e-12)
    # within 20°: the centre alone
    with pytest.raises(FemurbookError) as err:
        lc.head_contact(m, f, "distributed", 20.0)
    assert str(err.value) == "fewer than 3 head surface nodes face the hip contact force: check the landmarks"
    for bad in (0.0, 90.0, -5.0):
        with pytest.raises(ParameterError) as err:
            lc.head_contact(m, f, "distributed", bad)
        assert str(err.value) == f"the contact half-angle must lie between 0 and 90 degrees, got {bad!r}"
    with pytest.raises(ParameterError) as err:
        lc.head_contact(m, f, "spread")
    assert str(err.value) == "contact must be 'point' or 'distributed', got 'spread'"
    # a cap of exactly three nodes (one triangle: centre and two edge nodes, 12.5/3 mm² each) is enough
    three = SimpleNamespace(nodes=m.nodes, shells=np.array([[6, 3, 5]]), landmarks=m.landmarks)
    ids3, f3 = lc.head_contact(three, f, "distributed")
    w3 = np.array([cos[3], cos[5], cos[6]])
    assert ids3.tolist() == [3, 5, 6]
    np.testing.assert_allclose(f3, np.outer(w3 / w3.sum(), f), rtol=1e-12)
    # a half-angle of 0.5°: a valid cone, but only the centre node inside it
    with pytest.raises(FemurbookError, match="^fewer than 3 head surface nodes"):
        lc.head_contact(m, f, "distributed", 0.5)
    # a head 10 % smaller: 1.3 r = 11.7 mm leaves the corners (12.2 mm) out
    m.landmarks = {"head_centre": HEAD, "head_radius": 9.0}
    assert lc.head_contact(m, f, "distributed")[0].tolist() == [3, 5, 6, 7, 9]


def shaft_model():
    """Surface nodes about a shaft point (0, 0, -100), the greater trochanter's lateral point at z = -50:
    the vasti band is -100 < z < -90. Node 0: z = -90 (band edge, out), 1: z = -100 (edge, out),
    2: (-8, 0, -95), 3: (5, -5, -95): x - y = 10, the most posteromedial, 4: (6, 2, -99):
    x - y = 4 (its x - z, 105, is the largest: z plays no part), 5: (-9, 0, -89) more lateral but
    above the band, 6: an interior node (no shell), 7: (-8.5, 0, -90.5), the most lateral, just
    inside the band's upper edge."""
    nodes = np.array([[-20.0, 0, -90], [-20.0, 0, -100], [-8.0, 0, -95], [5.0, -5, -95], [6.0, 2, -99],
                      [-9.0, 0, -89], [-30.0, 0, -95], [-8.5, 0, -90.5]])
    shells = np.array([[0, 1, 2], [3, 4, 5], [2, 3, 7]])
    lm = {"greater_trochanter_lateral": [-30.0, 0.0, -50.0], "shaft_point": [0.0, 0.0, -100.0]}
    return SimpleNamespace(nodes=nodes, shells=shells, landmarks=lm, load_groups={"abductors": [4], "iliotibial_band": [5]})


def test_site_nodes_by_hand():
    m = shaft_model()
    assert lc.site_nodes(m, "vastus_lateralis").tolist() == [7]
    assert lc.site_nodes(m, "vastus_medialis").tolist() == [3]
    assert lc.site_nodes(m, "abductors").tolist() == [4]
    for site in ("iliotibial_band", "tensor_fasciae_latae_proximal", "tensor_fasciae_latae_distal"):
        assert lc.site_nodes(m, site).tolist() == [5]
    bare = SimpleNamespace(nodes=m.nodes, shells=m.shells, landmarks=m.landmarks)   # no load groups: the vasti need none
    assert lc.site_nodes(bare, "vastus_medialis").tolist() == [3]
    m.landmarks["shaft_point"] = [-10.0, 0.0, -100.0]   # x - y about x = -10: node 3 still the largest
    assert lc.site_nodes(m, "vastus_medialis").tolist() == [3]
    m.landmarks["greater_trochanter_lateral"] = [0.0, 0.0, 0.0]   # band -50..-40: empty
    with pytest.raises(FemurbookError) as err:
        lc.site_nodes(m, "vastus_medialis")
    assert str(err.value) == "no surface nodes on the proximal shaft for the vastus medialis"
    with pytest.raises(ParameterError) as err:
        lc.site_nodes(m, "gluteus")
    assert str(err.value) == f"unknown site 'gluteus'; sites are {SITES_TEXT}"


def test_place_sums_the_sites_per_node():
    """Hip contact on the cap (7 nodes, 100 N each down), abductors (node 4) 30 N up and the
    tensor fasciae latae on the iliotibial group (nodes 10 and 8), half each: (1, 0, 0) + (0, 2, 0) N."""
    cap = cap_model()
    m = SimpleNamespace(nodes=cap.nodes, shells=cap.shells, landmarks=cap.landmarks,
                        load_groups={"abductors": [4], "iliotibial_band": [10, 8]})
    case = lc.LoadCase("c", {"hip_contact": [0, 0, -700.0], "abductors": [0, 0, 30.0],
                             "tensor_fasciae_latae_proximal": [1.0, 0, 0], "tensor_fasciae_latae_distal": [0, 2.0, 0]})
    ids, f = lc.place(m, case)
    assert ids.tolist() == [2, 3, 4, 5, 6, 7, 8, 9, 10]
    want = {2: [0, 0, -100], 3: [0, 0, -100], 4: [0, 0, -70], 5: [0, 0, -100], 6: [0, 0, -100], 7: [0, 0, -100],
            8: [0.5, 1, 0], 9: [0, 0, -100], 10: [0.5, 1, 0]}
    np.testing.assert_allclose(f, [want[i] for i in ids.tolist()])
    ids_d, f_d = lc.place(m, case, "distributed", 30.0)
    assert ids_d.tolist() == [3, 4, 5, 6, 7, 8, 9, 10] and f_d.sum(axis=0) == pytest.approx([1.0, 2.0, -670.0])


# ------------------------------------------------------------------ loadcases.py: free supports
def knee_model():
    """Four condyle nodes at the corners of a 20 × 10 mm rectangle about z = -400 (nodes 0-3, on
    shells), a fixed node off the surface (4), and the head's top (5, z = 10)."""
    nodes = np.array([[10.0, 5, -400], [-10.0, 5, -402], [-10.0, -5, -401], [10.0, -5, -399],
                      [0.0, 0, -405], [0.0, 0, 10.0], [3.0, 0, 0]])
    shells = np.array([[0, 1, 2], [0, 2, 3], [3, 5, 6]])
    return SimpleNamespace(nodes=nodes, shells=shells, fixed=np.array([0, 1, 2, 3, 4]), landmarks={})


def test_knee_load_balances_by_hand():
    m = knee_model()
    assert lc.knee_nodes(m).tolist() == [0, 1, 2, 3]
    load_ids, F = np.array([5, 6]), np.array([[0.0, 0, -1000], [100.0, 50.0, 0]])
    kn, kf = lc.knee_load(m, load_ids, F)
    assert kn.tolist() == [0, 1, 2, 3]
    # equilibrium: Σf = -ΣF = (-100, -50, 1000); about the condyles' centroid (0, 0, -400),
    # Σ r × f = -Σ (P - c) × F
    c = np.array([0.0, 0, -400.5])
    np.testing.assert_allclose(kf.sum(axis=0), [-100.0, -50.0, 1000.0], rtol=1e-12)
    M = np.cross(m.nodes[load_ids] - c, F).sum(axis=0)
    np.testing.assert_allclose(np.cross(m.nodes[kn] - c, kf).sum(axis=0), -M, atol=1e-9 * np.abs(M).max())
    # a load through the centroid along z has no moment: every node takes a quarter
    m.nodes[4] = [0.0, 0.0, -405.0]
    kn2, kf2 = lc.knee_load(m, [4], [[0.0, 0.0, -400.0]], nodes=[0, 1, 2, 3])
    np.testing.assert_allclose(kf2, np.tile([0.0, 0.0, 100.0], (4, 1)), atol=1e-9)
    # condyle nodes given: those three only, and still in balance
    kn3, kf3 = lc.knee_load(m, load_ids, F, nodes=[0, 1, 3])
    assert kn3.tolist() == [0, 1, 3]
    np.testing.assert_allclose(kf3.sum(axis=0), [-100.0, -50.0, 1000.0], rtol=1e-12)


def test_321_supports_by_hand():
    """Condyles 0-3: medial (x above their mean 0) 0 and 3, the most distal of them 0 (z = -400
    against -399); lateral 1 and 2, the most distal 1 (z = -402); the top node 5 (z = 10)."""
    assert lc.supports_321(knee_model()) == [(0, "x y z"), (1, "y z"), (5, "y")]


def test_structure_and_case_loads():
    from femurbook.fe.structure import Structure  # noqa: F401

    m = knee_model()
    m.bars = np.array([[0, 5], [1, 5], [2, 6], [3, 6], [4, 5]])
    m.bar_area, m.bar_radius, m.E, m.nu = np.full(5, 2.0), np.full(5, 0.8), 18000.0, 0.3
    m.shell_thickness = np.full(3, 1.0)
    for bad, kw, msg in (("x", dict(supports="x"), "supports must be 'fixed' or 'free', got 'x'"),
                         ("y", dict(trabeculae="y"), "trabeculae must be 'bars' or 'beams', got 'y'")):
        with pytest.raises(ParameterError) as err:
            lc.structure(m, **kw)
        assert str(err.value) == msg
    s = lc.structure(m)
    assert s.bars.tolist() == m.bars.tolist() and s.bar_area.tolist() == [2.0] * 5 and s.bar_E.tolist() == [18000.0] * 5
    assert s.shells.tolist() == m.shells.tolist() and s.shell_E.tolist() == [18000.0] * 3
    assert s.shell_nu.tolist() == [0.3] * 3 and s.shell_thickness.tolist() == [1.0] * 3
    assert np.all(s._fixed[:5]) and not s._fixed[5:].any()          # the five fixed nodes, all six dofs
    free = lc.structure(m, supports="free")
    assert free._fixed[0, :3].all() and not free._fixed[0, 3:].any()   # 3-2-1: node 0 in x y z
    assert free._fixed[1].tolist() == [False, True, True, False, False, False]
    assert free._fixed[5].tolist() == [False, True, False, False, False, False] and free._fixed.sum() == 6
    b = lc.structure(m, trabeculae="beams")
    assert b.beams.tolist() == m.bars.tolist() and b.beam_radius.tolist() == [0.8] * 5 and len(b.bars) == 0
    assert b.beam_E.tolist() == [18000.0] * 5 and b.beam_nu.tolist() == [0.3] * 5
    m.E, m.nu = 9000.0, 0.25
    e = lc.structure(m, membrane="opt")
    assert e.bar_E.tolist() == [9000.0] * 5 and e.shell_E.tolist() == [9000.0] * 3 and e.shell_nu.tolist() == [0.25] * 3
    eb = lc.structure(m, trabeculae="beams")
    assert eb.beam_E.tolist() == [9000.0] * 5 and eb.beam_nu.tolist() == [0.25] * 5
    assert lc.structure(m, membrane="cst").membrane != lc.structure(m).membrane
    m.E, m.nu = 18000.0, 0.3
    m.load_groups = {"abductors": [6], "iliotibial_band": [6]}
    m.shells = np.vstack([m.shells, [4, 5, 6]])   # 7 surface nodes: the point contact takes 7 × 10 N
    m.landmarks = {"head_centre": [0.0, 0, 0], "head_radius": 10.0}
    case = lc.LoadCase("c", {"hip_contact": [0, 0, -70.0], "abductors": [7.0, 0, 0]})
    out = lc.case_loads(m, [case, case])
    assert out.shape == (2, 7, 6) and np.all(out[:, :, 3:] == 0)
    np.testing.assert_allclose(out[0].sum(axis=0)[:3], [7.0, 0, -70.0])
    ids, f = lc.place(m, case)
    np.testing.assert_array_equal(out[1, ids, :3], f)
    assert np.all(np.delete(out[1, :, :3], ids, axis=0) == 0)
    free = lc.case_loads(m, [case], supports="free")
    np.testing.assert_allclose(free[0].sum(axis=0)[:3], 0.0, atol=1e-9)   # the knee load balances it
