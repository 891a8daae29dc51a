"""The paper's loop as the package runs it (femurbook.method.loop) against the loops of the book,
written out by hand: chapter 6's loop step for step, one step against Equation 1 by hand, the
multi-case strategy against the cases solved one by one, and the observers."""
import numpy as np
import pytest
from _toy_femur import ToyFemur

from femurbook.method.adaptation import adapt
from femurbook.method.loop import State, iterate, solve_cases, solve_loads, step
from femurbook.method.mechanostat import PAPER, convergence, update_bar_radius, update_shell_thickness


def _start(femur, params=PAPER):
    return State([params.bar_radius.section_index(femur.bar_radius)],
                 [params.shell_thickness.section_index(femur.shell_thickness)])


def chapter6_loop(femur, p=PAPER):
    """Chapter 6's loop written out (book/06-femur-optimisation.md, 'The loop, written out')."""
    structure = femur.structure()
    bar_limits, shell_limits = p.bar_radius, p.shell_thickness
    r = bar_limits.snap(femur.bar_radius)
    t = shell_limits.snap(femur.shell_thickness)
    sections = [(bar_limits.section_index(r), shell_limits.section_index(t))]
    before = None
    for i in range(p.max_iterations + 1):
        structure.set_bar_area(np.pi * r**2)
        structure.set_shell_thickness(t)
        solution = structure.solve()
        if before is not None and convergence(before[0], r, before[1], t, p).converged:
            break
        if i == p.max_iterations:
            break
        before = (r, t)
        r = update_bar_radius(r, solution.bar_strain, p)
        t = update_shell_thickness(t, solution.shell_strain, p)
        sections.append((bar_limits.section_index(r), shell_limits.section_index(t)))
    return sections


def test_every_step_of_the_core_equals_chapter_6s_loop():
    femur = ToyFemur()
    mine = chapter6_loop(femur)
    assert 3 <= len(mine) - 1 < PAPER.max_iterations  # a run of several iterations that converges
    structure, state = femur.structure(), _start(femur)
    while not state.done:
        step(structure, PAPER, state)
        n = len(state.bar_sections)
        assert n <= len(mine)
        for j in range(n):  # every state computed so far, every bar and shell, the same section
            np.testing.assert_array_equal(state.bar_sections[j], mine[j][0])
            np.testing.assert_array_equal(state.shell_sections[j], mine[j][1])
    assert state.converged and len(state.bar_sections) == len(mine) == state.solved
    # and adapt is that core: the same sections again
    res = adapt(femur.structure(), PAPER, femur.bar_radius, femur.shell_thickness, progress=False)
    np.testing.assert_array_equal(res.bar_sections, [b for b, _ in mine])
    np.testing.assert_array_equal(res.shell_sections, [s for _, s in mine])


def test_one_step_is_equation_1_and_its_record_by_hand():
    """State 0 -> 1 with the rule written out: areas scaled by |ε|/ε_t outside the lazy zone, radius
    limits, removal at the minimum radius below 250 µε; the row's volume Σ π r² L and compliance f·u."""
    femur = ToyFemur()
    p = PAPER
    rng = np.random.default_rng(1)
    r0 = p.bar_radius.snap(rng.uniform(0.1, 0.6, len(femur.bars)))
    r0[::7] = p.bar_radius.minimum  # some bars at the minimum radius, so some can be removed
    t0 = p.shell_thickness.snap(rng.uniform(0.5, 2.0, len(femur.shells)))
    structure = femur.structure()
    state = State([p.bar_radius.section_index(r0)], [p.shell_thickness.section_index(t0)])
    row = step(structure, p, state)

    check = femur.structure()
    check.set_bar_area(np.pi * r0**2)
    check.set_shell_thickness(t0)
    sol = check.solve()
    e = np.abs(sol.bar_strain)
    lo, hi = p.mechanostat.lazy_zone
    factor = np.where((e >= lo) & (e <= hi), 1.0, e / p.mechanostat.target_strain)
    r1 = p.bar_radius.section_index(np.clip(r0 * np.sqrt(factor), p.bar_radius.minimum, p.bar_radius.maximum))
    r1[(p.bar_radius.section_index(r0) == 0) & (e < p.mechanostat.resorption_strain)] = -1
    es = np.abs(sol.shell_strain)
    fs = np.where((es >= lo) & (es <= hi), 1.0, es / p.mechanostat.target_strain)
    t1 = p.shell_thickness.section_index(np.clip(t0 * fs, p.shell_thickness.minimum, p.shell_thickness.maximum))
    assert np.count_nonzero(r1 == -1) > 0 and np.count_nonzero(r1 != p.bar_radius.section_index(r0)) > 0
    np.testing.assert_array_equal(state.bar_sections[1], r1)
    np.testing.assert_array_equal(state.shell_sections[1], t1)
    np.testing.assert_allclose(state.strain[0], sol.bar_strain, rtol=1e-7, atol=1e-14)  # π r² against π r·r
    L = np.linalg.norm(femur.nodes[femur.bars[:, 1]] - femur.nodes[femur.bars[:, 0]], axis=1)
    assert row["trabecular_volume_mm3"] == pytest.approx(np.sum(np.pi * r0**2 * L), rel=1e-12)
    f = np.zeros((len(femur.nodes), 3))
    f[femur.load_nodes] = femur.load_forces
    assert row["compliance_Nmm"] == pytest.approx(np.sum(f * sol.displacement), rel=1e-12)
    assert row["iteration"] == 0 and not row["converged"] and np.isnan(row["bars_unchanged"])


def test_the_cases_strategy_takes_each_elements_largest_strain_over_the_cases():
    femur = ToyFemur()
    structure = femur.structure()
    loads = structure.loads
    cases = np.stack([loads, -0.5 * loads[:, [1, 0, 2, 3, 4, 5]]])  # the paper's load and a sideways one
    state = _start(femur)
    step(structure, PAPER, state, solve_cases(cases, "max"))
    check = femur.structure()
    check.set_bar_area(np.pi * PAPER.bar_radius.snap(femur.bar_radius) ** 2)
    check.set_shell_thickness(PAPER.shell_thickness.snap(femur.shell_thickness))
    a, b = (check.solve_cases(f[None])[0].bar_strain for f in cases)  # each case on its own
    largest = np.where(np.abs(b) > np.abs(a), b, a)  # the first case on an exact tie
    np.testing.assert_allclose(state.strain[0], largest, rtol=1e-9, atol=1e-15)
    assert np.any(np.abs(b) > np.abs(a)) and np.any(np.abs(a) > np.abs(b))  # both cases decide somewhere


def test_one_case_through_the_cases_strategy_is_the_single_case_run():
    femur = ToyFemur()
    a, b = _start(femur), _start(femur)
    s = femur.structure()
    iterate(s, PAPER, a)
    iterate(femur.structure(), PAPER, b, solve_cases(s.loads[None]))
    np.testing.assert_array_equal(np.array(a.bar_sections), np.array(b.bar_sections))
    np.testing.assert_array_equal(np.array(a.shell_sections), np.array(b.shell_sections))


def test_observers_see_every_step_and_an_interrupted_loop_continues_to_the_same_end():
    femur = ToyFemur()
    whole = iterate(femur.structure(), PAPER, _start(femur))
    seen = []

    def stop_after_two(state, row):
        seen.append(row["iteration"])
        if row["iteration"] == 2:
            raise KeyboardInterrupt

    state, structure = _start(femur), femur.structure()
    with pytest.raises(KeyboardInterrupt):
        iterate(structure, PAPER, state, solve_loads, [stop_after_two])
    assert seen == [0, 1, 2] and state.solved == 3 and len(state.bar_sections) == 4
    iterate(structure, PAPER, state, solve_loads, [lambda st, row: seen.append(row["iteration"])])
    assert seen == list(range(whole.solved))
    np.testing.assert_array_equal(np.array(state.bar_sections), np.array(whole.bar_sections))
    assert [r["effective_bars"] for r in state.rows] == [r["effective_bars"] for r in whole.rows]
