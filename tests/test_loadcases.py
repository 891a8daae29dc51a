"""Load cases beyond the paper: source conversions, placement, distributed contact, free supports,
one factorisation for several cases, the multi-case stimulus and `femurbook run --loads`."""
import json

import numpy as np
import pytest

from femurbook.femur import model as femur
from femurbook.femur import loadcases as lc
from femurbook.fe import solve as fsolve
from femurbook.method.adaptation import CheckpointError, adapt
from femurbook.cli import main
from femurbook.pipeline.run import run_femur
from femurbook.errors import FemurbookError, ParameterError
from femurbook.method.mechanostat import PAPER, bar_area

EDGE = 12.0  # mm: the coarse femur of the shared `model` fixture (tests/conftest.py)


# ------------------------------------------------------------------ sources and frames
def test_orthoload_conversion_keeps_magnitude_and_mirrors_the_lateral_component():
    src = np.array(lc.ORTHOLOAD_2016["sit_to_stand"])  # %BW, right femur, x lateral
    case = lc.activity("sit_to_stand", body_weight=800.0)
    f = case.hip_contact
    assert np.linalg.norm(f) == pytest.approx(np.linalg.norm(src) * 8.0, rel=1e-14)
    # direction: lateral (our -x) share, posterior share and inclination as in the source
    assert -f[0] / np.linalg.norm(f) == pytest.approx(src[0] / np.linalg.norm(src), rel=1e-14)
    assert f[1] / f[2] == pytest.approx(src[1] / src[2], rel=1e-14)
    frontal = np.degrees(np.arctan2(-f[0], -f[2]))  # from the shaft axis towards lateral
    assert frontal == pytest.approx(np.degrees(np.arctan2(86.1, 194.5)), abs=1e-12)
    assert f[0] < 0 < -f[2]  # pushes the head laterally and distally, as the paper's Table 1 does
    assert np.sign(f[0]) == np.sign(lc.TABLE1["joint_contact"][0])


def test_heller_hip_contact_is_bergmann_2001_average_patient():
    # Bergmann et al. 2001 (abstract): 238 %BW walking at about 4 km/h, 251 %BW upstairs
    for name, published in (("walking", 238.0), ("stairs", 251.0)):
        pct = np.linalg.norm(lc.HELLER_2005[name]["hip_contact"])
        assert pct == pytest.approx(published, rel=2.5e-3)
        case = lc.activity(name, body_weight=700.0)
        assert np.linalg.norm(case.hip_contact) == pytest.approx(7.0 * pct, rel=1e-14)


def test_heller_walking_equals_an_independent_transcription():
    # Heller et al. 2005, level walking, %BW, as transcribed independently in SAMforFEM (S. Bonaretti,
    # University of Bern), src/FemForce.cxx, FemForce::WalkingFromFemulLenght
    transcription = {"hip_contact": (-54.0, -32.8, -229.2), "abductors": (58.0, 4.3, 86.5),
                     "tensor_fasciae_latae_proximal": (7.2, 11.6, 13.2),
                     "tensor_fasciae_latae_distal": (-0.5, -0.7, -19.0), "vastus_lateralis": (-0.9, 18.5, -92.9)}
    assert lc.HELLER_2005["walking"] == transcription


def test_every_number_has_a_source_verdict():
    check = lc.SOURCE_CHECK
    used = {("stance", lc.TABLE1_SITES[g]) for g in lc.TABLE1} | {(a, s) for a in lc.HELLER_2005 for s in lc.HELLER_2005[a]}
    used |= {(f"orthoload_{a}", "hip_contact") for a in lc.ORTHOLOAD_2016}
    assert set(check) == used
    assert {v for v, _ in check.values()} <= set(lc.VERDICTS)
    # what could not be checked is said so, in the data and in the sources the runs record
    for s in lc.HELLER_2005["stairs"]:
        if s != "hip_contact":
            assert check[("stairs", s)][0] == ("one secondary source" if s.startswith("vastus") else "unverified")
    assert "unverified" in lc.SOURCES["stairs"] and "stored copy" in lc.SOURCES["sit_to_stand"]
    for name, published in lc.BERGMANN_2001_RESULTANT.items():
        assert np.linalg.norm(lc.HELLER_2005[name]["hip_contact"]) == pytest.approx(published, abs=0.5)


def _angle(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))


@pytest.mark.parametrize("name", lc.ACTIVITIES)
def test_hip_contact_direction_in_our_frame(name):
    """Every activity's hip contact, in our left-femur frame, pushes the head laterally (-x),
    posteriorly (-y) and distally (-z), as Bergmann, Graichen & Rohlmann (1993) describe the peak
    force; the paper's Table 1 has no y and y = 0 there."""
    f = lc.activity(name).hip_contact
    assert f[0] < 0 and f[1] <= 0 and f[2] < 0
    assert (f[1] == 0) == (name == "stance")


def test_orthoload_mirroring_against_table1():
    """The paper's Table 1 is Bergmann et al. 2001's walking peak in our frame. The OrthoLoad stance
    and walking peaks (right femur) mirrored into our left-femur frame point within 10 degrees of
    it, as does Heller's walking force (already in our frame); left unmirrored, the OrthoLoad ones
    would be more than 25 degrees off."""
    t1 = lc.TABLE1["joint_contact"]
    for name in ("stance", "walking"):
        src = lc.ORTHOLOAD_2016[name]
        assert _angle(lc.from_orthoload(src), t1) < 10.0
        assert _angle(src, t1) > 25.0
    assert _angle(lc.HELLER_2005["walking"]["hip_contact"], t1) < 10.0
    assert np.linalg.det(np.array([lc.from_orthoload(e) for e in np.eye(3)])) == -1.0  # a mirror


def test_default_body_weight_scales_orthoload_stance_to_table1():
    st = lc.ORTHOLOAD_2016["stance"]
    assert lc.BODY_WEIGHT / 100 * np.linalg.norm(st) == pytest.approx(np.linalg.norm(lc.TABLE1["joint_contact"]),
                                                                       rel=1e-14)
    assert tuple(lc.TABLE1["joint_contact"]) == (-520.0, 0.0, -2445.0)  # the paper's Table 1


def test_bad_activity_input_is_refused():
    with pytest.raises(ParameterError, match="unknown activity"):
        lc.activity("jogging")
    with pytest.raises(ParameterError, match="body weight"):
        lc.activity("walking", body_weight=-1)
    with pytest.raises(ParameterError, match="twice"):
        lc.parse_activities("walking,walking")
    with pytest.raises(ParameterError, match="not among"):
        lc.parse_activities("walking", cycles={"stairs": 3})
    with pytest.raises(ParameterError, match="unknown site"):
        lc.LoadCase("x", {"hip_contact": np.ones(3), "knee": np.ones(3)})


# ------------------------------------------------------------------ placement
def test_stance_is_the_paper_load_bit_for_bit(model):
    ids, f = lc.place(model, lc.activity("stance"))
    assert np.array_equal(ids, model.load_nodes) and np.array_equal(f, model.load_forces)


@pytest.mark.parametrize("contact", ["point", "distributed"])
def test_forces_sum_to_the_case_exactly(model, contact):
    scale = np.linalg.norm(lc.TABLE1["joint_contact"])
    for name in lc.ACTIVITIES:
        case = lc.activity(name)
        ids, f = lc.place(model, case, contact)
        assert len(np.unique(ids)) == len(ids)
        np.testing.assert_allclose(f.sum(axis=0), case.total(), rtol=0, atol=1e-12 * scale)
        hc_ids, hc = lc.head_contact(model, case.hip_contact, contact)
        np.testing.assert_allclose(hc.sum(axis=0), case.hip_contact, rtol=0, atol=1e-12 * scale)


def test_distributed_contact_follows_the_cosine_law_inside_the_cone(model):
    f = np.array(lc.TABLE1["joint_contact"])
    u = f / np.linalg.norm(f)
    ids, forces = lc.head_contact(model, f, "distributed")
    assert len(ids) > 2 * lc.POINT_CONTACT_NODES  # 16 nodes at edge 12 mm, about 100 at the paper scale
    p = model.nodes[ids]
    cos = -(p @ u) / np.linalg.norm(p, axis=1)
    assert cos.min() > np.cos(np.radians(lc.CONTACT_HALF_ANGLE))
    assert np.allclose(np.cross(forces, f), 0.0, atol=1e-9)  # parallel to the resultant
    area = lc._shell_node_areas(model.nodes, model.shells, len(model.nodes))[ids]
    pressure = np.linalg.norm(forces, axis=1) / area
    np.testing.assert_allclose(pressure / cos, (pressure / cos)[0], rtol=1e-12)
    # the point load sits in the same cap
    pid, _ = lc.head_contact(model, f, "point")
    assert np.all(np.isin(pid, ids))


def test_muscle_sites_are_anatomical(model):
    lm = model.landmarks
    sp = lm["shaft_point"]
    vl, vm = model.nodes[lc.site_nodes(model, "vastus_lateralis")[0]], model.nodes[lc.site_nodes(model, "vastus_medialis")[0]]
    assert vl[0] < sp[0] < vm[0]  # lateral and medial of the shaft axis
    assert vm[1] < sp[1]  # posterior
    for p in (vl, vm):
        assert lm["greater_trochanter_lateral"][2] - 50 < p[2] < lm["greater_trochanter_lateral"][2] - 40
    assert np.array_equal(lc.site_nodes(model, "abductors"), model.load_groups["abductors"])


# ------------------------------------------------------------------ free supports
@pytest.mark.parametrize("name", lc.ACTIVITIES)
def test_knee_load_balances_and_321_supports_carry_nothing(model, name):
    case = lc.activity(name)
    ids, f = lc.place(model, case)
    kn, kf = lc.knee_load(model, ids, f)
    P = np.vstack([model.nodes[ids], model.nodes[kn]])
    F = np.vstack([f, kf])
    jcf = np.linalg.norm(case.hip_contact)
    np.testing.assert_allclose(F.sum(axis=0), 0.0, atol=1e-10 * jcf)
    np.testing.assert_allclose(np.cross(P, F).sum(axis=0), 0.0, atol=1e-9 * jcf * 100)
    s = lc.structure(model, "free")
    r = s.solve_cases(lc.case_loads(model, [case], supports="free"))[0]
    reaction = np.abs(r.reactions[:, :3]).sum(axis=0)
    assert reaction.max() < 0.01 * jcf  # the bound: below 1 % of the hip contact force
    # with the paper's fixed condyles the supports carry the whole unbalanced load
    rf = lc.structure(model, "fixed").solve_cases(lc.case_loads(model, [case]))[0]
    np.testing.assert_allclose(rf.reactions[:, :3].sum(axis=0), -case.total(), rtol=1e-8,
                               atol=1e-8 * jcf)


def test_321_support_is_statically_determinate(model):
    sup = lc.supports_321(model)
    assert sum(len(d.split()) for _, d in sup) == 6 and len({n for n, _ in sup}) == 3
    with pytest.raises(ParameterError, match="supports"):
        lc.structure(model, "pinned")


# ------------------------------------------------------------------ one factor, several cases
def test_solve_spd_with_several_right_hand_sides_equals_separate_solves():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(40, 40))
    K = A @ A.T + 40 * np.eye(40)
    B = rng.normal(size=(40, 3))
    for backend in fsolve.available_backends():
        X = fsolve.solve_spd(K, B, backend)
        for j in range(3):
            np.testing.assert_allclose(X[:, j], np.linalg.solve(K, B[:, j]), rtol=1e-11, atol=1e-13)


def test_solve_cases_equals_separate_solves(model):
    cases = [lc.activity(n) for n in ("stance", "walking", "sit_to_stand")]
    L = lc.case_loads(model, cases)
    s = lc.structure(model, "fixed")
    rs = s.solve_cases(L)
    for r, loads in zip(rs, L):
        one = lc.structure(model, "fixed")
        ids = np.flatnonzero(np.any(loads != 0, axis=1))
        one.add_load(ids, loads[ids, :3])
        ref = one.solve()
        scale = np.abs(ref.displacement).max()
        np.testing.assert_allclose(r.displacement, ref.displacement, rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(r.bar_strain, ref.bar_strain, rtol=0, atol=1e-10 * np.abs(ref.bar_strain).max())
        assert r.residual < 1e-10
    # one case through solve_cases is the model's own solve, bit for bit
    assert np.array_equal(s.solve_cases(L[:1])[0].bar_strain, model.structure().solve().bar_strain)
    with pytest.raises(FemurbookError, match="loads must be"):
        s.solve_cases(np.zeros((2, 3, 6)))
    bad = L[:1].copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(FemurbookError, match="case 0"):
        s.solve_cases(bad)


# ------------------------------------------------------------------ stimulus
def test_combine_strains():
    e = np.array([[1e-3, -4e-3, 0.0], [-2e-3, 3e-3, 0.0]])
    np.testing.assert_array_equal(lc.combine_strains(e, "max"), [-2e-3, -4e-3, 0.0])
    d = lc.combine_strains(e, "daily", cycles=[1.0, 1.0])
    np.testing.assert_allclose(np.abs(d), ((np.abs(e[0]) ** 4 + np.abs(e[1]) ** 4) / 2) ** 0.25, rtol=1e-14)
    assert d[1] < 0  # the sign of the case contributing most
    np.testing.assert_allclose(lc.combine_strains(e[:1], "daily", cycles=[5000.0]), e[0], rtol=1e-14)
    # many more cycles of the weak case pull the stimulus towards it
    w = lc.combine_strains(e, "daily", cycles=[1e6, 1.0])
    assert abs(w[1]) < 4.0001e-3 and abs(w[1]) == pytest.approx(4e-3, rel=1e-3)
    with pytest.raises(ParameterError, match="cycles"):
        lc.combine_strains(e, "daily")
    with pytest.raises(ParameterError, match="stimulus"):
        lc.combine_strains(e, "mean")


def test_adapt_with_one_case_is_the_plain_run(model, tmp_path):
    p = PAPER.replace(max_iterations=3)
    plain = adapt(model.structure(), p, model.bar_radius, model.shell_thickness, progress=False)
    L = lc.case_loads(model, [lc.activity("stance")])
    multi = adapt(lc.structure(model), p, model.bar_radius, model.shell_thickness, progress=False, cases=L,
                  checkpoint=tmp_path / "c.npz")
    assert np.array_equal(plain.bar_sections, multi.bar_sections)
    assert np.array_equal(plain.shell_sections, multi.shell_sections)
    assert np.array_equal(plain.history["compliance_Nmm"], multi.history["compliance_Nmm"])
    # another set of cases is another run: its checkpoint is refused
    L2 = lc.case_loads(model, [lc.activity("walking")])
    with pytest.raises(CheckpointError, match="different model"):
        adapt(lc.structure(model), p, model.bar_radius, model.shell_thickness, progress=False, cases=L2,
              checkpoint=tmp_path / "c.npz", resume=True)
    with pytest.raises(ParameterError, match="cycles"):
        adapt(lc.structure(model), p, progress=False, cases=L2, stimulus="daily")


def test_two_cases_stimulus_is_the_larger_strain(model):
    p = PAPER.replace(max_iterations=1)
    cases = [lc.activity("stance"), lc.activity("walking")]
    L = lc.case_loads(model, cases)
    res = adapt(lc.structure(model), p, model.bar_radius, model.shell_thickness, progress=False, cases=L)
    s = lc.structure(model)
    s.set_bar_area(bar_area(res.bar_radius))
    s.set_shell_thickness(res.shell_thickness)
    rs = s.solve_cases(L)
    larger = np.maximum(np.abs(rs[0].bar_strain), np.abs(rs[1].bar_strain))
    np.testing.assert_allclose(np.abs(res.bar_strain), larger, rtol=1e-9, atol=1e-12 * larger.max())
    assert not np.allclose(np.abs(rs[0].bar_strain), larger)  # walking governs some bars, stance others
    assert not np.allclose(np.abs(rs[1].bar_strain), larger)


# ------------------------------------------------------------------ femurbook run
def test_run_records_the_cases(model, tmp_path, capsys):
    out = tmp_path / "run"
    summary = run_femur(out, model=model, max_iter=2, progress=False, make_figures=False, log=lambda *a: None,
                        loads="stance,walking", contact="distributed", supports="free")
    saved = json.loads((out / "summary.json").read_text())
    assert [c["name"] for c in saved["load_cases"]] == ["stance", "walking"]
    assert saved["contact"] == "distributed" and saved["supports"] == "free"
    assert saved["load_cases"][1]["forces_N"]["vastus_lateralis"] == pytest.approx(
        list(lc.activity("walking").forces["vastus_lateralis"]))
    assert summary["effective_bars"] > 0
    daily = run_femur(tmp_path / "daily", model=model, max_iter=1, progress=False, make_figures=False,
                      log=lambda *a: None, stimulus="daily",
                      loads=lc.parse_activities("walking,stairs", cycles={"walking": 6144.0, "stairs": 50.0}))
    assert daily["stimulus"] == "daily" and [c["cycles"] for c in daily["load_cases"]] == [6144.0, 50.0]
    assert main(["run", "--loads", "help"]) == 0
    assert "sit_to_stand" in capsys.readouterr().out
    assert main(["run", "--loads", "jogging", "--out", str(tmp_path / "x")]) == 2
    assert "unknown activity" in capsys.readouterr().err
    assert main(["run", "--loads", "walking", "--stimulus", "daily", "--out", str(tmp_path / "y")]) == 2
    assert "cycles" in capsys.readouterr().err


def test_thickness_around_axis_of_a_tube():
    from femurbook.results.measures import thickness_around_axis

    # a tube of radius 10 mm along z, thickness 1 mm on the medial (+x) half and 3 mm laterally
    th = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    z = np.linspace(0, 20, 5)
    nodes = np.array([[10 * np.cos(t), 10 * np.sin(t), zz] for zz in z for t in th])
    n = len(th)
    tri = []
    for j in range(len(z) - 1):
        for i in range(n):
            a, b, c, d = j * n + i, j * n + (i + 1) % n, (j + 1) * n + i, (j + 1) * n + (i + 1) % n
            tri += [[a, b, d], [a, d, c]]
    tri = np.array(tri)
    cen = nodes[tri].mean(axis=1)
    t = np.where(cen[:, 0] > 0, 1.0, 3.0)
    X = nodes[tri]
    areas = 0.5 * np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)
    r = thickness_around_axis(nodes, tri, t, areas, np.zeros(3), (0, 0, 1), 0, 20, sectors=4)
    # quarters from medial (+x) through anterior (+y): 1 mm on the medial half, 3 mm laterally
    np.testing.assert_allclose(r["thickness"], [1.0, 3.0, 3.0, 1.0], rtol=1e-12)
    np.testing.assert_allclose(r["area"], 2 * np.pi * 10 * 20 / 4 * np.sin(np.pi / 48) / (np.pi / 48), rtol=1e-12)
    assert r["ratio"] == pytest.approx(1.0 / 3.0, rel=1e-12)


@pytest.mark.parametrize("edge", [12.0, 9.0])
def test_placement_choices_are_far_from_their_thresholds(model, edge):
    """No node sits within round-off of a boundary that decides where a load goes."""
    m = model if edge == EDGE else femur.build_model(edge=edge)
    snodes = np.unique(m.shells)
    p = m.nodes[snodes]
    r = m.landmarks["head_radius"]
    dist = np.linalg.norm(p, axis=1)
    for name in lc.ACTIVITIES:
        f = lc.activity(name).hip_contact
        u = f / np.linalg.norm(f)
        cos = -(p @ u) / dist
        head = dist < 1.3 * r
        assert np.abs(dist / r - 1.3).min() > 1e-9
        for angle in (15.0, lc.CONTACT_HALF_ANGLE):
            assert np.abs(cos[head] - np.cos(np.radians(angle))).min() > 1e-9
        # the 7th and 8th nearest nodes to the point-load target are not tied
        cone = (cos > np.cos(np.radians(15))) & head
        target = -np.median(dist[cone]) * u
        d = np.sort(np.linalg.norm(p - target, axis=1))
        assert d[lc.POINT_CONTACT_NODES] - d[lc.POINT_CONTACT_NODES - 1] > 1e-6
    z0 = m.landmarks["greater_trochanter_lateral"][2]
    assert np.abs(p[:, 2] - (z0 - 40.0)).min() > 1e-9 and np.abs(p[:, 2] - (z0 - 50.0)).min() > 1e-9
