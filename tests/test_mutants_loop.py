"""Known answers for the loop of femurbook.method (adaptation, loop, observers, stimulus, presets):
structures of one or two elements whose strains are P/(E·A) by hand, so every section, every
iteration count and every history entry of a run is worked out here from the rule itself.

The bar sections are 0.1 + 1.9 k/255 mm (round half up), the shell sections 0.1 + 9.9 k/255 mm;
E = 18,000 MPa; ε(target) = 1250 µε and the lazy zone 1000-1500 µε (the paper's Section 2.2)."""
import json
from types import SimpleNamespace

import numpy as np
import pytest

from femurbook import Structure
from femurbook.errors import CheckpointError, FemurbookError, ParameterError
from femurbook.method import adaptation, observers, presets
from femurbook.method.adaptation import adapt
from femurbook.method.checkpoint import read_checkpoint
from femurbook.method.loop import State, iterate, next_sections, solve_cases, solve_loads, step
from femurbook.method.mechanostat import PAPER
from femurbook.method.observers import SOLVER_TIMINGS, Checkpointing, Progress, Timer
from femurbook.method.stimulus import DAILY_EXPONENT, STIMULI, combine_strains

E = 18000.0
A0 = np.pi * 0.1 * 0.1  # the starting radius 0.1 mm
TARGET = 1250e-6
L = 20.0


def bar_section(r):
    """Section index of radius r (mm) on 0.1 + 1.9 k/255, round half up."""
    return int(np.floor((r - 0.1) / (1.9 / 255) + 0.5))


def shell_section(t):
    """Section index of thickness t (mm) on 0.1 + 9.9 k/255, round half up."""
    return int(np.floor((t - 0.1) / (9.9 / 255) + 0.5))


def bar_radius(k):
    return 0.1 + 1.9 * k / 255


def shell_thickness(k):
    return 0.1 + 9.9 * k / 255


def one_bar(P=50.0, beam=False):
    """A bar (or beam) of length 20 mm along x, pulled by P (N) at its free end: ε = P/(E A)."""
    s = Structure(np.array([[0.0, 0, 0], [L, 0, 0]]))
    if beam:
        s.add_beams(np.array([[0, 1]]), radius=0.1)
        s.fix([0])
        s.fix([1], "y z rx ry rz")
    else:
        s.add_bars([[0, 1]], area=A0)
        s.fix([0])
        s.fix([1], "y z")
    s.add_load([1], [P, 0.0, 0.0])
    return s


def bar_and_strip(P=50.0, Q=30.0):
    """A bar as in one_bar (nodes 0, 1) and a 10 × 5 mm strip of two shells (nodes 2-5) pulled by Q
    (N) along x, Q/2 on each end node: a uniform membrane stress, ε = Q/(E·5·t), no bending."""
    nodes = np.array([[0.0, 0, 0], [L, 0, 0], [0, 10, 0], [10, 10, 0], [10, 15, 0], [0, 15, 0]])
    s = Structure(nodes)
    s.add_bars([[0, 1]], area=A0)
    s.add_shells([[2, 3, 4], [2, 4, 5]], thickness=0.1)
    s.fix([0])
    s.fix([1], "y z")
    s.fix([2, 5], "x z rx ry rz")
    s.fix([2], "y")
    s.fix([3, 4], "z rx ry rz")
    s.add_load([1], [P, 0.0, 0.0])
    s.add_load([3, 4], [Q / 2, 0.0, 0.0])
    return s


# the bar under 50 N: ε0 = 50/(18000 · π 0.01) = 0.0884 (far above the lazy zone); Equation 1 gives
# A1 = A0 ε0/ε_t = P/(E ε_t) = 2.222 mm², r1 = 0.8411 mm, 99.46 steps -> section 99 (0.8376 mm),
# whose strain 50/(E π 0.8376²) = 1260 µε is in the lazy zone: state 2 = state 1, converged.
E0 = 50.0 / (E * A0)
K1 = bar_section(np.sqrt(50.0 / (E * TARGET) / np.pi))
R1 = bar_radius(K1)
E1 = 50.0 / (E * np.pi * R1 * R1)
# the strip under 30 N: ε0 = 30/(18000 · 5 · 0.1) = 3333 µε, t1 = 0.1 · ε0/ε_t = 0.2667 mm -> 4.29
# steps -> section 4 (0.2553 mm), strain 30/(18000 · 5 · 0.2553) = 1306 µε: lazy.
S0 = 30.0 / (E * 5 * 0.1)
KS1 = shell_section(0.1 * S0 / TARGET)
T1 = shell_thickness(KS1)
S1 = 30.0 / (E * 5 * T1)


def test_the_hand_numbers():
    assert K1 == 99 and 1000e-6 < E1 < 1500e-6
    assert KS1 == 4 and 1000e-6 < S1 < 1500e-6
    assert one_bar().solve().bar_strain[0] == pytest.approx(E0, rel=1e-10)


class Clock:
    """perf_counter for the observers: 0, 1, 2, ... s, one tick per call."""

    def __init__(self, start=0.0):
        self.t = start - 1.0

    def perf_counter(self):
        self.t += 1.0
        return self.t


# ------------------------------------------------------------------ a determinate bar
def test_a_determinate_bar_converges_after_one_resize():
    res = adapt(one_bar(), progress=False)
    assert res.converged is True and res.iterations == 2
    np.testing.assert_array_equal(res.bar_sections, [[0], [K1], [K1]])
    assert res.bar_sections.dtype == np.int16 and res.shell_sections.shape == (3, 0)
    np.testing.assert_allclose(res.bar_radius, [R1], rtol=1e-12)
    h = res.history
    assert h["iteration"].tolist() == [0, 1, 2] and h["converged"].tolist() == [False, False, True]
    np.testing.assert_allclose(h["bar_strain_max"], [E0, E1, E1], rtol=1e-9)
    np.testing.assert_allclose(h["bars_unchanged"][1:], [0.0, 1.0])
    assert np.isnan(h["bars_unchanged"][0]) and h["effective_bars"].tolist() == [1, 1, 1]
    np.testing.assert_allclose(h["trabecular_volume_mm3"], [A0 * L, np.pi * R1 ** 2 * L, np.pi * R1 ** 2 * L],
                               rtol=1e-12)
    # compliance f·u = P²L/(EA) and the tip displacement PL/(EA)
    np.testing.assert_allclose(h["compliance_Nmm"], [50.0 * E0 * L, 50.0 * E1 * L, 50.0 * E1 * L], rtol=1e-9)
    np.testing.assert_allclose(h["max_displacement_mm"], [E0 * L, E1 * L, E1 * L], rtol=1e-9)
    assert res.bar_strain == pytest.approx([E1], rel=1e-9) and res.bar_strain.shape == (1,)
    assert res.message() == "converged after 2 iterations: 1 effective bars of 1"


def test_a_bar_in_the_lazy_zone_keeps_its_size():
    P = 1250e-6 * E * A0  # ε0 = ε(target) exactly: the rule leaves it alone
    res = adapt(one_bar(P), progress=False)
    assert res.converged and res.iterations == 1
    np.testing.assert_array_equal(res.bar_sections, [[0], [0]])
    np.testing.assert_allclose(res.history["bar_strain_max"], [1250e-6, 1250e-6], rtol=1e-9)
    assert res.history["bars_in_lazy_zone"].tolist() == [1.0, 1.0]


def two_bars():
    """Two separate bars along x: bar 0 at ε(target) (lazy), bar 1 under 50 N."""
    s = Structure(np.array([[0.0, 0, 0], [L, 0, 0], [0, 10, 0], [L, 10, 0]]))
    s.add_bars([[0, 1], [2, 3]], area=A0)
    s.fix([0, 2])
    s.fix([1, 3], "y z")
    s.add_load([1], [1250e-6 * E * A0, 0.0, 0.0])
    s.add_load([3], [50.0, 0.0, 0.0])
    return s


def test_the_convergence_test_reads_the_run_s_own_parameters():
    """After the first update bar 0 keeps its section and bar 1 moves: half the bars unchanged.
    The paper's test (99 %) waits one more iteration; with unchanged_fraction = 0.5 it passes at once."""
    paper = adapt(two_bars(), progress=False)
    assert paper.converged and paper.iterations == 2
    np.testing.assert_array_equal(paper.bar_sections, [[0, 0], [0, K1], [0, K1]])
    np.testing.assert_allclose(paper.history["bars_unchanged"][1:], [0.5, 1.0])
    half = adapt(two_bars(), PAPER.replace(unchanged_fraction=0.5), progress=False)
    assert half.converged and half.iterations == 1
    np.testing.assert_array_equal(half.bar_sections, [[0, 0], [0, K1]])


def test_the_starting_radius_is_snapped_and_given_per_bar():
    """r0 = 0.1 + 1.9·40.3/255 snaps to section 40; the rule starts from there."""
    r0 = bar_radius(40.3)
    res = adapt(one_bar(), PAPER.replace(max_iterations=1), bar_radius=[r0], progress=False)
    k0 = bar_section(r0)
    e0 = 50.0 / (E * np.pi * bar_radius(k0) ** 2)
    assert res.bar_sections[0, 0] == k0 == 40
    assert res.bar_sections[1, 0] == bar_section(bar_radius(k0) * np.sqrt(e0 / TARGET))
    assert res.history["bar_strain_max"][0] == pytest.approx(e0, rel=1e-9)
    assert res.converged is False and res.iterations == 1


def test_bars_and_shells_together_by_hand():
    res = adapt(bar_and_strip(), progress=False)
    assert res.converged and res.iterations == 2
    np.testing.assert_array_equal(res.bar_sections, [[0], [K1], [K1]])
    np.testing.assert_array_equal(res.shell_sections, [[0, 0], [KS1, KS1], [KS1, KS1]])
    np.testing.assert_allclose(res.shell_thickness, [T1, T1], rtol=1e-12)
    np.testing.assert_allclose(res.history["shell_strain_max"], [S0, S1, S1], rtol=1e-9)
    np.testing.assert_allclose(res.history["cortical_volume_mm3"], [0.1 * 50, T1 * 50, T1 * 50], rtol=1e-12)
    np.testing.assert_allclose(res.history["shells_unchanged"][1:], [0.0, 1.0])
    np.testing.assert_allclose(res.shell_strain, [S1, S1], rtol=1e-9)
    np.testing.assert_allclose(res.shell_area, [25.0, 25.0], rtol=1e-14)
    # the starting thickness is the caller's, snapped: 0.1 + 9.9·20.2/255 -> section 20
    t0 = shell_thickness(20.2)
    res = adapt(bar_and_strip(), PAPER.replace(max_iterations=1), shell_thickness=t0, progress=False)
    s0 = 30.0 / (E * 5 * shell_thickness(20))
    np.testing.assert_array_equal(res.shell_sections[0], [20, 20])
    np.testing.assert_array_equal(res.shell_sections[1], [shell_section(shell_thickness(20) * s0 / TARGET)] * 2)


def test_the_bar_update_reads_the_run_s_own_mechanostat():
    """ε_t = 2000 µε (lazy 1800-2200 µε): A1 = 50/(E·2000 µε) = 1.389 mm², r1 = 0.6649 mm, 75.82 steps
    -> section 76 (0.6663 mm), whose strain 1992 µε is lazy: converged after 2 iterations."""
    from femurbook.method.mechanostat import Mechanostat

    p = PAPER.replace(mechanostat=Mechanostat(target_strain=2000e-6, lazy_zone=(1800e-6, 2200e-6)))
    res = adapt(one_bar(), p, progress=False)
    k = bar_section(np.sqrt(50.0 / (E * 2000e-6) / np.pi))
    assert k == 76 and 1800e-6 < 50.0 / (E * np.pi * bar_radius(k) ** 2) < 2200e-6
    assert res.converged and res.iterations == 2
    np.testing.assert_array_equal(res.bar_sections, [[0], [k], [k]])


def test_the_shell_update_reads_the_run_s_own_parameters():
    """Equation 5 of Phillips et al. 2015 (shell_relaxation 1/2): T1 = T0/2·(1 + ε0/ε_t) =
    0.05·(1 + 2.667) = 0.1833 mm, 2.15 steps -> section 2 (the linear rule gives section 4)."""
    p = PAPER.replace(shell_relaxation=0.5, max_iterations=1)
    res = adapt(bar_and_strip(), p, progress=False)
    k = shell_section(0.1 / 2 * (1 + S0 / TARGET))
    assert k == 2
    np.testing.assert_array_equal(res.shell_sections, [[0, 0], [k, k]])


def test_shells_alone():
    s = bar_and_strip()
    strip = Structure(s.nodes[2:] - [0, 10, 0])
    strip.add_shells([[0, 1, 2], [0, 2, 3]], thickness=0.1)
    strip.fix([0, 3], "x z rx ry rz")
    strip.fix([0], "y")
    strip.fix([1, 2], "z rx ry rz")
    strip.add_load([1, 2], [15.0, 0.0, 0.0])
    res = adapt(strip, progress=False)
    assert res.converged and res.iterations == 2 and res.bar_sections.shape == (3, 0)
    np.testing.assert_array_equal(res.shell_sections, [[0, 0], [KS1, KS1], [KS1, KS1]])
    assert np.isnan(res.history["bar_strain_max"][0]) and res.history["effective_bars"].tolist() == [0, 0, 0]
    assert res.bar_strain.shape == (0,) and res.shell_strain == pytest.approx([S1, S1], rel=1e-9)


def test_a_beam_is_resized_by_its_axial_strain():
    """An axial beam has no bending: its stimulus is P/(E A), and it is resized as the bar."""
    res = adapt(one_bar(beam=True), progress=False)
    assert res.converged and res.iterations == 2
    np.testing.assert_array_equal(res.bar_sections, [[0], [K1], [K1]])
    np.testing.assert_allclose(res.history["bar_strain_max"], [E0, E1, E1], rtol=1e-9)
    with pytest.raises(FemurbookError, match=r"^bar_radius \(mm, a scalar or one per beam\) must be positive"):
        adapt(one_bar(beam=True), bar_radius=-1.0, progress=False)


def test_a_run_stopped_at_its_limit():
    res = adapt(one_bar(), PAPER.replace(max_iterations=1), progress=False)
    assert res.converged is False and res.iterations == 1
    np.testing.assert_array_equal(res.bar_sections, [[0], [K1]])
    np.testing.assert_allclose(res.bar_strain, [E1], rtol=1e-9)  # the last state is solved
    assert res.history["converged"].tolist() == [False, False]


# ------------------------------------------------------------------ input refusals
def test_adapt_refuses_bad_input():
    with pytest.raises(ParameterError, match=r"^params must be an AdaptationParameters \(e\.g\. "
                                             r"femurbook\.method\.mechanostat\.PAPER\)$"):
        adapt(one_bar(), PAPER.to_dict())
    with pytest.raises(FemurbookError, match="^the structure has no bars, beams or shells to adapt$"):
        adapt(Structure(np.array([[0.0, 0, 0], [1, 0, 0]])), progress=False)
    with pytest.raises(FemurbookError, match=r"^bar_radius \(mm, a scalar or one per bar\) must be positive and "
                                             r"finite; entry 0 is "):
        adapt(one_bar(), bar_radius=0.0, progress=False)
    with pytest.raises(FemurbookError, match=r"^bar_radius \(mm, a scalar or one per bar\) must be a scalar or an "
                                             r"array of 1 values"):
        adapt(one_bar(), bar_radius=[0.1, 0.2], progress=False)
    with pytest.raises(FemurbookError, match=r"^shell_thickness \(mm, a scalar or one per shell\) must be positive "
                                             r"and finite; entry 1 is "):
        adapt(bar_and_strip(), shell_thickness=[0.1, np.nan], progress=False)
    with pytest.raises(ParameterError, match=r"^stimulus must be one of max, daily, got 'mean'$"):
        adapt(one_bar(), cases=one_bar().loads[None], stimulus="mean", progress=False)


# ------------------------------------------------------------------ several load cases
def two_cases(P1=50.0, P2=-80.0):
    """Case 1 pulls the bar with P1, case 2 pushes it with P2 (N)."""
    s = one_bar()
    f = np.zeros((2,) + s.loads.shape)
    f[0, 1, 0], f[1, 1, 0] = P1, P2
    return f


def test_two_cases_on_one_bar_take_the_larger_strain():
    """|ε| = 80/(E A) of the pushing case: A1 = 80/(E ε_t) = 3.556 mm², r1 = 1.0638 mm, 129.36 steps."""
    res = adapt(one_bar(), cases=two_cases(), progress=False)
    k1 = bar_section(np.sqrt(80.0 / (E * TARGET) / np.pi))
    assert k1 == 129
    r1 = bar_radius(k1)
    e1 = 80.0 / (E * np.pi * r1 * r1)
    assert res.converged and res.iterations == 2
    np.testing.assert_array_equal(res.bar_sections, [[0], [k1], [k1]])
    np.testing.assert_allclose(res.history["bar_strain_max"], [80.0 / (E * A0), e1, e1], rtol=1e-9)
    np.testing.assert_allclose(res.bar_strain, [-e1], rtol=1e-9)  # the sign of the larger case: compression
    # compliance summed over the cases, (P1² + P2²) L/(E A); the largest displacement is the push's
    np.testing.assert_allclose(res.history["compliance_Nmm"][0], (50.0 ** 2 + 80.0 ** 2) * L / (E * A0), rtol=1e-9)
    np.testing.assert_allclose(res.history["max_displacement_mm"][0], 80.0 * L / (E * A0), rtol=1e-9)


def test_cases_of_forces_only_are_the_cases_with_zero_moments():
    forces = two_cases()[:, :, :3]  # (c, n, 3): no moment columns
    res = adapt(one_bar(), PAPER.replace(max_iterations=1), cases=forces, progress=False)
    assert res.bar_sections[1, 0] == bar_section(np.sqrt(80.0 / (E * TARGET) / np.pi))
    np.testing.assert_allclose(res.history["compliance_Nmm"][0], (50.0 ** 2 + 80.0 ** 2) * L / (E * A0), rtol=1e-9)


def test_two_cases_on_one_bar_daily_stimulus():
    """ε = ((n1 ε1⁴ + n2 ε2⁴)/(n1 + n2))^(1/4) with n = 3, 1: the update scales A by ε/ε_t."""
    e1, e2 = 50.0 / (E * A0), 80.0 / (E * A0)
    eps = ((3 * e1 ** 4 + 1 * e2 ** 4) / 4) ** 0.25
    res = adapt(one_bar(), PAPER.replace(max_iterations=1), cases=two_cases(), stimulus="daily", cycles=[3, 1],
                progress=False)
    assert res.history["bar_strain_max"][0] == pytest.approx(eps, rel=1e-9)
    assert res.bar_sections[1, 0] == bar_section(0.1 * np.sqrt(eps / TARGET))


def test_the_cases_are_part_of_the_checkpoint_s_model(tmp_path):
    ck = tmp_path / "ck.npz"
    p1 = PAPER.replace(max_iterations=1)
    adapt(one_bar(), p1, cases=two_cases(), stimulus="daily", cycles=[3, 1], checkpoint=ck, progress=False)
    before = ck.read_bytes()
    for other in (dict(cases=two_cases(50.0, -81.0), stimulus="daily", cycles=[3, 1]),
                  dict(cases=two_cases(), stimulus="max"),
                  dict(cases=two_cases(), stimulus="daily", cycles=[1, 3]),
                  dict()):
        with pytest.raises(CheckpointError, match="was written for a different model or different parameters"):
            adapt(one_bar(), PAPER, checkpoint=ck, resume=True, progress=False, **other)
        assert ck.read_bytes() == before
    # cycles as floats and loads as integers are the same run: resumed to the end
    res = adapt(one_bar(), PAPER, cases=two_cases().astype(np.int64), stimulus="daily", cycles=[3.0, 1.0],
                checkpoint=ck, resume=True, progress=False)
    whole = adapt(one_bar(), PAPER, cases=two_cases(), stimulus="daily", cycles=[3, 1], progress=False)
    assert res.converged and res.iterations == whole.iterations
    np.testing.assert_array_equal(res.bar_sections, whole.bar_sections)


def test_the_shape_of_the_cases_is_part_of_the_checkpoint_s_model(tmp_path):
    """Two forces-only cases (2, n, 3) and one case with moments (1, n, 6) can hold the same bytes:
    a checkpoint of the one is not the other's."""
    ck = tmp_path / "ck.npz"
    s = bar_and_strip()
    forces = np.zeros((2, len(s.nodes), 3))
    forces[0, 1, 0], forces[0, 3, 0], forces[0, 4, 0] = 50.0, 15.0, 15.0
    forces[1] = 0.5 * forces[0]
    adapt(bar_and_strip(), PAPER.replace(max_iterations=1), cases=forces, checkpoint=ck, progress=False)
    with pytest.raises(CheckpointError, match="was written for a different model or different parameters"):
        adapt(bar_and_strip(), PAPER, cases=forces.reshape(1, len(s.nodes), 6), checkpoint=ck, resume=True,
              progress=False)


def test_solve_cases_carries_the_first_case_and_combines_the_strains():
    s = one_bar()
    s.set_bar_area(A0)
    r, entries = solve_cases(two_cases(), "max")(s)
    np.testing.assert_allclose(r.displacement[1], [50.0 * L / (E * A0), 0, 0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r.bar_strain, [-80.0 / (E * A0)], rtol=1e-9)
    assert r.shell_strain.shape == (0,) and r.beam_strain.shape == (0,)
    assert entries["compliance_Nmm"] == pytest.approx((50.0 ** 2 + 80.0 ** 2) * L / (E * A0), rel=1e-9)
    r1, e1 = solve_loads(s)
    assert r1.bar_strain[0] == pytest.approx(E0, rel=1e-9)
    assert e1["compliance_Nmm"] == pytest.approx(50.0 * E0 * L, rel=1e-9)
    assert e1["max_displacement_mm"] == pytest.approx(E0 * L, rel=1e-9)
    with pytest.raises(ParameterError, match="daily stimulus needs positive cycles per day for each of the 2 cases"):
        solve_cases(two_cases(), "daily")


# ------------------------------------------------------------------ the loop's own pieces
def test_state_counts_and_sizes():
    st = State([np.array([0, 255, -1], np.int16)], [np.zeros(0, np.int16)])
    assert st.solved == 0 and not st.done and not st.converged and st.rows == []
    r, t = st.sizes(0, PAPER)
    np.testing.assert_allclose(r, [0.1, 2.0, 0.001], rtol=1e-15)
    assert t.shape == (0,)
    st = State([np.zeros(0, np.int16)], [np.array([0, 255], np.int16)])
    r, t = st.sizes(0, PAPER)
    assert r.shape == (0,)
    np.testing.assert_allclose(t, [0.1, 10.0], rtol=1e-15)
    assert State([1], [1], rows=[{}]).done and not State([1, 2], [1, 2], rows=[{}]).done
    assert State([1], [1]).strain[0].shape == (0,) and State([1], [1]).strain[1].shape == (0,)


def test_next_sections_is_equation_1_snapped():
    """Bars at 0.1 mm: ε = 2500 µε doubles the area (r·√2 = 0.1414 mm, 5.59 steps -> 6), 1200 µε is
    lazy, 100 µε at the minimum removes the bar; a shell of section 40 at 2500 µε doubles."""
    st = State([np.array([0, 0, 0], np.int16)], [np.array([40], np.int16)],
               strain=(np.array([2500e-6, -1200e-6, 100e-6]), np.array([-2500e-6])))
    next_sections(st, PAPER)
    assert len(st.bar_sections) == 2 and len(st.shell_sections) == 2
    np.testing.assert_array_equal(st.bar_sections[1], [bar_section(0.1 * np.sqrt(2)), 0, -1])
    np.testing.assert_array_equal(st.shell_sections[1], [shell_section(2 * shell_thickness(40))])
    np.testing.assert_array_equal(st.bar_sections[0], [0, 0, 0])  # state 0 is kept as it was
    # no bars, or no shells: an empty state again, not shared with the one before
    st = State([np.zeros(0, np.int16)], [np.zeros(0, np.int16)], strain=(np.zeros(0), np.zeros(0)))
    next_sections(st, PAPER)
    assert st.bar_sections[1].shape == (0,) and st.shell_sections[1].shape == (0,)
    assert st.bar_sections[1] is not st.bar_sections[0] and st.shell_sections[1] is not st.shell_sections[0]


def test_one_step_by_hand():
    s = one_bar()
    st = State([np.array([0], np.int16)], [np.zeros(0, np.int16)])
    row = step(s, PAPER, st)
    assert row is st.rows[0] and row["iteration"] == 0 and st.solved == 1 and not st.converged
    assert row["converged"] is False and np.isnan(row["effective_change"])
    assert st.strain[0] == pytest.approx([E0], rel=1e-9) and st.strain[1].shape == (0,)
    np.testing.assert_array_equal(st.bar_sections[1], [K1])
    assert row["compliance_Nmm"] == pytest.approx(50.0 * E0 * L, rel=1e-9)
    assert row["residual"] <= row["residual_bound"]
    row = step(s, PAPER, st)  # state 1: the structure is sized as state 1 before the solve
    assert s.bar_area[0] == pytest.approx(np.pi * R1 ** 2, rel=1e-14)
    assert row["iteration"] == 1 and row["bars_unchanged"] == 0.0 and row["effective_change"] == 0.0
    assert st.strain[0] == pytest.approx([E1], rel=1e-9)
    row = step(s, PAPER, st)
    assert row["converged"] is True and st.converged is True and st.done and len(st.bar_sections) == 3


def test_the_limit_stops_the_updates():
    st = State([np.array([0], np.int16)], [np.zeros(0, np.int16)])
    p = PAPER.replace(max_iterations=1)
    iterate(one_bar(), p, st)
    assert st.solved == 2 and len(st.bar_sections) == 2 and not st.converged and st.done


def test_non_finite_strains_are_refused():
    def broken(structure):
        r, e = solve_loads(structure)
        r.bar_strain[:] = np.nan
        return r, e

    st = State([np.array([0], np.int16)], [np.zeros(0, np.int16)])
    with pytest.raises(FemurbookError, match="^the solve of iteration 0 gave non-finite strains$"):
        step(one_bar(), PAPER, st, broken)

    def broken_shells(structure):
        r, e = solve_loads(structure)
        r.shell_strain[:] = np.inf
        return r, e

    st = State([np.array([0], np.int16)], [np.array([0, 0], np.int16)])
    with pytest.raises(FemurbookError, match="non-finite strains"):
        step(bar_and_strip(), PAPER, st, broken_shells)


def test_the_stored_strain_is_a_copy():
    kept = {}

    def keep(structure):
        r, e = solve_loads(structure)
        kept["r"] = r
        return r, e

    st = State([np.array([0], np.int16)], [np.array([0, 0], np.int16)])
    step(bar_and_strip(), PAPER, st, keep)
    kept["r"].bar_strain[:] = 0.0
    kept["r"].shell_strain[:] = 0.0
    assert st.strain[0] == pytest.approx([E0], rel=1e-9) and st.strain[1] == pytest.approx([S0, S0], rel=1e-9)


def test_observers_are_called_in_order_with_the_state_and_the_row():
    calls = []
    st = State([np.array([0], np.int16)], [np.zeros(0, np.int16)])
    out = iterate(one_bar(), PAPER, st, solve_loads,
                  [lambda s, r: calls.append(("a", s, r)), lambda s, r: calls.append(("b", s, r))])
    assert out is st
    assert [(c[0], c[2]["iteration"]) for c in calls] == [("a", 0), ("b", 0), ("a", 1), ("b", 1), ("a", 2), ("b", 2)]
    assert all(c[1] is st for c in calls)
    assert all(c[2] is st.rows[c[2]["iteration"]] for c in calls)


# ------------------------------------------------------------------ the observers
def test_the_timer_splits_a_solve(monkeypatch):
    clock = Clock(10.0)
    monkeypatch.setattr(observers, "time", clock)
    timer = Timer(elapsed=4.0)  # 10 s now, 4 s before: the run started at 6 s
    assert timer.start == 6.0 and timer.solved_at == 6.0
    result = SimpleNamespace(timings={"assembly": 0.25, "factor": 0.5})
    got, entries = timer.solve(lambda s: (result, {"compliance_Nmm": 3.0}))(None)  # t = 11, solved at 12
    assert got is result and entries["compliance_Nmm"] == 3.0
    assert entries["solve_time_s"] == 1.0 and entries["wall_time_s"] == 6.0 and timer.solved_at == 12.0
    assert entries["assembly_time_s"] == 0.25 and entries["factor_time_s"] == 0.5
    assert all(np.isnan(entries[f"{k}_time_s"]) for k in SOLVER_TIMINGS if k not in ("assembly", "factor"))
    assert set(entries) == {"compliance_Nmm", "solve_time_s", "wall_time_s"} | {f"{k}_time_s" for k in SOLVER_TIMINGS}
    row = {}
    timer(None, row)  # 13 - 12
    assert row == {"update_time_s": 1.0}
    assert SOLVER_TIMINGS == ("assembly", "factor", "substitution", "recovery", "pattern", "analysis",
                              "numeric_factor")
    assert Timer().start == 14.0  # no time before


class Recorder:
    def __init__(self, *args):
        self.args, self.closed = args, False
        made.append(self)

    def __call__(self, state, row):
        pass

    def close(self):
        self.closed = True


made = []


def test_adapt_times_every_step_and_checkpoint(tmp_path, monkeypatch):
    """The clock ticks once a call: Timer start 0; each step solves 1 → 2 (+5 with a checkpoint:
    update 3, checkpoint 4 → 5), so the wall times are 2, 7, 12 and every split is 1 s."""
    monkeypatch.setattr(observers, "time", Clock())
    seen = []
    ck = tmp_path / "ck.npz"
    res = adapt(one_bar(), checkpoint=ck, progress=False, on_checkpoint=seen.append)
    h = res.history
    assert seen == [0, 1, 2]
    assert h["wall_time_s"].tolist() == [2.0, 7.0, 12.0] and h["solve_time_s"].tolist() == [1.0] * 3
    assert h["update_time_s"].tolist() == [1.0] * 3 and h["checkpoint_time_s"].tolist() == [1.0] * 3
    # the checkpoint was written once more at the end, with the last row's own write time
    back = read_checkpoint(ck)
    assert back.history["checkpoint_time_s"].tolist() == [1.0] * 3
    np.testing.assert_array_equal(back.bar_sections, res.bar_sections)
    assert back.converged is True
    # without a checkpoint: 3 ticks a step, no checkpoint times
    monkeypatch.setattr(observers, "time", Clock())
    h = adapt(one_bar(), progress=False).history
    assert h["wall_time_s"].tolist() == [2.0, 5.0, 8.0] and np.isnan(h["checkpoint_time_s"]).all()


def test_a_resumed_run_continues_the_clock_and_the_checkpoint(tmp_path, monkeypatch):
    ck = tmp_path / "ck.npz"
    monkeypatch.setattr(observers, "time", Clock())
    first = adapt(one_bar(), PAPER.replace(max_iterations=1), checkpoint=ck, progress=False)
    assert first.history["wall_time_s"].tolist() == [2.0, 7.0] and not first.converged
    monkeypatch.setattr(observers, "time", Clock(100.0))  # Timer start = 100 - 7 = 93
    seen = []
    res = adapt(one_bar(), PAPER.replace(max_iterations=3), checkpoint=ck, resume=True, progress=False,
                on_checkpoint=seen.append)
    assert seen == [2]  # only the new iteration is solved
    assert res.history["wall_time_s"].tolist() == [2.0, 7.0, 102.0 - 93.0]
    whole = adapt(one_bar(), PAPER.replace(max_iterations=3), progress=False)
    np.testing.assert_array_equal(res.bar_sections, whole.bar_sections)
    np.testing.assert_array_equal(res.bar_sections, [[0], [K1], [K1]])
    assert res.converged and res.iterations == 2 and res.bar_strain == pytest.approx([E1], rel=1e-9)
    for c in ("iteration", "effective_bars", "bar_strain_max", "bars_unchanged", "converged", "compliance_Nmm"):
        np.testing.assert_array_equal(res.history[c], whole.history[c])
    # resuming a finished run again solves nothing more
    seen.clear()
    again = adapt(one_bar(), PAPER.replace(max_iterations=3), checkpoint=ck, resume=True, progress=False,
                  on_checkpoint=seen.append)
    assert seen == [] and again.iterations == 2 and again.converged
    np.testing.assert_array_equal(again.bar_sections, whole.bar_sections)


def test_a_checkpoint_of_the_start_state_alone_resumes_from_iteration_0(tmp_path, monkeypatch):
    """A checkpoint with no solved state (history empty, state 0 only) runs the whole loop, timed
    from 0 s: the wall times 2, 5, 8 of a fresh run on the one-tick clock."""
    from femurbook.method.checkpoint import _write_checkpoint, model_fingerprint
    from femurbook.method.states import StatesLog

    ck = tmp_path / "ck.npz"
    b0, s0 = np.array([0], np.int16), np.zeros(0, np.int16)
    fp = model_fingerprint(one_bar(), PAPER, b0, s0)
    _write_checkpoint(ck, fp, StatesLog.fresh(ck, 1), PAPER, [], [b0], [s0], (np.zeros(1), np.zeros(0)), False)
    monkeypatch.setattr(observers, "time", Clock())
    seen = []
    res = adapt(one_bar(), PAPER.replace(max_iterations=1), checkpoint=ck, resume=True, progress=False,
                on_checkpoint=seen.append)
    assert seen == [0, 1] and res.history["wall_time_s"].tolist() == [2.0, 7.0]
    np.testing.assert_array_equal(res.bar_sections, [[0], [K1]])


def test_a_one_file_checkpoint_resumes_into_a_states_file(tmp_path):
    """A checkpoint of format 1 (every state in the .npz) after iteration 1 of the bar resumes to
    the uninterrupted end, and the run goes on in the current format with all three states in its states file."""
    from _format2_structures import as_format1
    from femurbook.method.checkpoint import _read_checkpoint

    ck = tmp_path / "run.npz"
    adapt(one_bar(), PAPER.replace(max_iterations=1), checkpoint=ck, progress=False)
    as_format1(ck, one_bar(), [L])
    assert _read_checkpoint(ck)[1] is None  # one file: no states log
    resumed = adapt(one_bar(), PAPER, checkpoint=ck, resume=True, progress=False)
    np.testing.assert_array_equal(resumed.bar_sections, [[0], [K1], [K1]])
    assert resumed.converged and resumed.iterations == 2
    back, log = _read_checkpoint(ck)
    assert log.blocks == [3]
    np.testing.assert_array_equal(back.bar_sections, [[0], [K1], [K1]])


def test_a_resumed_run_appends_only_its_new_states(tmp_path):
    """States 0 and 1 are written after iteration 0 (one block of 2); the resumed run adds state 2
    (a block of 1) to the same states file."""
    from femurbook.method.checkpoint import _read_checkpoint

    ck = tmp_path / "ck.npz"
    adapt(one_bar(), PAPER.replace(max_iterations=1), checkpoint=ck, progress=False)
    assert _read_checkpoint(ck)[1].blocks == [2]
    adapt(one_bar(), PAPER.replace(max_iterations=3), checkpoint=ck, resume=True, progress=False)
    assert _read_checkpoint(ck)[1].blocks == [2, 1]


def test_a_run_finished_at_its_limit_resumed_at_the_same_limit_solves_nothing(tmp_path):
    ck = tmp_path / "ck.npz"
    adapt(one_bar(), PAPER.replace(max_iterations=1), checkpoint=ck, progress=False)
    seen = []
    res = adapt(one_bar(), PAPER.replace(max_iterations=1), checkpoint=ck, resume=True, progress=False,
                on_checkpoint=seen.append)
    assert seen == [] and res.iterations == 1 and not res.converged
    np.testing.assert_array_equal(res.bar_sections, [[0], [K1]])


def test_bars_and_shells_resume_to_the_uninterrupted_end(tmp_path):
    ck = tmp_path / "ck.npz"
    adapt(bar_and_strip(), PAPER.replace(max_iterations=1), checkpoint=ck, progress=False)
    res = adapt(bar_and_strip(), checkpoint=ck, resume=True, progress=False)
    assert res.converged and res.iterations == 2
    np.testing.assert_array_equal(res.bar_sections, [[0], [K1], [K1]])
    np.testing.assert_array_equal(res.shell_sections, [[0, 0], [KS1, KS1], [KS1, KS1]])
    np.testing.assert_allclose(res.shell_strain, [S1, S1], rtol=1e-9)
    np.testing.assert_allclose(res.bar_strain, [E1], rtol=1e-9)


def test_resume_without_a_checkpoint_file_or_without_resume_starts_afresh(tmp_path):
    ck = tmp_path / "ck.npz"
    seen = []
    res = adapt(one_bar(), checkpoint=ck, resume=True, progress=False, on_checkpoint=seen.append)
    assert seen == [0, 1, 2] and res.iterations == 2
    seen.clear()
    adapt(one_bar(), checkpoint=ck, resume=False, progress=False, on_checkpoint=seen.append)
    assert seen == [0, 1, 2]
    seen.clear()
    adapt(one_bar(), checkpoint=ck, progress=False, on_checkpoint=seen.append)  # resume is off unless asked
    assert seen == [0, 1, 2]
    seen.clear()
    adapt(one_bar(), resume=True, progress=False, on_checkpoint=seen.append)  # no checkpoint: none written
    assert seen == []


def interrupted(ck, max_iterations, at):
    """A run stopped by KeyboardInterrupt after the checkpoint of iteration ``at``."""
    def stop(i):
        if i == at:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        adapt(one_bar(), PAPER.replace(max_iterations=max_iterations), checkpoint=ck, progress=False,
              on_checkpoint=stop)


def test_an_interrupted_run_resumes_to_the_uninterrupted_end(tmp_path):
    ck = tmp_path / "ck.npz"
    interrupted(ck, 5, 0)
    kept = read_checkpoint(ck)
    assert len(kept.history["iteration"]) == 1 and len(kept.bar_sections) == 2  # state 1 computed, not yet solved
    np.testing.assert_array_equal(kept.bar_sections, [[0], [K1]])
    assert not np.isnan(kept.history["checkpoint_time_s"]).any()  # close wrote it once more
    res = adapt(one_bar(), PAPER.replace(max_iterations=5), checkpoint=ck, resume=True, progress=False)
    np.testing.assert_array_equal(res.bar_sections, [[0], [K1], [K1]])
    assert res.converged and res.iterations == 2


def test_resume_at_or_below_the_checkpoint_s_iterations(tmp_path):
    ck = tmp_path / "ck.npz"
    interrupted(ck, 5, 1)  # iterations 0 and 1 solved, state 2 computed
    assert len(read_checkpoint(ck).bar_sections) == 3
    # max_iterations = 1: the run is at its limit, state 2 is dropped, nothing is solved
    seen = []
    res = adapt(one_bar(), PAPER.replace(max_iterations=1), checkpoint=ck, resume=True, progress=False,
                on_checkpoint=seen.append)
    assert seen == [] and res.iterations == 1 and not res.converged
    np.testing.assert_array_equal(res.bar_sections, [[0], [K1]])
    assert res.bar_strain == pytest.approx([E1], rel=1e-9)
    with pytest.raises(ParameterError, match=r"^the checkpoint .*ck2\.npz holds 2 iterations, more than "
                                             r"max_iterations = 1: continue it with max_iterations >= 2$"):
        interrupted(ck2 := tmp_path / "ck2.npz", 5, 2) or adapt(
            one_bar(), PAPER.replace(max_iterations=1), checkpoint=ck2, resume=True, progress=False)


def test_adapt_hands_progress_and_checkpointing_their_arguments(tmp_path, monkeypatch):
    made.clear()
    monkeypatch.setattr(adaptation, "Progress", Recorder)
    ck = tmp_path / "ck.npz"
    adapt(one_bar(), PAPER.replace(max_iterations=1), checkpoint=ck, desc="the bar", progress=False)
    assert made[-1].args == (1, 0, "the bar", False) and made[-1].closed
    adapt(one_bar(), PAPER.replace(max_iterations=4), checkpoint=ck, resume=True)
    assert made[-1].args == (4, 1, "adapting", True) and made[-1].closed  # two rows solved: one update done
    made.clear()

    class Saving(Recorder):
        def close(self, state):
            self.closed = state

    monkeypatch.setattr(adaptation, "Checkpointing", Saving)
    ck2 = tmp_path / "ck2.npz"
    hook = print
    adapt(one_bar(), PAPER.replace(max_iterations=1), checkpoint=ck2, on_checkpoint=hook, progress=False)
    saving = made[-1]
    path, fp, log, params, on = saving.args
    assert path == ck2 and len(fp) == 64 and params == PAPER.replace(max_iterations=1) and on is hook
    assert log.rows == 0 and isinstance(saving.closed, State) and saving.closed.solved == 2


def test_progress_counts_the_updates(capsys, monkeypatch):
    from tqdm import tqdm

    monkeypatch.setattr(tqdm, "monitor_interval", 0)  # no monitor thread
    bar = Progress(5, 1, "the bar", True)
    try:
        _progress_checks(bar)
    finally:
        bar.close()
    err = capsys.readouterr().err
    assert "the bar" in err and "3/5" in err
    quiet = Progress(5, 0, "q", False)
    assert quiet.bar.disable
    quiet.close()
    assert "q:" not in capsys.readouterr().err


def _progress_checks(bar):
    assert bar.bar.total == 5 and bar.bar.n == 1 and bar.bar.desc == "the bar" and not bar.bar.disable
    bar(None, {"iteration": 0, "effective_bars": 7, "bars_unchanged": np.nan})
    assert bar.bar.n == 1 and bar.bar.postfix == "effective_bars=7, unchanged=-"
    bar(None, {"iteration": 1, "effective_bars": 6, "bars_unchanged": 0.25})
    assert bar.bar.n == 2 and bar.bar.postfix == "effective_bars=6, unchanged=0.250"
    bar(None, {"iteration": 2, "effective_bars": 6, "bars_unchanged": 1.0})
    assert bar.bar.n == 3 and bar.bar.postfix == "effective_bars=6, unchanged=1.000"
    assert bar.bar.unit == "it" and bar.bar.leave is True


def test_checkpointing_writes_after_every_step_and_once_more_at_the_end(tmp_path, monkeypatch):
    from femurbook.method.states import StatesLog

    ck = tmp_path / "ck.npz"
    saving = Checkpointing(ck, "f" * 64, StatesLog.fresh(ck, 1), PAPER)
    st = State([np.array([0], np.int16)], [np.zeros(0, np.int16)])
    saving.close(st)
    assert not ck.exists() and saving.untimed == -1  # nothing written yet: nothing to time
    step(one_bar(), PAPER, st)
    saving.close(st)
    assert not ck.exists()  # a row solved but not yet checkpointed is not written by close
    writes = []
    real = saving._write
    monkeypatch.setattr(saving, "_write", lambda state: (writes.append(len(state.rows)), real(state)))
    saving(st, st.rows[-1])
    assert saving.untimed == 1 and writes == [1] and ck.exists()
    assert np.isnan(read_checkpoint(ck, "f" * 64).history["checkpoint_time_s"][0])
    saving.close(st)
    assert writes == [1, 1] and read_checkpoint(ck).history["checkpoint_time_s"][0] >= 0.0
    step(one_bar(), PAPER, st)  # a row not yet checkpointed: close does not write it
    saving.close(st)
    assert writes == [1, 1] and len(read_checkpoint(ck).history["iteration"]) == 1

    def full(state):
        raise FemurbookError("no space left")

    monkeypatch.setattr(saving, "_write", full)
    saving.untimed = len(st.rows)
    saving.close(st)  # the failure keeps the checkpoint before
    assert len(read_checkpoint(ck).history["iteration"]) == 1


# ------------------------------------------------------------------ the stimulus of several cases
def test_max_stimulus_keeps_the_sign_of_the_largest():
    e = np.array([[1e-3, -4e-3, 2e-3, 5e-4], [-2e-3, 3e-3, -2e-3, 5e-4], [1.5e-3, 1e-3, 0.0, -6e-4]])
    got = combine_strains(e, "max")
    np.testing.assert_array_equal(got, [-2e-3, -4e-3, 2e-3, -6e-4])  # column 3: the first case on a tie
    assert combine_strains(e) .tolist() == got.tolist()  # "max" is the default
    assert combine_strains(np.zeros((2, 0)), "daily").shape == (0,)  # no elements: nothing to check
    assert STIMULI == ("max", "daily")


def test_daily_stimulus_by_hand():
    e = np.array([[1e-3, -2e-3], [-2e-3, 1e-3]])
    # m = 4, cycles 1 and 3: |ε| = ((1·1⁴ + 3·2⁴)/4)^(1/4) mε = (49/4)^(1/4) and ((1·2⁴ + 3·1⁴)/4)^(1/4) = (19/4)^(1/4)
    got = combine_strains(e, "daily", cycles=[1, 3])
    np.testing.assert_allclose(got, [-(49 / 4) ** 0.25 * 1e-3, -(19 / 4) ** 0.25 * 1e-3], rtol=1e-13)
    # column 1: the first case contributes 16, the second 3: its sign (-) wins
    assert DAILY_EXPONENT == 4.0  # Beaupré, Orr & Carter 1990 use m = 4
    sq = combine_strains(e, "daily", cycles=[1, 1], exponent=2.0)  # m = 2: the root mean square
    np.testing.assert_allclose(np.abs(sq), [np.sqrt(2.5e-6)] * 2, rtol=1e-13)
    one = combine_strains(e, "daily", cycles=[1, 1], exponent=1)  # m = 1 is allowed: the mean of |ε|
    np.testing.assert_allclose(one, [-1.5e-3, -1.5e-3], rtol=1e-13)  # an exact tie of contributions: the first
    pos = combine_strains(np.array([[3e-3], [1e-3]]), "daily", cycles=[1, 1])
    assert pos[0] == pytest.approx(41 ** 0.25 * 1e-3, rel=1e-13)
    zero = combine_strains(np.array([[0.0], [-0.0]]), "daily", cycles=[1, 1])
    assert zero[0] == 0.0 and not np.signbit(zero[0])  # no strain: +0, not -0


@pytest.mark.parametrize("strains, method, kw, message", [
    (np.zeros(3), "max", {}, r"^strains must be \(cases, elements\), got shape \(3,\)$"),
    (np.zeros((1, 2, 3)), "max", {}, r"^strains must be \(cases, elements\), got shape \(1, 2, 3\)$"),
    (np.zeros((2, 1)), "mean", {}, r"^stimulus must be one of max, daily, got 'mean'$"),
    (np.zeros((2, 1)), "daily", {}, r"^the daily stimulus needs positive cycles per day for each of the 2 cases$"),
    (np.zeros((2, 1)), "daily", {"cycles": [1.0]}, "for each of the 2 cases"),
    (np.zeros((2, 1)), "daily", {"cycles": [1.0, 0.0]}, "for each of the 2 cases"),
    (np.zeros((2, 1)), "daily", {"cycles": [1.0, -1.0]}, "for each of the 2 cases"),
    (np.zeros((2, 1)), "daily", {"cycles": [1.0, np.inf]}, "for each of the 2 cases"),
    (np.zeros((2, 1)), "daily", {"cycles": [np.nan, 1.0]}, "for each of the 2 cases"),
    (np.zeros((2, 1)), "daily", {"cycles": [1.0, 1.0], "exponent": 0.5},
     r"^the daily-stimulus exponent must be >= 1, got 0\.5$"),
    (np.zeros((2, 1)), "daily", {"cycles": [1.0, 1.0], "exponent": np.inf}, "exponent must be >= 1, got inf"),
    (np.zeros((2, 1)), "daily", {"cycles": [1.0, 1.0], "exponent": np.nan}, "exponent must be >= 1, got nan"),
])
def test_stimulus_refusals(strains, method, kw, message):
    with pytest.raises(ParameterError, match=message):
        combine_strains(strains, method, **kw)


def test_daily_exponent_just_above_one_is_accepted():
    got = combine_strains(np.array([[1e-3], [1e-3]]), "daily", cycles=[1.0, 2.0], exponent=1.0)
    assert got[0] == pytest.approx(1e-3, rel=1e-14)  # a single strain is its own stimulus for any m


# ------------------------------------------------------------------ the preset of Phillips et al. 2015
def test_preset_values_from_the_paper():
    """Phillips, Villette & Modenese 2015, p. 51: 255 bar sections equally spaced in area between
    radii 0.1 and 2 mm plus a 1 µm near-zero one; shells 0.1-8 mm in 256 sections; Equation 5's
    damping 1/2 (T(i+1) = T(i)/2·(1 + |ε|/ε_t)). p. 50: target 1250 µε, lazy 1000-1500 µε, 250 µε."""
    p = presets.parameters("phillips2015")
    b, s = p.bar_radius, p.shell_thickness
    assert (b.minimum, b.maximum, b.sections, b.near_zero, b.spacing) == (0.1, 2.0, 255, 0.001, "area")
    assert (s.minimum, s.maximum, s.sections, s.near_zero, s.spacing) == (0.1, 8.0, 256, None, "radius")
    assert p.shell_relaxation == 0.5 and p.mechanostat.target_strain == 1250e-6
    assert p.mechanostat.lazy_zone == (1000e-6, 1500e-6) and p.mechanostat.resorption_strain == 250e-6
    # what the paper does not set is the package's: the convergence test and the iteration limit (p. 50)
    assert (p.unchanged_fraction, p.effective_change, p.max_iterations) == (0.99, 0.001, 100)
    assert p.initial_bar_radius == 0.1 and p.initial_shell_thickness == 0.1  # p. 47
    assert presets.PRESETS == {"phillips2015": presets.PHILLIPS_2015}
    pr = presets.preset("phillips2015")
    assert pr.name == "phillips2015" and pr.params is p
    assert pr.citation == "Phillips, Villette & Modenese 2015, International Biomechanics 2:43-61"


def test_preset_settings_table():
    """Each setting with its page in the paper (the table of the module's docstring)."""
    table = {n: (v, w) for n, v, w, _ in presets.PHILLIPS_2015_SETTINGS}
    assert table["bar radius limits"] == ("0.1-2 mm", "p. 51")
    assert table["near-zero bar radius"] == ("1 µm (0.001 mm)", "p. 51, Equation 6")
    assert table["target strain"] == ("1250 µε, the centre of the lazy zone", "p. 50")
    assert table["initial sizes"] == ("radius 0.1 mm, thickness 0.1 mm", "p. 47")
    assert table["shell thickness limits"][0] == "0.1-8 mm, 256 sections, equally spaced"
    assert table["bar update"] == ("A(i+1) = A(i)·|ε|/ε(target) outside the lazy zone", "p. 50, Equation 4")
    assert table["shell update"][1] == "p. 50, Equation 5; reason p. 51"
    assert table["strain zones"] == ("dead 0-250 µε, resorption 250-1000 µε, lazy 1000-1500 µε, apposition above "
                                     "1500 µε", "p. 50, Equation 3 (Frost 2003; Phillips 2012)")
    assert table["material"] == ("E = 18000 MPa, ν = 0.3, every element", "p. 47 (Turner et al. 1999)")
    assert table["bars"][:2] == ("every internal node joined to its sixteen nearest neighbours", "p. 47")
    assert len(table) == 14 and presets.PHILLIPS_2015.settings is presets.PHILLIPS_2015_SETTINGS
    assert presets.PHILLIPS_2015.unread is presets.PHILLIPS_2015_UNREAD and len(presets.PHILLIPS_2015_UNREAD) == 5


def test_preset_describe_lays_out_every_setting():
    pr = presets.Preset("x", "A. Author 2000", PAPER, (("a", "1 mm", "p. 2", "same"), ("b", "2", "p. 3", "other")),
                        ("the loads",))
    assert pr.describe() == ("x: A. Author 2000\n  a: 1 mm (p. 2; same)\n  b: 2 (p. 3; other)\n"
                             "  not stated or not read: the loads")
    text = presets.preset("phillips2015").describe().splitlines()
    assert text[0] == "phillips2015: Phillips, Villette & Modenese 2015, International Biomechanics 2:43-61"
    assert text[1] == "  bar radius limits: 0.1-2 mm (p. 51; as the package's default)"
    assert len(text) == 1 + 14 + 5 and all(t.startswith("  not stated or not read: ") for t in text[15:])


@pytest.mark.parametrize("name", ["phillips2020", ["phillips2015"], None])
def test_an_unknown_preset_is_named(name):
    with pytest.raises(ParameterError, match=r"^unknown preset .*; choose from phillips2015$"):
        presets.preset(name)
    with pytest.raises(ParameterError, match="unknown preset"):
        presets.parameters(name)


def test_the_preset_s_run_json_round_trip():
    p = presets.parameters("phillips2015")
    assert type(p).from_dict(json.loads(json.dumps(p.to_dict()))) == p
