"""Known answers for femurbook.method, one for each mutant that the other tests let through
(benchmarks/results/mutation.txt). Every expected value is worked out here by hand."""
import numpy as np
import pytest

from femurbook import Structure
from femurbook.errors import CheckpointError, FemurbookError, ParameterError
from femurbook.method.adaptation import adapt
from femurbook.method.checkpoint import read_checkpoint
from femurbook.method.mechanostat import PAPER
from femurbook.method.network import radius_bars
from femurbook.method.record import AdaptationResult
from femurbook.method.sections import SizeLimits


def tripod(P=30.0):
    """Apex on three bars (mm, N): a statically determinate space truss."""
    th = np.radians([0, 120, 240])
    nodes = np.vstack([[0, 0, 40.0], np.column_stack([40 * np.cos(th), 40 * np.sin(th), np.zeros(3)])])
    s = Structure(nodes)
    s.add_bars([[0, 1], [0, 2], [0, 3]], area=np.pi * 0.01)
    s.fix([1, 2, 3])
    s.add_load([0], [0.0, 0.0, -P])
    return s


def test_margin_in_section_steps():
    """The paper's radii: step 1.9/255 mm from 0.1 mm. On a section the margin is 1/2, half-way
    between two it is 0, a quarter step past one it is 1/4."""
    lim = SizeLimits(0.1, 2.0, 256)
    h = 1.9 / 255
    got = lim.margin([0.1, 0.1 + 0.5 * h, 0.1 + 10.25 * h, 2.0, 0.1 + 3.75 * h])
    np.testing.assert_allclose(got, [0.5, 0.0, 0.25, 0.5, 0.25], atol=1e-9)


@pytest.mark.parametrize("radius", [0.0, -1.0, np.inf, np.nan])
def test_radius_bars_needs_a_positive_finite_radius(radius):
    pts = np.random.default_rng(0).random((10, 3))
    with pytest.raises(FemurbookError, match="radius must be positive and finite, got"):
        radius_bars(pts, radius)


def test_read_checkpoint_refuses_another_fingerprint(tmp_path):
    ck = tmp_path / "ck.npz"
    adapt(tripod(), PAPER.replace(max_iterations=1), checkpoint=ck, progress=False)
    assert read_checkpoint(ck).iterations == 1  # without a fingerprint: read as it is
    with pytest.raises(CheckpointError, match="was written for a different model or different parameters"):
        read_checkpoint(ck, "0" * 64)


def test_result_load_names_a_foreign_file(tmp_path):
    p = tmp_path / "other.npz"
    np.savez(p, something=np.zeros(3))
    with pytest.raises(CheckpointError, match=r"other.npz is not a femurbook adaptation result \(missing"):
        AdaptationResult.load(p)


def test_message_quotes_the_last_state():
    """Three states; the message reads the last row's counts, not the first's or the second's."""
    history = {"effective_bars": np.array([3, 2, 1]), "bars_unchanged": np.array([0.1, 0.2, 0.5]),
               "shells_unchanged": np.array([0.3, 0.4, 0.25]), "effective_change": np.array([0.0, 0.5, 0.125])}
    sections = np.zeros((3, 4), np.int16)
    done = AdaptationResult(PAPER, history, sections, np.zeros((3, 0), np.int16), np.zeros(4), np.zeros(0), True)
    assert done.message() == "converged after 2 iterations: 1 effective bars of 4"
    stopped = AdaptationResult(PAPER.replace(max_iterations=2), history, sections, np.zeros((3, 0), np.int16),
                               np.zeros(4), np.zeros(0), False)
    assert stopped.message() == ("NOT converged: stopped at the maximum of 2 iterations (50.00% of bars and "
                                 "25.00% of shells unchanged, effective bar count changing by 12.500%)")


# ------------------------------------------------------------------ the shell rule with its exponent
def shell_section(t):
    """Thickness t snapped to the 256 shell sections 0.1 + 9.9 k/255 mm (round half up)."""
    k = np.floor((t - 0.1) / (9.9 / 255) + 0.5)
    return 0.1 + 9.9 * k / 255


def test_shell_update_by_hand():
    from femurbook.method.mechanostat import update_shell_thickness

    t = 0.1 + 9.9 * np.array([30, 150, 30, 40]) / 255  # on sections: 1.265, 5.924, 1.265, 1.653 mm
    e = np.array([2500e-6, 2500e-6, -625e-6, 1200e-6])  # factor 2, 2, 1/2 and the lazy zone
    linear = update_shell_thickness(t, e, PAPER)
    np.testing.assert_allclose(linear, [shell_section(2 * t[0]), 10.0, shell_section(0.5 * t[2]), t[3]],
                               rtol=1e-12)  # 2 × 5.924 mm is clipped to the 10 mm maximum
    root = update_shell_thickness(t, e, PAPER.replace(shell_exponent=0.5))
    np.testing.assert_allclose(root, [shell_section(np.sqrt(2.0) * t[0]), shell_section(np.sqrt(2.0) * t[1]),
                                      shell_section(np.sqrt(0.5) * t[2]), t[3]], rtol=1e-12)
    with pytest.raises(ParameterError, match=r"shell strain must have shape \(4,\) to match the sizes"):
        update_shell_thickness(t, e[:3], PAPER)


# ------------------------------------------------------------------ bars or beams as trabeculae
def _beam_tripod():
    s = tripod()
    beams = Structure(s.nodes)
    beams.add_beams(np.array([[0, 1], [0, 2], [0, 3]]), radius=0.1)
    return beams


def test_trabecular_kind_and_lengths():
    from femurbook.method.record import _set_radius, trabecular_lengths, trabeculae

    bars, beams = tripod(), _beam_tripod()
    assert trabeculae(bars) == "bars" and trabeculae(beams) == "beams"
    np.testing.assert_allclose(trabecular_lengths(bars), np.full(3, 40 * np.sqrt(2)), rtol=1e-14)
    both = tripod()
    both.add_beams(np.array([[1, 2]]), radius=0.1)
    with pytest.raises(FemurbookError, match="^adapt re-sizes one trabecular element kind: this structure has both"):
        trabeculae(both)
    # beams only: the beam lengths (a beam from the apex to one foot and one between two feet)
    s = Structure(tripod().nodes)
    s.add_beams(np.array([[0, 1], [1, 2]]), radius=0.1)
    np.testing.assert_allclose(trabecular_lengths(s), [40 * np.sqrt(2), 40 * np.sqrt(3)], rtol=1e-14)
    _set_radius(s, "beams", np.array([0.5, 0.25]))
    np.testing.assert_array_equal(s.beam_radius, [0.5, 0.25])
    _set_radius(bars, "bars", np.array([0.5, 0.25, 2.0]))
    np.testing.assert_allclose(bars.bar_area, np.pi * np.array([0.25, 0.0625, 4.0]), rtol=1e-15)


# ------------------------------------------------------------------ a run's record by hand
def tripod_strain(P=30.0, E=18000.0, r=0.1):
    """Each bar of the tripod carries N = P/(3 cos 45°) = √2 P/3 in compression: ε = N/(E π r²)."""
    return np.sqrt(2.0) * P / 3.0 / (E * np.pi * r * r)


def test_tripod_run_record_by_hand(tmp_path):
    import zipfile

    from femurbook.method.record import HISTORY_COLUMNS, history_csv

    ck = tmp_path / "ck.npz"
    params = PAPER.replace(max_iterations=1)
    res = adapt(tripod(), params, checkpoint=ck, progress=False)
    assert res.params == params and res.iterations == 1 and list(res.history) == list(HISTORY_COLUMNS)
    # every state's sections as int16 (the class's promise), three bars and no shells
    assert res.bar_sections.dtype == np.int16 and res.bar_sections.shape == (2, 3)
    assert res.shell_sections.dtype == np.int16 and res.shell_sections.shape == (2, 0)
    assert res.shell_area.shape == (0,)
    assert all(len(v) == 2 for v in res.history.values())
    h = res.history
    e0 = tripod_strain()
    assert h["iteration"].tolist() == [0, 1]
    for q in ("p05", "p50", "p95", "max"):  # the three bars carry the same strain
        assert h[f"bar_strain_{q}"][0] == pytest.approx(e0, rel=1e-9)
    assert h["trabecular_volume_mm3"][0] == pytest.approx(3 * np.pi * 0.01 * 40 * np.sqrt(2), rel=1e-12)
    assert np.isnan(h["shell_strain_p50"][0]) and h["cortical_volume_mm3"][0] == 0.0
    # the rule: r² grows by |ε|/ε(target), r = 0.1·√(ε/1250 µε) snapped to the bar sections
    r1 = 0.1 * np.sqrt(e0 / 1250e-6)
    k = np.floor((r1 - 0.1) / (1.9 / 255) + 0.5)
    np.testing.assert_allclose(res.bar_radius, np.full(3, 0.1 + 1.9 * k / 255), rtol=1e-12)
    assert h["bar_strain_max"][1] == pytest.approx(tripod_strain(r=res.bar_radius[0]), rel=1e-9)
    # a row is plain Python numbers
    row = res.row(0)
    assert type(row["iteration"]) is int and type(row["bar_strain_max"]) is float
    assert row["iteration"] == 0 and row["bar_strain_max"] == pytest.approx(e0, rel=1e-9)
    # the checkpoint is stored as it is (fast to rewrite), a saved result deflated
    with zipfile.ZipFile(ck) as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_STORED}
    saved = res.save(tmp_path / "r.npz", geometry=np.arange(3.0))
    with zipfile.ZipFile(saved) as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
        assert "geometry.npy" in z.namelist() and "history_bar_strain_max.npy" in z.namelist()
    back = AdaptationResult.load(saved)
    assert back.params == params and back.converged == res.converged
    np.testing.assert_array_equal(back.bar_sections, res.bar_sections)
    np.testing.assert_allclose(back.bar_length, np.full(3, 40 * np.sqrt(2)), rtol=1e-15)
    assert back.shell_area.shape == (0,) and back.shell_strain.shape == (0,)
    np.testing.assert_allclose(back.bar_strain, np.full(3, -tripod_strain(r=res.bar_radius[0])), rtol=1e-9)
    assert type(back.converged) is bool
    for c in HISTORY_COLUMNS:
        np.testing.assert_array_equal(back.history[c], res.history[c])
    # the CSV: the columns, then one line per state; integers as integers, floats as repr
    lines = history_csv(res, tmp_path / "h.csv").read_text().splitlines()
    assert lines[0] == ",".join(HISTORY_COLUMNS) and len(lines) == 3
    first = dict(zip(HISTORY_COLUMNS, lines[1].split(",")))
    assert first["iteration"] == "0" and first["effective_bars"] == "3" and first["converged"] == "0"
    assert float(first["bar_strain_max"]) == h["bar_strain_max"][0]
    assert first["bar_strain_max"] == repr(float(h["bar_strain_max"][0]))


def test_result_files_that_are_not_results(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint at .*missing.npz"):
        AdaptationResult.load(tmp_path / "missing.npz")
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, params=np.array([{"a": 1}], dtype=object))  # an object array needs pickle to read
    with pytest.raises(CheckpointError, match="pickled.npz is corrupted or not a femurbook checkpoint"):
        AdaptationResult.load(pickled)


def test_a_converged_result_reads_back_converged(tmp_path):
    """The tripod is statically determinate: one update puts every bar in the lazy zone, the
    next changes nothing, so it converges after two iterations."""
    res = adapt(tripod(), PAPER, progress=False)
    assert res.converged is True and res.iterations == 2
    back = AdaptationResult.load(res.save(tmp_path / "r.npz"))
    assert back.converged is True and back.iterations == 2


def test_parameters_round_trip_through_a_dict():
    from femurbook.method.mechanostat import AdaptationParameters, Mechanostat

    p = AdaptationParameters(mechanostat=Mechanostat(target_strain=1100e-6), unchanged_fraction=0.95,
                             bar_radius=SizeLimits(0.1, 1.5, 128, near_zero=0.001),
                             shell_thickness=SizeLimits(0.1, 8.0, 64), max_iterations=7, shell_exponent=0.5)
    back = AdaptationParameters.from_dict(p.to_dict())
    assert back == p
    assert back.bar_radius.sections == 128 and back.shell_thickness.maximum == 8.0
    assert back.unchanged_fraction == 0.95 and back.max_iterations == 7 and back.shell_exponent == 0.5
    d = p.to_dict()
    del d["bar_radius"]
    with pytest.raises(ParameterError, match="not a valid set of adaptation parameters: 'bar_radius'"):
        AdaptationParameters.from_dict(d)


# ------------------------------------------------------------------ parameters: every check names itself
BAD_PARAMETERS = [
    (dict(mechanostat="paper"), "mechanostat must be a Mechanostat"),
    (dict(bar_radius="0.1-2"), "bar_radius and shell_thickness must be SizeLimits"),
    (dict(shell_thickness="0.1-10"), "bar_radius and shell_thickness must be SizeLimits"),
    (dict(bar_radius=SizeLimits(0.1, 2.0, 256)), r"bar_radius limits need a near_zero radius \(removed bars keep"),
    (dict(unchanged_fraction="most"), "unchanged_fraction must be a number, got 'most'"),
    (dict(unchanged_fraction=0.0), "unchanged_fraction must be a fraction between 0 and 1, got 0.0"),
    (dict(unchanged_fraction=1.0), "unchanged_fraction must be a fraction between 0 and 1, got 1.0"),
    (dict(effective_change=1.5), "effective_change must be a fraction between 0 and 1, got 1.5"),
    (dict(max_iterations=True), "max_iterations must be a whole number >= 1, got True"),
    (dict(max_iterations=2.5), "max_iterations must be a whole number >= 1, got 2.5"),
    (dict(max_iterations=0), "max_iterations must be a whole number >= 1, got 0"),
    (dict(initial_bar_radius=-1.0), "initial_bar_radius must be positive and finite, got -1.0"),
    (dict(initial_shell_thickness=0.0), "initial_shell_thickness must be positive and finite, got 0.0"),
    (dict(initial_bar_radius=2.5), "initial_bar_radius 2.5 must lie within the limits 0.1-2 mm"),
    (dict(initial_shell_thickness=0.05), "initial_shell_thickness 0.05 must lie within the limits 0.1-10 mm"),
    (dict(shell_exponent=-0.5), "shell_exponent must be positive and finite, got -0.5"),
    (dict(shell_exponent=1.5), r"shell_exponent must lie in \(0, 1\], got 1.5: above 1 the shell update overshoots "
                               r"further than the paper's linear rule \(1\) and diverges for shells in bending"),
]


@pytest.mark.parametrize("change, message", BAD_PARAMETERS)
def test_bad_parameters_are_named(change, message):
    from femurbook.method.mechanostat import AdaptationParameters

    with pytest.raises(ParameterError, match="^" + message):
        AdaptationParameters(**change)


def test_parameters_are_stored_as_numbers():
    """Numbers given as text or NumPy scalars are stored as float and int; the ends of the size
    limits are valid start sizes."""
    from femurbook.method.mechanostat import AdaptationParameters

    p = AdaptationParameters(unchanged_fraction="0.95", effective_change="0.002", max_iterations=np.int64(7),
                             initial_bar_radius="2.0", initial_shell_thickness="10", shell_exponent="0.5")
    for name, value, kind in (("unchanged_fraction", 0.95, float), ("effective_change", 0.002, float),
                              ("max_iterations", 7, int), ("initial_bar_radius", 2.0, float),
                              ("initial_shell_thickness", 10.0, float), ("shell_exponent", 0.5, float)):
        assert getattr(p, name) == value and type(getattr(p, name)) is kind, name
    lim = SizeLimits("0.5", 3, np.int64(11), near_zero="0.01")
    for name, value, kind in (("minimum", 0.5, float), ("maximum", 3.0, float), ("sections", 11, int),
                              ("near_zero", 0.01, float)):
        assert getattr(lim, name) == value and type(getattr(lim, name)) is kind, name


BAD_LIMITS = [
    (dict(minimum="thin", maximum=2.0), "minimum size must be a number, got 'thin'"),
    (dict(minimum=0.1, maximum=-2.0), "maximum size must be positive and finite, got -2.0"),
    (dict(minimum=0.1, maximum=2.0, sections=True), "sections must be a whole number >= 2, got True"),
    (dict(minimum=0.1, maximum=2.0, sections=2.0), "sections must be a whole number >= 2, got 2.0"),
    (dict(minimum=0.1, maximum=2.0, sections=1), "sections must be a whole number >= 2, got 1"),
    (dict(minimum=0.1, maximum=2.0, sections=32768), "sections must be at most 32767, got 32768"),
    (dict(minimum=0.1, maximum=2.0, near_zero=-1.0), "near_zero size must be positive and finite, got -1.0"),
]


@pytest.mark.parametrize("kw, message", BAD_LIMITS)
def test_bad_size_limits_are_named(kw, message):
    with pytest.raises(ParameterError, match="^" + message):
        SizeLimits(**kw)
    assert SizeLimits(0.1, 2.0, 32767).sections == 32767 and SizeLimits(0.1, 2.0, 2).sections == 2


# ------------------------------------------------------------------ the convergence test's edge cases
def test_convergence_edge_cases_by_hand():
    from femurbook.method.mechanostat import convergence, effective_bars

    r = np.array([0.1, 0.5, 1.0, 2.0])
    c = convergence(r, r, np.zeros(0), np.zeros(0))  # no shells: the shell part passes
    assert c.shells_unchanged == 1.0 and c.converged
    assert convergence(r, r, None, np.ones(3)).shells_unchanged == 1.0
    assert convergence(r, r, np.ones(3), None).shells_unchanged == 1.0
    one = convergence(r, r, np.array([1.0]), np.array([2.0]))  # the one shell changed section
    assert one.shells_unchanged == 0.0 and not one.converged
    empty = convergence(np.zeros(0), np.zeros(0))
    assert empty.bars_unchanged == 1.0 and empty.effective_change == 0.0 and empty.converged
    removed = np.full(4, 0.001)
    assert convergence(removed, removed).effective_change == 0.0  # none before, none after
    regrown = convergence(removed, np.array([0.001, 0.1, 0.001, 0.001]))
    assert regrown.effective_change == float("inf") and regrown.effective_after == 1 and not regrown.converged
    with pytest.raises(ParameterError, match=r"^bar radii before \(4,\) and after \(3,\) differ in shape"):
        convergence(r, r[:3])
    with pytest.raises(ParameterError, match=r"^shell thicknesses before \(2,\) and after \(1,\) differ in shape"):
        convergence(r, r, np.ones(2), np.ones(1))
    e = effective_bars(np.zeros(0))
    assert e.shape == (0,) and e.dtype == bool


BAD_ZONES = [
    (dict(target_strain=-1e-3), "target_strain must be positive and finite, got -0.001"),
    (dict(lazy_zone=(0.0, 1500e-6)), "lazy_zone low must be positive and finite, got 0.0"),
    (dict(lazy_zone=(1000e-6, -1.0)), "lazy_zone high must be positive and finite, got -1.0"),
    (dict(lazy_zone=(1000e-6, "high")), r"lazy_zone must be two strains \(low, high\), got \(0.001, 'high'\)"),
    (dict(resorption_strain=np.inf), "resorption_strain must be positive and finite, got inf"),
    (dict(regeneration_strain=-2.5), "regeneration_strain must be positive and finite, got -2.5"),
    (dict(target_strain=1500e-6), "target_strain 0.0015 must lie inside the lazy zone"),   # on its top end
    (dict(resorption_strain=1000e-6), "resorption_strain 0.001 must be below the lazy zone's low end 0.001: "
                                      "the dead zone would overlap the lazy zone"),
    (dict(regeneration_strain=1500e-6), "regeneration_strain 0.0015 must be above the lazy zone's high end"),
    (dict(yield_strain="high"), "yield_strain must be a number, got 'high'"),
    (dict(fracture_strain=-1.0), "fracture_strain must be positive and finite, got -1.0"),
    (dict(yield_strain=0.025), "yield_strain 0.025 must be below fracture_strain 0.025"),
]


@pytest.mark.parametrize("kw, message", BAD_ZONES)
def test_bad_zones_are_named(kw, message):
    from femurbook.method.mechanostat import Mechanostat

    with pytest.raises(ParameterError, match="^" + message):
        Mechanostat(**kw)


def test_zones_are_stored_as_floats():
    from femurbook.method.mechanostat import Mechanostat

    m = Mechanostat(target_strain="0.00125", lazy_zone=("0.001", 0.0015), resorption_strain=np.float32(0.25e-3),
                    regeneration_strain="2.5", yield_strain=3, fracture_strain="25")
    for name in ("target_strain", "resorption_strain", "regeneration_strain", "yield_strain", "fracture_strain"):
        assert type(getattr(m, name)) is float, name
    assert m.lazy_zone == (0.001, 0.0015) and all(type(v) is float for v in m.lazy_zone)
    assert m.target_strain == 0.00125 and m.yield_strain == 3.0 and m.fracture_strain == 25.0
    assert m.regeneration_strain == 2.5


# ------------------------------------------------------------------ sections, the bar rule, the network
def test_section_index_and_size_by_hand():
    """Limits 1-3 mm in 3 sections (step 1 mm, exact in binary): 0.5 mm is exactly half a step
    under the minimum, a tie that goes to section 0, not to near-zero."""
    lim = SizeLimits(1.0, 3.0, 3, near_zero=0.01)
    idx = lim.section_index([0.5, 0.49, 1.0, 1.5, 2.49, 3.0, 7.0])
    np.testing.assert_array_equal(idx, [0, -1, 0, 1, 1, 2, 2])
    assert idx.dtype == np.int16
    assert SizeLimits(1.0, 3.0, 3).section_index([0.5]).tolist() == [0]  # no near-zero size: 0.5 is still valid
    with pytest.raises(ParameterError, match="^size 0.49 is below the minimum 1 and there is no near-zero size"):
        SizeLimits(1.0, 3.0, 3).section_index([0.49])
    with pytest.raises(ParameterError, match="^sizes contain NaN or infinite values$"):
        lim.section_index([1.0, np.nan])
    with pytest.raises(ParameterError, match="^sizes must be positive$"):
        lim.section_index([1.0, 0.0])
    # 0.1-1 mm in 4 sections: 0.1 + 3 × 0.3 is 0.9999999999999999 in binary, the last section is 1.0 exactly
    four = SizeLimits(0.1, 1.0, 4, near_zero=0.001)
    np.testing.assert_array_equal(four.size_of(np.array([3, -1, 0])), [1.0, 0.001, 0.1])


def test_bar_rule_caps_and_names():
    from femurbook.method.mechanostat import update_bar_radius

    # 400 times the target strain asks for 20 × the radius: capped at the 2 mm maximum
    np.testing.assert_array_equal(update_bar_radius(np.array([1.0]), np.array([0.5]), PAPER), [2.0])
    with pytest.raises(ParameterError, match=r"^bar strain must have shape \(2,\) to match the sizes, got \(3,\)"):
        update_bar_radius(np.array([1.0, 1.0]), np.zeros(3), PAPER)


def test_network_inputs_by_hand():
    from femurbook.method.network import connectivity, knn_bars

    pts = np.random.default_rng(1).random((17, 3))
    bars = knn_bars(pts)  # 17 points, 16 neighbours each: every pair, 17·16/2 bars
    assert len(bars) == 136 and len({tuple(b) for b in bars}) == 136
    assert len(knn_bars(pts[:3], 1)) >= 2  # k = 1 is allowed: each point's nearest
    with pytest.raises(FemurbookError, match="^k must be a positive whole number, got 0"):
        knn_bars(pts, 0)
    with pytest.raises(FemurbookError, match="^16 points cannot each have 16 distinct neighbours; need more than 16"):
        knn_bars(pts[:16], 16)
    with pytest.raises(FemurbookError, match=r"^points contain duplicates \(coincident nodes\); merge them first"):
        knn_bars(np.vstack([pts, pts[:1]]), 4)
    with pytest.raises(FemurbookError, match=r"^points must be an \(n, 2\) or \(n, 3\) array, got shape \(6,\)"):
        knn_bars(np.arange(6.0), 2)
    with pytest.raises(FemurbookError, match="^points contain NaN or infinite coordinates$"):
        knn_bars(np.vstack([pts, [np.nan, 0, 0]]), 4)
    # connectivity with the active bars given as 0/1: a mask, not indices
    c = connectivity(np.array([[0, 1], [1, 2], [2, 3]]), 4, active=[1, 0, 1])
    np.testing.assert_array_equal(c, [1, 1, 1, 1])


def test_a_result_without_geometry_saves_and_loads(tmp_path):
    """bar_length and shell_area are optional: a result without them reads back with empty arrays."""
    history = {"iteration": np.array([0, 1])}
    res = AdaptationResult(PAPER, history, np.zeros((2, 3), np.int16), np.zeros((2, 2), np.int16), np.zeros(3),
                           np.zeros(2), False)
    back = AdaptationResult.load(res.save(tmp_path / "r.npz"))
    assert back.bar_length.shape == (0,) and back.shell_area.shape == (0,)
    lengths = AdaptationResult(PAPER, history, np.zeros((2, 3), np.int16), np.zeros((2, 2), np.int16), np.zeros(3),
                               np.zeros(2), False, bar_length=np.ones(3), shell_area=np.full(2, 2.0))
    back = AdaptationResult.load(lengths.save(tmp_path / "l.npz"))
    np.testing.assert_array_equal(back.bar_length, np.ones(3))
    np.testing.assert_array_equal(back.shell_area, [2.0, 2.0])


def test_regeneration_floor_at_its_edges():
    """Minimum 0.1 mm, near-zero 0.05 mm: the floor is 4 × the resorption strain. At 375 µε it is
    1500 µε, exactly the lazy zone's top: not above it, refused. A regeneration strain at the
    tolerance's edge, floor × (1 − 10⁻¹²), is accepted."""
    from femurbook.method.mechanostat import AdaptationParameters, Mechanostat, regeneration_floor

    sizes = SizeLimits(0.1, 2.0, 256, near_zero=0.05)
    assert 375e-6 * 4 == 1500e-6
    with pytest.raises(ParameterError, match="^the regeneration strain derived from the bar sizes"):
        AdaptationParameters(mechanostat=Mechanostat(resorption_strain=375e-6), bar_radius=sizes)
    edge = regeneration_floor(250e-6, PAPER.bar_radius) * (1.0 - 1e-12)
    p = AdaptationParameters(mechanostat=Mechanostat(regeneration_strain=edge))
    assert p.mechanostat.regeneration_strain == edge
