"""The graded exercises of chapters 8-11 and exercise 3.5: each solution by hand passes, a blank
answer is named, and each common mistake, made in the test, gets its sentence.

The references of the checks are held against hand calculations: the daily stimulus
900·((6000 + 50·2⁴)/6050)^¼ µε, the reactions −ΣF of Table 1, the cantilever's 4PL/(Eπr³), the
rigid motion u = θ × x, the bone beside an insert N/(Eεt) − E_sA_s/E, the bone's share
k_b/(k_b + k_s), sums of a Gruen-zone table, and the standardised coefficients of a balanced
two-factor design (its correlation coefficients). The cosine-law contact of exercise 8.2 is
written out in the test on a sphere of surface nodes. The studies of chapter 10 are tables made
up here, the zone table of chapter 11 too: the checks read the chapter's own table, whatever it
holds. One chapter, 9, is built and graded through nbgrader (slow).
"""
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("nbgrader")

from femurbook.pipeline.book import BOOK  # noqa: E402
from femurbook.pipeline.course import EXERCISES, AnswerError, check  # noqa: E402
from femurbook.pipeline.course.edition import source_notebook  # noqa: E402


def _message(key, ns):
    with pytest.raises(AnswerError) as err:
        check(key, ns)
    return str(err.value)


LATE = {"03-crane": ("3.1", "3.2", "3.3", "3.4", "3.5"), "08-loads-and-supports": ("8.1", "8.2", "8.3"), "09-beams": ("9.1", "9.2"),
        "10-many-femurs": ("10.1", "10.2", "10.3"), "11-hip-replacement": ("11.1", "11.2")}


@pytest.mark.parametrize("chapter", sorted(LATE))
def test_every_exercise_of_the_chapter_is_graded_with_two_points(chapter):
    import jupytext

    book = jupytext.read(str(BOOK / f"{chapter}.md"))
    stated = [c.source for c in book.cells if c.cell_type == "markdown" and "{admonition} Exercise" in c.source]
    keys = LATE[chapter]
    assert len(stated) == sum(s.count("{admonition} Exercise") for s in stated) == len(keys)
    nb = source_notebook(BOOK / f"{chapter}.md")
    meta = [c.metadata.get("nbgrader", {}) for c in nb.cells]
    graded = {m["grade_id"]: m["points"] for m in meta if m.get("grade") and m.get("points")}
    assert graded == {"ex" + k.replace(".", "_"): 2 for k in keys}
    answers = [c for c in nb.cells if "answer" in c.metadata.get("tags", [])]
    assert len(answers) == len(keys)
    for key, cell in zip(keys, answers):
        assert f"Exercise {key}," in cell.source
        for name in EXERCISES[key].names:            # each answer's name is stated in the exercise text
            assert any(f"`{name}" in s for s in stated), (key, name)


@pytest.mark.parametrize("key", [k for keys in LATE.values() for k in keys])
def test_blank_answer_scores_zero_with_a_sentence(key):
    """The student edition's namespace before an answer: the visible and the hidden test both fail, named."""
    for values in (False, True):
        with pytest.raises(AnswerError, match="is not defined"):
            check(key, {}, values=values)


# --- chapter 8 ----------------------------------------------------------------------------------

def _hand_8_1():
    daily = -900e-6 * ((6000 + 50 * 2**4) / 6050) ** 0.25      # Solution 8.1, walking's sign
    assert abs(daily + 927e-6) < 1e-6
    return dict(stimulus_max=1800e-6, stimulus_daily=daily, zone_max="apposition", zone_daily="resorption")


def test_8_1_hand_calculation_passes():
    check("8.1", _hand_8_1())


@pytest.mark.parametrize("change, words", [
    (dict(stimulus_max=1800.0), "`stimulus_max` is in µε"),
    (dict(stimulus_daily=927.3), "`stimulus_daily` is in µε"),
    (dict(stimulus_daily=-_hand_8_1()["stimulus_daily"]), "walking (compression)"),
    (dict(stimulus_max=-900e-6), "the walking strain"),
    (dict(stimulus_daily=(6000 * 900e-6 + 50 * 1800e-6) / 6050), "plain cycle-weighted mean (m = 1)"),
    (dict(stimulus_daily=-((50 * 900e-6**4 + 6000 * 1800e-6**4) / 6050) ** 0.25), "the chair rises 50"),
    (dict(zone_daily="lazy"), "is not the zone of 927 µε"),
    (dict(zone_max=3), "should be the name of a zone"),
])
def test_8_1_mistakes_get_their_sentence(change, words):
    ns = dict(_hand_8_1(), **change)
    assert words in _message("8.1", ns)


def _sphere(n=400, radius=20.0):
    """Surface nodes on a sphere (a Fibonacci lattice), its hull as shells: a femoral head alone."""
    from scipy.spatial import ConvexHull

    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5**0.5) * i
    nodes = radius * np.column_stack([np.sqrt(1 - z**2) * np.cos(phi), np.sqrt(1 - z**2) * np.sin(phi), z])
    return SimpleNamespace(nodes=nodes, shells=ConvexHull(nodes).simplices,
                           landmarks={"head_centre": np.zeros(3), "head_radius": radius})


def _hand_8_2(model):
    """The cosine law written out: nodes within the half-angle of the pole (−F), shares ∝ area/3 · cos."""
    F = np.array([-520.0, 0.0, -2445.0])                # Table 1's joint force
    x, t = model.nodes, model.shells
    area = 0.5 * np.linalg.norm(np.cross(x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]), axis=1)
    node_area = np.zeros(len(x))
    for k in range(3):
        np.add.at(node_area, t[:, k], area / 3)
    cos = x @ (-F / np.linalg.norm(F)) / np.linalg.norm(x, axis=1)
    counts, largest = [], []
    for angle in (20.0, 40.0, 60.0, 80.0):
        cap = cos > np.cos(np.radians(angle))
        w = node_area[cap] * cos[cap]
        counts.append(cap.sum())
        largest.append(np.linalg.norm(F) * w.max() / w.sum())
    return np.array(counts), np.array(largest)


def test_8_2_the_cosine_law_by_hand_passes_and_its_mistakes_are_named():
    from femurbook.femur.loadcases import BODY_WEIGHT

    model = _sphere()
    counts, largest = _hand_8_2(model)
    assert np.all(np.diff(counts) > 0) and np.all(np.diff(largest) < 0)      # Solution 8.2's trend
    check("8.2", dict(model=model, nodes_by_angle=counts, largest_by_angle=largest))
    right = dict(model=model, nodes_by_angle=counts, largest_by_angle=largest)
    assert "point contact, 7 nodes" in _message("8.2", dict(right, nodes_by_angle=np.full(4, 7)))
    assert "in body weights" in _message("8.2", dict(right, largest_by_angle=largest / BODY_WEIGHT))
    assert "in reverse" in _message("8.2", dict(right, largest_by_angle=largest[::-1]))
    component = largest * 2445.0 / np.hypot(520.0, 2445.0)           # the z component of the largest force
    assert "largest component" in _message("8.2", dict(right, largest_by_angle=component))
    assert "not the chapter's femur model" in _message("8.2", dict(nodes_by_angle=counts, largest_by_angle=largest))


def test_8_3_equilibrium_by_hand_passes_and_its_mistakes_are_named():
    # Table 1: joint (−520, 0, −2445), abductors (428, 0, 1175), iliotibial band (0, 0, −625) N
    carried = -np.array([-520.0 + 428.0, 0.0, -2445.0 + 1175.0 - 625.0])
    check("8.3", dict(reactions_no_knee=carried))
    assert "sign of the loads" in _message("8.3", dict(reactions_no_knee=-carried))
    assert "leave the knee load out" in _message("8.3", dict(reactions_no_knee=np.array([1e-9, 0.0, -2e-9])))
    assert "carry the muscle forces too" in _message("8.3", dict(reactions_no_knee=[520.0, 0.0, 2445.0]))
    assert "shape (3,)" in _message("8.3", dict(reactions_no_knee=np.zeros((3, 6))))


# --- chapter 9 ----------------------------------------------------------------------------------

E9, P9, L9, R9, TARGET = 18000.0, 0.01, 4.0, 0.1, 1250e-6


def _hand_9_1():
    return dict(strain_bar=0.0, strain_beam=4 * P9 * L9 / (E9 * np.pi * R9**3),
                r_needed=(4 * P9 * L9 / (E9 * np.pi * TARGET)) ** (1 / 3))


def test_9_1_hand_calculation_passes():
    check("9.1", _hand_9_1())


@pytest.mark.parametrize("change, words", [
    (dict(strain_beam=4 * P9 * L9 / (E9 * np.pi * R9**3) * 1e6), "`strain_beam` is in µε"),
    (dict(strain_beam=P9 * L9 * R9 / (E9 * np.pi * R9**4 / 2)), "not the polar πr⁴/2"),          # J for I
    (dict(r_needed=R9 * np.sqrt(4 * P9 * L9 / (E9 * np.pi * R9**3) / TARGET)), "take the cube root"),
    (dict(r_needed=2 * (4 * P9 * L9 / (E9 * np.pi * TARGET)) ** (1 / 3)), "is the diameter"),
    (dict(strain_bar=P9 / (E9 * np.pi * R9**2)), "P/(EA) is the strain of an axial load"),
])
def test_9_1_mistakes_get_their_sentence(change, words):
    assert words in _message("9.1", dict(_hand_9_1(), **change))


def _rotation(theta, xa, xb):
    return np.concatenate([np.cross(theta, xa), theta, np.cross(theta, xb), theta])


def test_9_2_the_rigid_rotation_passes_and_its_mistakes_are_named():
    check("9.2", dict(zero_modes=6, rigid_rotation=_rotation))    # 3 translations + 3 rotations
    shifted = lambda t, a, b: _rotation(t, a, b) + np.r_[1.0, 2, 3, 0, 0, 0, 1, 2, 3, 0, 0, 0] * 1e-3
    check("9.2", dict(zero_modes=6, rigid_rotation=shifted))       # a rotation about another point is rigid too
    assert "wrong way round" in _message("9.2", dict(zero_modes=6, rigid_rotation=lambda t, a, b: np.concatenate(
        [np.cross(a, t), t, np.cross(b, t), t])))
    assert "nodal rotations at zero" in _message("9.2", dict(zero_modes=6, rigid_rotation=lambda t, a, b: np.concatenate(
        [np.cross(t, a), np.zeros(3), np.cross(t, b), np.zeros(3)])))
    assert "node by node" in _message("9.2", dict(zero_modes=6, rigid_rotation=lambda t, a, b: np.concatenate(
        [np.cross(t, a), np.cross(t, b), t, t])))
    assert "three translations only" in _message("9.2", dict(zero_modes=3, rigid_rotation=_rotation))
    assert "never returns exact zeros" in _message("9.2", dict(zero_modes=0, rigid_rotation=_rotation))
    assert "should be a function" in _message("9.2", dict(zero_modes=6, rigid_rotation=np.zeros(12)))
    assert "raised ValueError" in _message("9.2", dict(zero_modes=6, rigid_rotation=lambda t, a, b: int("x")))


# --- chapter 10 ---------------------------------------------------------------------------------

def _study_10_1(lows=(900e-6, 1000e-6, 1100e-6)):
    return {"base": {"quick": True}, "factors": {"lazy_zone_low": list(lows)},
            "outputs": {"collect": ["effective_bars"]}}


def test_10_1_the_study_passes_and_its_mistakes_are_named():
    right = dict(study_lazy=_study_10_1(), runs_lazy=3, low_end_limit=1250e-6)   # a grid of one factor: 3 runs
    check("10.1", right)
    assert "in µε" in _message("10.1", dict(right, study_lazy=_study_10_1((900, 1000, 1100))))
    assert "`runs_lazy` is not" in _message("10.1", dict(right, runs_lazy=4))
    assert "the zone's high end" in _message("10.1", dict(right, low_end_limit=1500e-6))
    assert "`low_end_limit` is in µε" in _message("10.1", dict(right, low_end_limit=1250.0))
    assert "is refused by parse_study" in _message("10.1", dict(right, study_lazy=_study_10_1((900e-6, 1300e-6))))
    assert "should be a dict" in _message("10.1", dict(right, study_lazy="study.toml"))


def _rows():
    """A made-up table of the chapter's design: mode 1 at −2, 0, 2 SD × two target strains."""
    rows = []
    for i, (m, t) in enumerate((m, t) for m in (-2.0, 0.0, 2.0) for t in (1150e-6, 1350e-6)):
        rows.append({"state": "done", "mode_1": m, "target_strain": t,
                     "trabecular_volume_mm3": 5000.0 + 300.0 * m - 4e6 * (t - 1250e-6) + 20.0 * (-1) ** i * (i % 3),
                     "neck_shaft_angle": 127.0 + 2.5 * m})
    return rows


def test_10_2_correlations_of_the_balanced_design_pass_and_its_mistakes_are_named():
    rows = _rows()
    X = np.array([[r["mode_1"], r["target_strain"]] for r in rows])
    y = np.array([r["trabecular_volume_mm3"] for r in rows])
    # the factors of a full grid are uncorrelated, so each coefficient is the factor's correlation with y
    beta = np.array([np.corrcoef(X[:, j], y)[0, 1] for j in range(2)])
    check("10.2", dict(rows=rows, beta_by_hand=beta))
    assert "wrong order" in _message("10.2", dict(rows=rows, beta_by_hand=beta[::-1]))
    assert "divide the output by its SD too" in _message("10.2", dict(rows=rows, beta_by_hand=beta * y.std()))
    raw = np.linalg.lstsq(np.column_stack([X, np.ones(6)]), y, rcond=None)[0][:2]
    assert "raw columns" in _message("10.2", dict(rows=rows, beta_by_hand=raw))
    assert "not the chapter's study table" in _message("10.2", dict(beta_by_hand=beta))


def test_10_3_the_level_means_pass_and_their_mistakes_are_named():
    rows = _rows()
    lo = np.mean([r["trabecular_volume_mm3"] for r in rows[:2]])
    hi = np.mean([r["trabecular_volume_mm3"] for r in rows[4:]])
    right = dict(rows=rows, volume_change_pct=100 * (hi / lo - 1), larger_angle_level=2.0)    # 127 + 2.5·m
    check("10.3", right)
    assert "is a fraction" in _message("10.3", dict(right, volume_change_pct=hi / lo - 1))
    assert "from +2 SD to −2 SD" in _message("10.3", dict(right, volume_change_pct=100 * (lo / hi - 1)))
    assert "subtract 1" in _message("10.3", dict(right, volume_change_pct=100 * hi / lo))
    assert "larger mean neck_shaft_angle" in _message("10.3", dict(right, larger_angle_level=-2.0))


# --- chapter 11 ---------------------------------------------------------------------------------

A_BONE, A_STEM = np.pi * (14.0**2 - 8.0**2), np.pi * 6.0**2


def test_11_1_the_share_by_hand_passes_and_its_mistakes_are_named():
    e80 = (1 / 0.8 - 1) * 18000.0 * A_BONE / A_STEM          # Solution 11.1: k_s/k_b = 0.25
    assert 15000 < e80 < 20000
    check("11.1", dict(E_80=e80))
    assert "leaves the stem 80 %" in _message("11.1", dict(E_80=4 * 18000.0 * A_BONE / A_STEM))
    assert "in GPa" in _message("11.1", dict(E_80=e80 / 1000))
    assert "areas upside down" in _message("11.1", dict(E_80=0.25 * 18000.0 * A_STEM / A_BONE))
    assert "leaves out the areas" in _message("11.1", dict(E_80=0.25 * 18000.0))


def _table():
    """A made-up Gruen-zone table (mm³): every zone loses bone, the medial side starts with more."""
    t = {}
    for z, (ti, to, ci, co) in zip(range(1, 8), [(300, 200, 900, 700), (250, 230, 800, 760), (200, 190, 700, 690),
                                                (150, 160, 600, 620), (400, 380, 1400, 1300), (500, 420, 1600, 1500),
                                                (800, 500, 2500, 2000)]):
        t[z] = {"trabecular": {"intact": ti, "operated": to}, "cortical": {"intact": ci, "operated": co},
                "total": {"intact": ti + ci, "operated": to + co}}
    return t


def _hand_11_2():
    lat0, lat1 = 300 + 900 + 250 + 800 + 200 + 700, 200 + 700 + 230 + 760 + 190 + 690       # zones 1-3
    med0, med1 = 400 + 1400 + 500 + 1600 + 800 + 2500, 380 + 1300 + 420 + 1500 + 500 + 2000  # zones 5-7
    return dict(table=_table(), loss_lateral=lat0 - lat1, loss_medial=med0 - med1,
                change_lateral_pct=100 * (lat1 - lat0) / lat0, change_medial_pct=100 * (med1 - med0) / med0)


def test_11_2_the_sums_by_hand_pass():
    check("11.2", _hand_11_2())


@pytest.mark.parametrize("change, words", [
    (lambda h: dict(loss_lateral=-h["loss_lateral"]), "a loss is intact minus operated"),
    (lambda h: dict(change_medial_pct=-h["change_medial_pct"]), "negative for a loss"),
    (lambda h: dict(loss_lateral=h["loss_medial"], loss_medial=h["loss_lateral"]), "zones 1–3 are lateral"),
    (lambda h: dict(change_lateral_pct=h["change_medial_pct"]), "zones 1–3 are lateral"),
    (lambda h: dict(change_lateral_pct=h["change_lateral_pct"] / 100), "is a fraction"),
    (lambda h: dict(change_medial_pct=100 * -1100 / 6100), "divides by the operated bone"),
    (lambda h: dict(loss_medial=1700 - 1300), "add trabecular and cortical"),
])
def test_11_2_mistakes_get_their_sentence(change, words):
    h = _hand_11_2()
    assert words in _message("11.2", dict(h, **change(h)))


def test_11_2_without_the_chapter_s_table_is_named():
    h = _hand_11_2()
    del h["table"]
    assert "not the chapter's Gruen-zone table" in _message("11.2", h)


# --- chapter 3: exercise 3.5 --------------------------------------------------------------------

def test_3_5_the_pair_by_hand_passes_a_solve_and_its_mistakes_are_named():
    from femurbook import Structure

    E, N, K = 18000.0, 100.0, 40000.0
    area = N / (E * TARGET) - K / E                      # Solution 3.5: the insert takes away E_sA_s/E
    pair = Structure(np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 0.0]]))    # the bone 0-1, the insert 0-2-1
    pair.add_bars([[0, 1], [0, 2], [2, 1]], area=[E * area, K, K], E=1.0)
    pair.fix([0], "x y")
    pair.fix([1, 2], "y")
    pair.add_load([1], [N, 0.0])
    assert np.isclose(pair.solve().bar_strain[0], TARGET, rtol=1e-9)     # fully stressed at εt
    right = dict(area_left=area, stiffness_no_bone=N / TARGET)
    check("3.5", right)
    assert "adds the insert's area" in _message("3.5", dict(right, area_left=N / (E * TARGET) + K / E))
    assert "it is a stiffness in N" in _message("3.5", dict(right, area_left=N / (E * TARGET) - K))
    assert "is an area" in _message("3.5", dict(right, stiffness_no_bone=N / (TARGET * E)))
    assert "`area_left` is not defined" in _message("3.5", {})


def test_more_mistakes_of_chapters_8_and_9_are_named():
    from femurbook.femur.loadcases import BODY_WEIGHT

    carried = np.array([92.0, 0.0, 1895.0])
    assert "in body weights" in _message("8.3", dict(reactions_no_knee=carried / BODY_WEIGHT))
    model = _sphere()
    counts, largest = _hand_8_2(model)
    mean_share = np.hypot(520.0, 2445.0) / counts
    assert "mean share" in _message("8.2", dict(model=model, nodes_by_angle=counts, largest_by_angle=mean_share))
    beam = 4 * P9 * L9 / (E9 * np.pi * R9**3)
    assert "not at the diameter" in _message("9.1", dict(_hand_9_1(), strain_beam=2 * beam))
    assert "`zone_max` is not the zone of 1,800 µε" in _message("8.1", dict(_hand_8_1(), zone_max="lazy"))


# --- one chapter through nbgrader: the instructor edition, the blank one, one with mistakes ---------

@pytest.mark.slow
def test_chapter_9_is_graded_through_nbgrader(tmp_path):
    """Builds and grades chapter 9 (three executions of the chapter: several minutes)."""
    import csv

    import nbformat

    import femurbook.cli as cli

    course, subs, grades = tmp_path / "course", tmp_path / "submissions", tmp_path / "grades"
    assert cli.main(["course", "build", str(course), "--chapters", "09", "--timeout", "900"]) == 0
    source = nbformat.read(str(course / "source/09-beams/09-beams.ipynb"), as_version=4)
    release = nbformat.read(str(course / "release/09-beams/09-beams.ipynb"), as_version=4)
    mistakes = nbformat.from_dict(release)
    answers = {"9.1": "E, P, L, r = 18000.0, 0.01, 4.0, 0.1\nstrain_bar = 0.0\n"
                      "strain_beam = 4 * P * L / (E * np.pi * r**3) * 1e6\n"
                      "r_needed = r * (4 * P * L / (E * np.pi * r**3) / 1250e-6) ** 0.5",
               "9.2": "zero_modes = 3\n\ndef rigid_rotation(theta, xa, xb):\n"
                      "    return np.concatenate([np.cross(theta, xa), np.zeros(3), np.cross(theta, xb), np.zeros(3)])"}
    for cell in mistakes.cells:
        for key, text in answers.items():
            if "answer" in cell.metadata.get("tags", []) and f"Exercise {key}," in cell.source:
                cell.source = cell.source.replace("# YOUR CODE HERE", text)
    for student, nb in (("instructor", source), ("blank", release), ("mistakes", mistakes)):
        (subs / student).mkdir(parents=True)
        nbformat.write(nb, str(subs / student / "09-beams.ipynb"))
    assert cli.main(["course", "grade", str(subs), "--out", str(grades), "--course", str(course),
                     "--timeout", "900", "--jobs", "2"]) == 0
    with open(grades / "grades.csv") as f:
        rows = {r["student"]: r for r in csv.DictReader(f)}
    assert (rows["instructor"]["9.1"], rows["instructor"]["9.2"], rows["instructor"]["total"]) == ("2", "2", "4")
    assert (rows["blank"]["9.1"], rows["blank"]["9.2"], rows["blank"]["total"]) == ("0", "0", "0")
    assert "`strain_bar` is not defined" in (grades / "feedback" / "blank.html").read_text()
    assert (rows["mistakes"]["9.1"], rows["mistakes"]["9.2"]) == ("0", "0")
    page = (grades / "feedback" / "mistakes.html").read_text()
    for words in ("`strain_beam` is in µε", "take the cube root", "three translations only", "nodal rotations at zero"):
        assert words in page, words


def test_a_study_or_table_the_checks_cannot_read_is_named():
    right = dict(study_lazy=_study_10_1(), runs_lazy=3, low_end_limit=1250e-6)
    assert "study_lazy" in _message("10.1", dict(right, study_lazy={"factors": [1, 2], "outputs": 3}))
    few = _rows()[:2]                                  # one level of mode 1: it cannot be ranked
    assert "too few finished runs" in _message("10.2", dict(rows=few, beta_by_hand=[0.5, 0.5]))
