"""The course kit: both editions of chapter 1 through nbgrader, grading with feedback, the checks.

The grading tests build chapter 1's course folder with ``femurbook course build`` and grade six
submissions in one ``femurbook course grade``: the instructor edition, the unchanged student
edition, one with the common mistakes, three that raise, loop and delete files, and one that is
not a notebook (these are `slow`: about two minutes). Every chapter's student edition is grepped
for its solutions' lines. The checks' references are held against the chapters' hand calculations (section 1.3's N1, N2 and δ; the
section arithmetic of exercises 0.2 and 5.1; 3πr²/s² = BV/TV; 6m/(Et²); the fan's cheapest pair of bars;
2PL/σ and 2.5PL/σ), or, where no hand value exists, against the chapter's own method written out in the
test; for every check a blank answer is named, and a common mistake, made in the test, gets its sentence.
The checks of chapters 4, 6 and 7 run here on the toy femur and the block of section 5.3, which have the
interfaces of the chapters' femur model and run.
"""
import csv
import re

import nbformat
import numpy as np
import pytest

pytest.importorskip("nbgrader")

import femurbook.cli as cli  # noqa: E402
from femurbook.method.mechanostat import PAPER, Mechanostat  # noqa: E402
from femurbook.pipeline.book import BOOK  # noqa: E402
from femurbook.pipeline.course import AnswerError, check  # noqa: E402
from femurbook.pipeline.course.checks import TRUSS, three_bar_truss  # noqa: E402
from femurbook.pipeline.course.edition import _DROPDOWN, source_notebook  # noqa: E402

#: the per-cell timeout of the test grading (s): far above any cell of chapter 1, short for the loop
TIMEOUT = 20


# --- the checks, in-process ---------------------------------------------------------------------

def _hand_1_1():
    """Exercise 1.1 by hand (section 1.3): N1 = P/(1 + 2cos³θ), N2 = N1 cos²θ, δ = N1 L/(EA), at 2P."""
    P, th, L, E, A = 2 * TRUSS["P"], TRUSS["theta"], TRUSS["L"], TRUSS["E"], TRUSS["A"]
    N1 = P / (1 + 2 * np.cos(th) ** 3)
    N2 = N1 * np.cos(th) ** 2
    return dict(twice=three_bar_truss(P), drop_2P=N1 * L / (E * A), forces_2P=np.array([N1, N2, N2]),
                A_star_2P=P / (E * 1250e-6))


def _message(key, ns):
    with pytest.raises(AnswerError) as err:
        check(key, ns)
    return str(err.value)


def test_1_1_hand_calculation_passes():
    check("1.1", _hand_1_1())


@pytest.mark.parametrize("change, words", [
    (dict(drop_2P=lambda v: -v), "wrong sign"),
    (dict(forces_2P=lambda v: -v), "sign of compression"),
    (dict(A_star_2P=lambda v: v / np.sqrt(2)), "as the radius does"),
    (dict(A_star_2P=lambda v: v * 1e-6), "not 1250 (µε)"),
    (dict(forces_2P=lambda v: v / 2), "double with the load"),
])
def test_1_1_mistakes_get_their_sentence(change, words):
    ns = _hand_1_1()
    for name, f in change.items():
        ns[name] = f(ns[name])
    assert words in _message("1.1", ns)


def test_1_1_missing_support():
    ns = _hand_1_1()
    from femurbook import Structure

    loose = Structure(ns["twice"].nodes)
    loose.add_bars([[0, 2], [0, 1], [0, 3]], area=TRUSS["A"], E=TRUSS["E"])
    loose.fix([1, 2, 3])
    loose.add_load([0], [0.0, 0.0, -2 * TRUSS["P"]])
    ns["twice"] = loose
    msg = _message("1.1", ns)
    assert "misses a support: node 0 is not held in y" in msg


def _section(size):
    """The nearest of the 256 bar sections, by hand (0.1 to 2 mm; a tie rounds up)."""
    step = (2.0 - 0.1) / 255
    return 0.1 + np.floor((size - 0.1) / step + 0.5) * step


def _hand_5_1():
    scaled = _section(0.3) * np.sqrt(3000 / 1250)
    return dict(radius_scaled=scaled, radius_next=_section(scaled), radius_next_compression=_section(scaled))


def test_1_3_the_textbook_matrix_passes_and_an_unnormalised_axis_is_named():
    def textbook(xa, xb, E, A):          # section 1.2: EA/L [[nnᵀ, −nnᵀ], [−nnᵀ, nnᵀ]]
        d = xb - xa
        L = np.linalg.norm(d)
        nn = np.outer(d, d) / L**2
        return E * A / L * np.block([[nn, -nn], [-nn, nn]])

    check("1.3", dict(bar_k=textbook))
    assert "n must be the unit vector" in _message("1.3", dict(bar_k=lambda xa, xb, E, A: textbook(xa, xb, E, A)
                                                                * np.linalg.norm(xb - xa) ** 2))
    assert "a sign wrong" in _message("1.3", dict(bar_k=lambda xa, xb, E, A: np.abs(textbook(xa, xb, E, A))))
    assert "should be a function" in _message("1.3", dict(bar_k=3.0))


def test_1_4_hand_calculation_passes():
    """Solution 1.4 by hand: the outer bars carry H/(2 sin θ) at the target, the middle bar the rest of P."""
    th, E = TRUSS["theta"], TRUSS["E"]
    A2 = 500.0 / (2 * np.sin(th) * E * 1250e-6)
    A1 = TRUSS["P"] / (E * 1250e-6) - 2 * A2 * np.cos(th) ** 3
    check("1.4", dict(areas_two_cases=np.array([A1, A2, A2])))
    assert "not the fixed point" in _message("1.4", dict(areas_two_cases=np.array([A1, A2, 1.01 * A2])))


def test_5_1_hand_calculation_passes():
    check("5.1", _hand_5_1())
    ns = _hand_5_1()
    ns["radius_scaled"] = 0.3 * np.sqrt(3000 / 1250)      # scaling 0.3 mm itself is a correct method too
    check("5.1", ns)


@pytest.mark.parametrize("change, words", [
    (dict(radius_scaled=0.3 * 2.4), "as the area does"),
    (dict(radius_next=_section(0.3) * np.sqrt(2.4)), "not on a section"),
    (dict(radius_next=2.0), "in µε (3000) instead of"),
    (dict(radius_next_compression=0.1), "compression is a strain too"),
    (dict(radius_next_compression=float("nan")), "square root of a negative strain"),
])
def test_5_1_mistakes_get_their_sentence(change, words):
    ns = _hand_5_1()
    ns.update(change)
    assert words in _message("5.1", ns)


def test_5_2_paper_zone_is_recognised():
    from femurbook.method.adaptation import adapt
    from femurbook.pipeline.course.checks import trabecular_block

    wide = adapt(trabecular_block(), PAPER, progress=False)
    msg = _message("5.2", dict(iterations_narrow=wide.iterations, effective_bars_narrow=wide.effective_bars))
    assert "paper's zone" in msg
    narrow = adapt(trabecular_block(), PAPER.replace(mechanostat=Mechanostat(lazy_zone=(1200e-6, 1300e-6))),
                   progress=False)
    check("5.2", dict(iterations_narrow=narrow.iterations, effective_bars_narrow=narrow.effective_bars))


def test_missing_answer_and_form_only():
    assert "`rate_30` is not defined" in _message("1.2", {})
    check("1.4", dict(areas_two_cases=np.ones(3)), values=False)        # the visible test: form only
    assert "shape (3,)" in _message("1.4", dict(areas_two_cases=np.ones(2)))


def test_source_notebook_of_chapter_5_marks_its_exercises():
    nb = source_notebook(BOOK / "05-mechanostat.md")
    meta = [c.metadata.get("nbgrader", {}) for c in nb.cells]
    graded = {m["grade_id"]: m["points"] for m in meta if m.get("grade") and m.get("points")}
    assert graded == {"ex5_1": 2, "ex5_2": 2, "ex5_3": 2, "ex5_4": 2}
    answers = [c for c in nb.cells if "answer" in c.metadata.get("tags", [])]
    assert len(answers) == 4 and "update_bar_radius([0.3], [3000e-6], PAPER)" in answers[0].source


# --- both editions and the grading, through the command line -------------------------------------

def _code(nb, tag, key):
    return next(c for c in nb.cells if c.cell_type == "code" and tag in c.metadata.get("tags", [])
                and f"Exercise {key}," in c.source)


def _answer(nb, key, text):
    cell = _code(nb, "answer", key)
    cell.source = cell.source.replace("# YOUR CODE HERE", text)


def _with_first_cell(nb, text):
    nb = nbformat.from_dict(nb)
    first = next(i for i, c in enumerate(nb.cells) if c.cell_type == "code")
    nb.cells.insert(first, nbformat.v4.new_code_cell(text))
    return nb


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    root = tmp_path_factory.mktemp("course")
    course, subs, grades = root / "course", root / "submissions", root / "grades"
    assert cli.main(["course", "build", str(course), "--chapters", "01", "--timeout", str(TIMEOUT)]) == 0
    source = nbformat.read(str(course / "source/01-bars/01-bars.ipynb"), as_version=4)
    release = nbformat.read(str(course / "release/01-bars/01-bars.ipynb"), as_version=4)
    right_1_4 = _code(source, "answer", "1.4").source

    def submit(student, nb):
        (subs / student).mkdir(parents=True)
        nbformat.write(nb, str(subs / student / "01-bars.ipynb"))

    submit("instructor", source)
    submit("blank", release)
    mistakes = nbformat.from_dict(release)
    _answer(mistakes, "1.1", "\n".join([
        "twice = Structure(nodes)",
        "twice.add_bars(bars, area=A, E=E)",
        "twice.fix([1, 2, 3])                          # no fix([0], 'y')",
        "twice.add_load([0], [0.0, 0.0, -2 * P])",
        "drop_2P = 2 * r.displacement[0, 2]            # the z displacement, negative",
        "forces_2P = -2 * r.bar_force                  # compression",
        "A_star_2P = 2 * P / (E * 1250)                # the target in µε"]))
    _answer(mistakes, "1.2", "rate_30, rate_60 = np.cos(np.radians(30)), np.cos(np.radians(60))\n"
                             "iterations_30 = iterations_60 = 25")
    _answer(mistakes, "1.4", "areas_two_cases = areas      # section 1.7's areas: H left out")
    submit("mistakes", mistakes)
    for student, first in (("raises", "raise RuntimeError('a student error')"),
                           ("loops", "while True:\n    pass"),
                           ("deletes", "import glob, os, shutil\n"          # its folder, the course's sources
                                       "for f in glob.glob('*') + glob.glob('../../../source') + "
                                       "glob.glob('../../../*.py'):\n"
                                       "    shutil.rmtree(f) if os.path.isdir(f) else os.remove(f)")):
        nb = _with_first_cell(release, first)
        _code(nb, "answer", "1.4").source = right_1_4.replace("### BEGIN SOLUTION\n", "").replace(
            "### END SOLUTION", "")
        submit(student, nb)
    (subs / "broken").mkdir()
    (subs / "broken" / "01-bars.ipynb").write_text("{ not a notebook")
    assert cli.main(["course", "grade", str(subs), "--out", str(grades), "--course", str(course),
                     "--timeout", str(TIMEOUT), "--jobs", "2"]) == 0
    with open(grades / "grades.csv") as f:
        rows = {r["student"]: r for r in csv.DictReader(f)}
    return dict(course=course, grades=grades, rows=rows, source=source, release=release)


def _page(graded, student):
    return (graded["grades"] / "feedback" / f"{student}.html").read_text()


@pytest.mark.slow
def test_grades_table_has_every_student_and_exercise(graded):
    rows = graded["rows"]
    assert set(rows) == {"instructor", "blank", "mistakes", "raises", "loops", "deletes", "broken"}
    assert all({"1.1", "1.2", "1.3", "1.4"} <= set(r) for r in rows.values())
    for student in rows:
        assert (graded["grades"] / "feedback" / f"{student}.html").is_file()


@pytest.mark.slow
def test_instructor_edition_gets_full_marks(graded):
    r = graded["rows"]["instructor"]
    assert (r["1.1"], r["1.2"], r["1.3"], r["1.4"], r["total"], r["maximum"]) == ("2", "2", "2", "2", "8", "8")


@pytest.mark.slow
def test_blank_student_edition_gets_zero_and_says_what_is_missing(graded):
    r = graded["rows"]["blank"]
    assert (r["1.1"], r["1.2"], r["1.3"], r["1.4"], r["total"]) == ("0", "0", "0", "0", "0")
    assert "`drop_2P` is not defined" in _page(graded, "blank")


@pytest.mark.slow
def test_mistakes_get_their_sentences(graded):
    r, page = graded["rows"]["mistakes"], _page(graded, "mistakes")
    assert (r["1.1"], r["1.2"], r["1.4"]) == ("0", "0", "0")
    for words in ("misses a support: node 0 is not held in y", "has the wrong sign",
                  "has the sign of compression", "not 1250 (µε)", "is cos θ", "the fixed count of section 1.7",
                  "lets the outer bars fade"):
        assert words in page, words


@pytest.mark.slow
@pytest.mark.parametrize("student, note", [("raises", "raised RuntimeError: a student error"),
                                           ("loops", f"ran past {TIMEOUT} s and was stopped"),
                                           ("deletes", "the notebook deleted files")])
def test_a_bad_notebook_is_graded_and_reported(graded, student, note):
    r = graded["rows"][student]
    assert note in r["notes"]
    assert (r["1.1"], r["1.4"]) == ("0", "2")          # graded after the bad cell: 1.4 is answered
    assert note in _page(graded, student)


@pytest.mark.slow
def test_an_unreadable_notebook_is_reported(graded):
    r = graded["rows"]["broken"]
    assert r["total"] == "0" and "01-bars.ipynb is not a readable notebook" in r["notes"]


def _solution_lines(chapter):
    """(lines only the chapter's solutions hold, longer than 12 characters) of a book chapter."""
    import jupytext

    book = jupytext.read(str(chapter))
    solution_lines, other_lines = set(), set()
    previous = None
    for cell in book.cells:
        tags = cell.metadata.get("tags", [])
        if cell.cell_type == "markdown":
            for m in _DROPDOWN.finditer(cell.source):
                solution_lines |= {ln.strip() for ln in m.group(0).splitlines()[1:-1]}
            other_lines |= {ln.strip() for ln in _DROPDOWN.sub("", cell.source).splitlines()}
        elif "answer" in tags:
            region = cell.source.split("### BEGIN SOLUTION")[1].split("### END SOLUTION")[0]
            solution_lines |= {ln.strip() for ln in region.splitlines()}
        elif "hide-cell" in tags and previous is not None and _DROPDOWN.search(previous.source):
            solution_lines |= {ln.strip() for ln in cell.source.splitlines()}
        elif "grade" not in tags:
            other_lines |= {ln.strip() for ln in cell.source.splitlines()}
        previous = cell
    return {ln for ln in solution_lines - other_lines if len(ln) > 12}


def _lines(nb):
    return {ln.strip() for c in nb.cells for ln in c.source.splitlines()}


def test_no_chapter_s_student_edition_holds_a_solution(tmp_path):
    """Every chapter with exercises: no line of its solutions (prose or code) in the student edition."""
    from femurbook.pipeline.course import build

    course = build(tmp_path / "course", log=lambda *a: None)
    built = sorted(p.name for p in (course / "release").iterdir())
    assert "01-bars" in built and "05-mechanostat" in built and len(built) >= 9
    for name in built:
        secret = _solution_lines(BOOK / f"{name}.md")
        assert len(secret) > 10, name                  # the chapter's solutions are there to look for
        student = nbformat.read(str(course / "release" / name / f"{name}.ipynb"), as_version=4)
        instructor = nbformat.read(str(course / "source" / name / f"{name}.ipynb"), as_version=4)
        assert not sorted(secret & _lines(student)), (name, sorted(secret & _lines(student))[:5])
        assert secret <= _lines(instructor), name      # and the instructor edition holds them all
        text = "\n".join(c.source for c in student.cells)
        assert "### BEGIN HIDDEN TESTS" not in text and "### BEGIN SOLUTION" not in text


@pytest.mark.slow
def test_student_edition_keeps_the_visible_tests_only(graded):
    text = "\n".join(c.source for c in graded["release"].cells)
    assert "### BEGIN HIDDEN TESTS" not in text and 'check("1.1", globals())' not in text
    assert re.search(r'check\("1\.1", globals\(\), values=False\)', text)
    assert 'check("1.1", globals())' in "\n".join(c.source for c in graded["source"].cells)


def test_course_build_refuses_a_foreign_folder(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert cli.main(["course", "build", str(tmp_path), "--chapters", "01"]) == 2
    assert "not a femurbook course folder" in capsys.readouterr().err
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert cli.main(["course", "build", str(tmp_path / "c"), "--chapters", "77"]) == 2


def test_a_finished_run_ships_with_the_chapters_that_read_one(tmp_path):
    from femurbook.errors import FemurbookError
    from femurbook.pipeline.course import RUN_FOLDER, _ship_run

    for name, text in (("06-femur", "out = book_run()"), ("01-bars", "no run here")):
        (tmp_path / "course" / "source" / name).mkdir(parents=True)
        (tmp_path / "course" / "source" / name / f"{name}.ipynb").write_text(text)
        (tmp_path / "course" / "release" / name).mkdir(parents=True)
    run = tmp_path / "run"
    run.mkdir()
    (run / "summary.json").write_text("{}")
    with pytest.raises(FemurbookError, match="not a finished run"):
        _ship_run(tmp_path / "course", ["06-femur", "01-bars"], run)
    (run / "converged.npz").write_bytes(b"arrays")
    _ship_run(tmp_path / "course", ["06-femur", "01-bars"], run)
    assert (tmp_path / "course/release/06-femur" / RUN_FOLDER / "converged.npz").read_bytes() == b"arrays"
    assert not (tmp_path / "course/release/01-bars" / RUN_FOLDER).exists()


# --- chapter 5: exercises 5.3 and 5.4 ------------------------------------------------------------

def _hand_5_3():
    """Solution 5.3 by hand: the exponent ½ lands on √(C/εt)'s section; the linear rule maps t to C/(εt t)."""
    lim, C = PAPER.shell_thickness, 1e-3
    t_star = lim.snap([np.sqrt(C / 1250e-6)])[0]
    t1 = lim.snap([C / (1250e-6 * lim.snap([3.0])[0])])[0]
    t2 = lim.snap([C / (1250e-6 * t1)])[0]
    return dict(thickness_half=np.array([t_star, t_star]), linear_pair=np.array([t1, t2]))


def test_5_3_hand_calculation_passes_and_an_unsnapped_thickness_is_named():
    check("5.3", _hand_5_3())
    ns = _hand_5_3()
    ns["thickness_half"] = np.full(2, np.sqrt(1e-3 / 1250e-6))          # forgetting to snap
    assert "not on a section" in _message("5.3", ns)
    ns = _hand_5_3()
    ns["linear_pair"] = np.array([1e-3 / (1250e-6 * 3.0), 3.0])          # the pair by hand, unsnapped
    assert "not snapped" in _message("5.3", ns)
    ns = _hand_5_3()
    ns["linear_pair"] = ns["linear_pair"][::-1]
    assert "smaller thickness first" in _message("5.3", ns)


def _loop_5_4(structure, move_limit=None, p=PAPER):
    """Section 5.4's loop written out (the factor clipped to [1/µ, µ]): the section of every state."""
    lim, m = p.bar_radius, p.mechanostat
    s = [lim.section_index(np.full(len(structure.bars), p.initial_bar_radius))]
    for i in range(p.max_iterations + 1):
        r = lim.size_of(s[-1])
        structure.set_bar_area(np.pi * r**2)
        e = np.abs(structure.solve().bar_strain)
        if i > 0:
            n0, n1 = np.sum(s[-2] >= 0), np.sum(s[-1] >= 0)
            if np.mean(s[-1] == s[-2]) >= p.unchanged_fraction and abs(n1 - n0) / n0 < p.effective_change:
                break
        lazy = (e >= m.lazy_zone[0]) & (e <= m.lazy_zone[1])
        factor = np.where(lazy, 1.0, e / m.target_strain)
        if move_limit is not None:
            factor = np.clip(factor, 1 / move_limit, move_limit)
        new = lim.section_index(np.clip(r * np.sqrt(factor), lim.minimum, lim.maximum))
        new[(s[-1] == 0) & (e < m.resorption_strain)] = -1
        new[s[-1] == -1] = np.where(e[s[-1] == -1] > m.regeneration_strain, 0, -1)
        s.append(new)
    return np.array(s)


def _hand_5_4(size=lambda r: np.pi * r**2):
    from femurbook.pipeline.course.checks import trabecular_block

    block, ns = trabecular_block(), {}
    for rule, mu in (("paper", None), ("limited", 2.0)):
        s = _loop_5_4(block, mu)
        r = PAPER.bar_radius.size_of(s)
        v = np.sum(np.where(s >= 0, size(r), 0.0) * block.bar_length, axis=1)
        ns.update({f"volume_first_{rule}": v[1], f"volume_converged_{rule}": v[-1], f"iterations_{rule}": len(s) - 1})
    return ns


def test_5_4_the_loop_written_out_passes_and_a_radius_volume_is_named():
    from femurbook.method.adaptation import adapt
    from femurbook.pipeline.course.checks import move_limited_sections, trabecular_block

    # the check's reference loop is the paper's rule without a move limit: adapt, section for section
    assert np.array_equal(move_limited_sections(trabecular_block()),
                          adapt(trabecular_block(), PAPER, progress=False).bar_sections)
    check("5.4", _hand_5_4())
    assert "its area πr² times its length" in _message("5.4", _hand_5_4(size=lambda r: r))     # Σ r·L
    assert "`volume_first_paper` is not defined" in _message("5.4", {})


# --- chapter 3 ----------------------------------------------------------------------------------

@pytest.mark.parametrize("key, names", [("3.1", "volume_ratio"), ("3.2", "rate"), ("3.3", "volumes_lp"),
                                        ("3.4", "volume_two_lp")])
def test_chapter_3_blank_answer_is_named(key, names):
    assert f"`{names}` is not defined" in _message(key, {})


def test_3_1_the_measured_ratio_passes_and_the_prediction_is_named():
    from femurbook import plane

    ratio = plane.adapted_crane(target_strain=2500e-6)["volume"] / plane.adapted_crane()["volume"]
    assert abs(ratio - 0.5) < 0.02                 # the fully stressed estimate A = |F|/(E εt), to 2 %
    check("3.1", dict(volume_ratio=ratio))
    assert "fully stressed prediction" in _message("3.1", dict(volume_ratio=0.5))
    assert "upside down" in _message("3.1", dict(volume_ratio=1 / ratio))


def test_3_2_the_fit_passes_and_a_fit_against_the_divisions_is_named():
    from femurbook.plane import layout as lo

    divs = np.array([4, 6, 8, 10])
    excess = []
    for div in divs:
        nodes, fixed, load = lo.michell_problem(1.0, div, 1.0)
        v = lo.optimise_layout(nodes, lo.all_pairs(nodes), fixed, load, sigma_t=1.0).volume
        excess.append(v / (np.pi * 1.0 * 1.0 / 1.0) - 1)          # V_Michell = πPR/σ
    rate = np.polyfit(np.log(1.0 / divs), np.log(excess), 1)[0]
    assert 0.6 < rate < 1.6                                    # section 3.4: about first order
    check("3.2", dict(rate=rate))
    assert "wrong sign" in _message("3.2", dict(rate=np.polyfit(np.log(divs), np.log(excess), 1)[0]))


def _fan_by_hand(angle_deg):
    """The fan's minimum volume by hand, and the sum of its areas: a single load in the plane is carried by
    two bars at most, so the optimum is the cheapest pair (its forces from a 2 × 2 equilibrium), P = σ = 1."""
    from itertools import combinations

    ends = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, -1.0], [0.0, 2.0]]) - [1.0, 0.0]
    length = np.linalg.norm(ends, axis=1)
    a = np.radians(angle_deg)
    f = np.array([-np.sin(a), -np.cos(a)])
    best = (np.inf, None)
    for i, j in combinations(range(4), 2):
        n = np.column_stack([ends[i] / length[i], ends[j] / length[j]])     # tension pulls node 0 along n
        if abs(np.linalg.det(n)) < 1e-12:
            continue
        q = np.linalg.solve(n, -f)                                          # n q + f = 0
        volume = abs(q[0]) * length[i] + abs(q[1]) * length[j]
        if volume < best[0] - 1e-12:
            best = (volume, np.abs(q).sum())
    return best


def test_3_3_volumes_by_hand_pass_and_summed_areas_are_named():
    from femurbook.pipeline.course.checks import FAN_ANGLES

    v, sums = np.array([_fan_by_hand(a) for a in FAN_ANGLES]).T
    assert np.isclose(v[0], 2.0) and np.isclose(v[4], 1.0)                # 2PL/σ, and the horizontal bar alone
    check("3.3", dict(volumes_lp=v, volumes_fsd=v * (1 + 1e-8)))
    assert "sums the areas" in _message("3.3", dict(volumes_lp=v, volumes_fsd=sums))   # a = |q|/σ without l


def test_3_4_hand_volumes_pass_and_added_optima_are_named():
    check("3.4", dict(volume_two_lp=2.0, volume_two_fsd=2.5))     # 2PL/σ and 2.5 PL/σ (Solution 3.4)
    msg = _message("3.4", dict(volume_two_lp=2.0 + 1.0, volume_two_fsd=2.5))   # the two one-case optima added
    assert "adds the two one-case optima" in msg


# --- chapter 2 ----------------------------------------------------------------------------------

@pytest.mark.parametrize("key, name", [("2.1", "strain_thin"), ("2.2", "triangles_cst"), ("2.3", "cst_k"),
                                       ("2.4", "path_linear")])
def test_chapter_2_blank_answer_is_named(key, name):
    assert f"`{name}` is not defined" in _message(key, {})


def test_2_1_beam_theory_passes_and_membrane_scaling_and_microstrain_are_named():
    face = 6 * 2.0 / (1000.0 * 0.25**2)              # 6m/(Et²): the face strain of a bent strip
    right = dict(strain_thin=face, ratio_bending=4.0, ratio_membrane=2.0)
    check("2.1", right)
    assert "with the square of t" in _message("2.1", dict(right, ratio_bending=2.0))
    assert "is in µε" in _message("2.1", dict(right, strain_thin=face * 1e6))


def test_2_2_the_doubling_passes_and_counting_cells_is_named():
    from femurbook.fe import benchmark_models

    errors = []
    for k in range(8):
        n, ny = 6 * 2**k, 2**k
        errors.append(abs(benchmark_models.straight_cantilever("in-plane", "cst", n=n, ny=ny)[2] / 0.1081 - 1))
        if errors[-1] < 0.05:
            break
    ratio = errors[-2] / errors[-1]
    assert 3.0 < ratio < 4.5                          # an h² element: 4 per halving, asymptotically
    check("2.2", dict(triangles_cst=2 * n * ny, error_ratio_cst=ratio))
    assert "counts the cells" in _message("2.2", dict(triangles_cst=n * ny, error_ratio_cst=ratio))


def _textbook_cst(xy, t, E, nu, over_2a=True):
    (x1, y1), (x2, y2), (x3, y3) = xy
    area = 0.5 * ((x2 - x1) * (y3 - y1) - (x3 - x1) * (y2 - y1))
    B = np.array([[y2 - y3, 0, y3 - y1, 0, y1 - y2, 0], [0, x3 - x2, 0, x1 - x3, 0, x2 - x1],
                  [x3 - x2, y2 - y3, x1 - x3, y3 - y1, x2 - x1, y1 - y2]]) / (2 * area if over_2a else 1.0)
    D = E / (1 - nu**2) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])
    return t * area * B.T @ D @ B


def test_2_3_the_textbook_cst_passes_and_a_b_not_divided_by_2a_is_named():
    check("2.3", dict(cst_k=_textbook_cst))
    msg = _message("2.3", dict(cst_k=lambda xy, t, E, nu: _textbook_cst(xy, t, E, nu, over_2a=False)))
    assert "divided by 2A" in msg
    assert "should be a function" in _message("2.3", dict(cst_k=np.eye(6)))


def test_2_4_the_two_cycle_by_hand_passes_and_the_rules_swapped_and_microstrain_are_named():
    c = 6 * 2.0 / 18000.0                              # ε = c/t²
    t_star = np.sqrt(c / 1250e-6)
    linear = np.array([0.5, t_star**2 / 0.5] * 2 + [0.5])
    sqrt_rule = np.array([0.5] + [t_star] * 4)
    check("2.4", dict(path_linear=linear, path_sqrt=sqrt_rule))
    assert "follows the square-root rule" in _message("2.4", dict(path_linear=sqrt_rule, path_sqrt=sqrt_rule))
    micro = linear.copy()
    micro[1] = 0.5 * (c / 0.5**2 * 1e6) / 1250e-6       # ε in µε over εt as a strain
    assert "not ε in µε" in _message("2.4", dict(path_linear=micro, path_sqrt=sqrt_rule))


# --- chapter 4 (on the toy femur's nodes: only the counting is exercised) --------------------------

def _toy_model():
    from types import SimpleNamespace

    from _toy_femur import ToyFemur

    toy = ToyFemur()
    surface = np.unique(toy.shells)
    return SimpleNamespace(nodes=toy.nodes, bars=toy.bars, surface_nodes=surface,
                           load_groups={"joint_contact": surface[-7:]})


@pytest.mark.parametrize("key, name", [("4.1", "bars_predicted"), ("4.2", "bars_8"), ("4.3", "bars_lost")])
def test_chapter_4_blank_answer_is_named(key, name):
    assert f"`{name}` is not defined" in _message(key, dict(model=_toy_model()))


def test_4_1_half_the_connectivity_sum_passes_and_forgetting_the_two_ends_is_named():
    model = _toy_model()
    ends = np.bincount(model.bars.ravel(), minlength=len(model.nodes))    # each node's bars, counted by hand
    check("4.1", dict(model=model, bars_predicted=len(model.nodes) * ends.mean() / 2))
    assert "two ends" in _message("4.1", dict(model=model, bars_predicted=len(model.nodes) * ends.mean()))
    assert "not the chapter's femur model" in _message("4.1", dict(bars_predicted=1.0))


def test_4_2_the_8_neighbour_network_passes_and_the_picks_are_named():
    from femurbook.method.network import knn_bars

    model = _toy_model()
    bars8 = knn_bars(model.nodes, 8)
    ends = np.bincount(bars8.ravel(), minlength=len(model.nodes))
    assert ends.min() >= 8 and 4 * len(model.nodes) <= len(bars8) <= 8 * len(model.nodes)   # mutual picks once
    check("4.2", dict(model=model, bars_8=len(bars8), min_connectivity_8=ends.min()))
    assert "the picks" in _message("4.2", dict(model=model, bars_8=8 * len(model.nodes),
                                               min_connectivity_8=ends.min()))


def test_4_3_the_internal_network_passes_and_dropping_surface_bars_is_named():
    from femurbook.method.network import knn_bars

    model = _toy_model()
    interior = np.setdiff1d(np.arange(len(model.nodes)), model.surface_nodes)
    internal = interior[knn_bars(model.nodes[interior], 16)]
    check("4.3", dict(model=model, bars_lost=len(model.bars) - len(internal), joint_nodes_with_bar=0))
    touching = np.sum(np.any(np.isin(model.bars, model.surface_nodes), axis=1))
    msg = _message("4.3", dict(model=model, bars_lost=touching, joint_nodes_with_bar=7))
    assert "not the old one with surface bars dropped" in msg and "joint force acts on surface nodes" in msg


# --- chapter 0 ----------------------------------------------------------------------------------

def test_0_1_the_definition_passes_and_one_strut_per_cell_and_radius_scaling_are_named():
    s = 4.5
    r = s * np.sqrt(0.534 / (3 * np.pi))               # BV/TV = 3πr²/s²
    assert abs(r - 1.07) < 0.01                        # Solution 0.1's "about 1.07 mm"
    check("0.1", dict(r_needed=r))
    assert "three struts" in _message("0.1", dict(r_needed=s * np.sqrt(0.534 / np.pi)))
    assert "take the square root" in _message("0.1", dict(r_needed=s * s * 0.534 / (3 * np.pi)))
    assert "`r_needed` is not defined" in _message("0.1", {})


def _hand_0_2():
    return np.array([_section(_section(0.5) * np.sqrt(2000 / 1250)), _section(0.5), 0.001])


def test_0_2_the_rule_by_hand_passes_and_its_mistakes_are_named():
    check("0.2", dict(radii_next=_hand_0_2()))
    area_like = _hand_0_2()
    area_like[0] = _section(_section(0.5) * 2000 / 1250)          # the radius scaled like the area
    assert "as the area does" in _message("0.2", dict(radii_next=area_like))
    unsnapped = _hand_0_2()
    unsnapped[0] = _section(0.5) * np.sqrt(2000 / 1250)
    assert "not on a section" in _message("0.2", dict(radii_next=unsnapped))
    kept = _hand_0_2()
    kept[2] = 0.1                                                  # the dead-zone bar left at the minimum
    assert "is removed" in _message("0.2", dict(radii_next=kept))
    assert "not 2000 (µε)" in _message("0.2", dict(radii_next=np.full(3, 2.0)))
    assert "`radii_next` is not defined" in _message("0.2", {})


# --- chapter 6 (on the block of section 5.3, adapted: the checks read any converged result) ---------

@pytest.fixture(scope="module")
def block_run():
    from femurbook.method.adaptation import adapt
    from femurbook.pipeline.course.checks import trabecular_block

    block = trabecular_block()
    result = adapt(block, PAPER, progress=False)
    lm = {"head_centre": np.array([8.0, 8.0, 28.0]), "head_radius": 8.0}
    return dict(result=result, nodes=block.nodes, bars=block.bars, lm=lm)


@pytest.mark.parametrize("key, name", [("6.1", "volume_share_at_min"), ("6.2", "removed_300"),
                                       ("6.3", "angle_shuffled"), ("6.4", "sections_compression"),
                                       ("6.5", "mean_crossing")])
def test_chapter_6_blank_answer_is_named(block_run, key, name):
    assert f"`{name}` is not defined" in _message(key, dict(block_run))


def test_6_1_the_volume_share_passes_and_the_bar_share_is_named(block_run):
    r = block_run["result"]
    sec, v = r.bar_sections[-1], np.pi * r.bar_radius**2 * r.bar_length
    eff, at_min = sec >= 0, sec == 0
    share = v[at_min].sum() / v[eff].sum()             # by hand: the minimum-radius bars' Σ πr²L over all effective
    check("6.1", dict(block_run, volume_share_at_min=share))
    assert "share of the bars" in _message("6.1", dict(block_run, volume_share_at_min=at_min.sum() / eff.sum()))
    radius_weighted = (r.bar_radius * r.bar_length)[at_min].sum() / (r.bar_radius * r.bar_length)[eff].sum()
    assert "not its radius" in _message("6.1", dict(block_run, volume_share_at_min=radius_weighted))


def test_6_2_the_predicted_bars_pass_and_counting_removed_bars_is_named(block_run):
    r = block_run["result"]
    sec, e = r.bar_sections[-1], np.abs(r.bar_strain)
    predicted = int(np.sum((sec == 0) & (e < 300e-6)))            # Solution 6.2: at the minimum, below 300 µε
    check("6.2", dict(block_run, removed_300=predicted))
    stay_removed = int(np.sum((sec == -1) & (e <= PAPER.mechanostat.regeneration_strain)))
    assert "already removed" in _message("6.2", dict(block_run, removed_300=predicted + stay_removed))


def test_6_3_the_shuffled_head_passes_and_the_unshuffled_angle_is_named(block_run):
    from femurbook.femur import TABLE1
    from femurbook.results.anatomy import bar_groups_null

    r, nodes, bars, lm = (block_run[k] for k in ("result", "nodes", "bars", "lm"))
    mids = 0.5 * (nodes[bars[:, 0]] + nodes[bars[:, 1]])
    in_head = np.linalg.norm(mids - lm["head_centre"], axis=1) < lm["head_radius"]
    idx = np.flatnonzero(in_head)
    perm = idx[np.random.default_rng(1).permutation(idx.size)]
    v = np.where(r.bar_sections[-1] != -1, np.pi * r.bar_radius**2 * r.bar_length, 0.0)
    e = r.bar_strain.copy()
    v_s, e_s = v.copy(), e.copy()
    v_s[idx], e_s[idx] = v[perm], e[perm]
    gs = bar_groups_null(nodes, bars, v_s / r.bar_length, e_s, region=in_head, reference=TABLE1["joint_contact"],
                         shuffles=20)
    right = dict(block_run, angle_shuffled=gs["observed"]["compression"]["mean_angle_deg"],
                 null_min_shuffled=gs["null_angles_deg"]["compression"].min())
    check("6.3", right)
    own = bar_groups_null(nodes, bars, v / r.bar_length, e, region=in_head, reference=TABLE1["joint_contact"],
                          shuffles=1)["observed"]["compression"]["mean_angle_deg"]
    assert "own angle" in _message("6.3", dict(right, angle_shuffled=own))


def test_6_4_the_masks_pass_and_the_sign_of_compression_is_named(block_run):
    from femurbook.method.mechanostat import NEAR_ZERO

    r = block_run["result"]
    s, e = r.bar_sections[-1], r.bar_strain
    comp, tens = np.where(e <= 0, s, NEAR_ZERO), np.where(e > 0, s, NEAR_ZERO)
    check("6.4", dict(block_run, sections_compression=comp, sections_tension=tens))
    assert "swapped" in _message("6.4", dict(block_run, sections_compression=tens, sections_tension=comp))


def test_6_5_the_weighted_mean_passes_and_the_plain_mean_is_named(block_run):
    from femurbook.pipeline.course.checks import crossing_angles

    r, nodes, bars = (block_run[k] for k in ("result", "nodes", "bars"))
    keep = r.bar_sections[-1] > 0                      # the block lies above z = −60 mm
    v = (np.pi * r.bar_radius**2 * r.bar_length)[keep]
    e = r.bar_strain[keep]
    a, w = crossing_angles(nodes, bars[keep], e, v)
    a0, w0 = crossing_angles(nodes, bars[keep], e * np.random.default_rng(0).permutation(np.sign(e)), v)
    assert np.all((a >= 0) & (a <= 90))
    right = dict(block_run, mean_crossing=np.average(a, weights=w), null_crossing=np.average(a0, weights=w0))
    check("6.5", right)
    assert "plain mean" in _message("6.5", dict(right, mean_crossing=a.mean()))


# --- chapter 7 (on the toy femur: the checks adapt the `model` they are given) ----------------------

@pytest.fixture(scope="module")
def toy_femur():
    from _toy_femur import ToyFemur

    return ToyFemur()


def test_7_1_the_runs_pass_and_an_earlier_stop_is_named(toy_femur):
    from femurbook.method.adaptation import adapt

    paper = adapt(toy_femur.structure(), PAPER, progress=False).iterations
    strict = adapt(toy_femur.structure(), PAPER.replace(unchanged_fraction=0.995), progress=False).iterations
    assert strict >= paper                              # Solution 7.1: a stricter test cannot stop earlier
    check("7.1", dict(model=toy_femur, iterations_paper=paper, iterations_strict=strict))
    msg = _message("7.1", dict(model=toy_femur, iterations_paper=paper, iterations_strict=paper - 1))
    assert "cannot stop earlier" in msg
    assert "`iterations_paper` is not defined" in _message("7.1", dict(model=toy_femur))
    assert "not the chapter's coarse femur" in _message("7.1", dict(iterations_paper=1, iterations_strict=1))


def test_7_2_the_ratios_pass_and_an_upside_down_ratio_is_named(toy_femur):
    from femurbook.method.adaptation import adapt
    from femurbook.results.summary import femur_summary

    def volume(p, r0):
        r = adapt(toy_femur.structure(), p, r0, progress=False)
        return femur_summary(toy_femur.nodes, toy_femur.bars, toy_femur.shells, toy_femur.landmarks,
                             r)["trabecular_volume_mm3"]

    narrow = PAPER.replace(mechanostat=Mechanostat(lazy_zone=(1240e-6, 1260e-6)), max_iterations=150)
    gaps = {name: volume(p, 1.0) / volume(p, 0.1) for name, p in (("gap_paper", PAPER), ("gap_narrow", narrow))}
    check("7.2", dict(model=toy_femur, **gaps))
    msg = _message("7.2", dict(model=toy_femur, gap_paper=1 / gaps["gap_paper"], gap_narrow=gaps["gap_narrow"]))
    assert "upside down" in msg
    assert "`gap_paper` is not defined" in _message("7.2", dict(model=toy_femur))


def test_7_3_the_turned_force_passes_and_counting_removed_bars_is_named(toy_femur):
    from types import SimpleNamespace

    from femurbook.method.adaptation import adapt

    t = toy_femur
    lm = dict(t.landmarks, neck_direction=np.array([0.6, 0.0, 0.8]), neck_centre=np.array([0.0, 0.0, -12.0]),
              head_radius=6.0, head_centre=np.array([0.0, 0.0, 0.0]))
    quick = SimpleNamespace(nodes=t.nodes, bars=t.bars, shells=t.shells, landmarks=lm, load_nodes=t.load_nodes,
                            load_forces=t.load_forces, load_groups={"joint_contact": t.load_nodes[::2]},
                            structure=t.structure)
    nd, nc = lm["neck_direction"], lm["neck_centre"]

    def in_neck(p):
        rel = p - nc
        return ((np.abs(rel @ nd) < 3.0) & (np.linalg.norm(np.cross(rel, nd), axis=1) < 7.2)
                & (np.linalg.norm(p, axis=1) > 6.0))

    def bone(angle, every_bar=False):
        a = np.radians(angle)
        R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        F = t.load_forces.copy()
        F[::2] = F[::2] @ R.T                               # the joint-contact rows: every other load node
        st = t.structure()
        st.clear_loads()
        st.add_load(t.load_nodes, F)
        r = adapt(st, PAPER, progress=False)
        bars = in_neck(t.nodes[t.bars].mean(axis=1)) & (True if every_bar else r.effective)
        return (np.sum(np.pi * r.bar_radius[bars] ** 2 * r.bar_length[bars]),
                np.sum((r.shell_thickness * r.shell_area)[in_neck(t.nodes[t.shells].mean(axis=1))]))

    (t0, c0), (t40, c40) = bone(0.0), bone(40.0)
    check("7.3", dict(quick=quick, neck_trabecular=[t0, t40], neck_cortical=[c0, c40]))
    every = [bone(0.0, every_bar=True)[0], bone(40.0, every_bar=True)[0]]
    assert not np.allclose(every, [t0, t40])               # the toy removes bars in its neck
    msg = _message("7.3", dict(quick=quick, neck_trabecular=every, neck_cortical=[c0, c40]))
    assert "counts the removed bars too" in msg
    assert "`neck_trabecular` is not defined" in _message("7.3", dict(quick=quick))
