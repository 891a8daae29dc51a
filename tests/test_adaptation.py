"""The adaptation loop (femurbook.method.adaptation): convergence, records, checkpoints and resume."""
import numpy as np
import pytest

from femurbook import Structure
from femurbook.method.adaptation import (
    HISTORY_COLUMNS, TIMING_COLUMNS, AdaptationResult, CheckpointError, adapt, trabecular_lengths, history_csv,
)
from femurbook.method.mechanostat import PAPER, SizeLimits, bar_area
from femurbook.errors import ParameterError
from femurbook.plane.ground import knn_cantilever as _cantilever


def _tripod(P=30.0):
    """Statically determinate space truss: apex on three bars (the classic tripod, scaled to mm)."""
    th = np.radians([0, 120, 240])
    nodes = np.vstack([[0, 0, 40.0], np.column_stack([40 * np.cos(th), 40 * np.sin(th), np.zeros(3)])])
    s = Structure(nodes)
    s.add_bars([[0, 1], [0, 2], [0, 3]], area=np.pi * 0.01)
    s.fix([1, 2, 3])
    s.add_load([0], [5.0, 0.0, -P])
    return s


def _same(a: AdaptationResult, b: AdaptationResult):
    np.testing.assert_array_equal(a.bar_sections, b.bar_sections)
    np.testing.assert_array_equal(a.shell_sections, b.shell_sections)
    np.testing.assert_array_equal(a.bar_strain, b.bar_strain)
    assert a.converged == b.converged
    for c in HISTORY_COLUMNS:
        if c not in TIMING_COLUMNS:
            np.testing.assert_array_equal(a.history[c], b.history[c], err_msg=c)


def test_determinate_space_truss_converges_to_fully_stressed_design():
    s = _tripod()
    res = adapt(s, PAPER, progress=False)
    assert res.converged and res.iterations <= 3
    # forces do not depend on the areas, so the converged strains lie in the lazy zone
    assert np.all(PAPER.mechanostat.in_lazy_zone(res.bar_strain))
    # and the areas are the fully stressed ones, up to half a section in radius
    N = s.solve().bar_force
    exact = np.sqrt(np.abs(N) / (18000.0 * 1250e-6) / np.pi)
    assert np.all(np.abs(res.bar_radius - exact) <= 0.5 * PAPER.bar_radius.step + 1e-12)


def test_plane_ground_structure_converges_and_records():
    s = _cantilever()
    res = adapt(s, PAPER, progress=False)
    assert res.converged, res.message()
    h = res.history
    assert list(h) == list(HISTORY_COLUMNS)
    assert len(h["iteration"]) == res.iterations + 1
    # the convergence test holds at the end and failed just before
    assert h["bars_unchanged"][-1] >= 0.99 and h["effective_change"][-1] < 0.001
    assert not h["converged"][:-1].any()
    # records agree with the state they describe
    r = res.bar_radius
    assert h["effective_bars"][-1] == res.effective_bars == np.count_nonzero(r > 0.001)
    L = trabecular_lengths(s)
    assert h["trabecular_volume_mm3"][-1] == pytest.approx(np.sum(bar_area(r[r > 0.001]) * L[r > 0.001]))
    assert h["trabecular_volume_mm3"][0] == pytest.approx(np.sum(np.pi * 0.01 * L))
    # bars were removed and the structure stiffened (compliance fell)
    assert res.effective_bars < res.total_bars
    assert h["compliance_Nmm"][-1] < h["compliance_Nmm"][0]
    # the structure is left sized as the last state, whose strains the result holds
    np.testing.assert_allclose(s.solve().bar_strain, res.bar_strain)
    # every effective bar above the minimum radius is in the lazy zone (fully stressed)
    big = r > 0.1 + 1e-9
    big &= r < 2.0 - 1e-9
    e = np.abs(res.bar_strain[big])
    assert np.all(e >= 1000e-6 * 0.95) and np.all(e <= 1500e-6 * 1.05)


def test_max_iterations_stops_and_says_so():
    res = adapt(_cantilever(), PAPER.replace(max_iterations=2), progress=False)
    assert not res.converged and res.iterations == 2
    assert "NOT converged" in res.message() and "maximum of 2" in res.message()


def test_resume_gives_identical_results(tmp_path):
    full = adapt(_cantilever(), PAPER, progress=False)
    ck = tmp_path / "run.npz"
    part = adapt(_cantilever(), PAPER.replace(max_iterations=2), checkpoint=ck, progress=False)
    assert not part.converged
    resumed = adapt(_cantilever(), PAPER, checkpoint=ck, resume=True, progress=False)
    _same(full, resumed)


def test_resume_after_a_crash_mid_run(tmp_path):
    ck = tmp_path / "run.npz"
    s = _cantilever()
    calls = {"n": 0}
    solve = s.solve

    def flaky():
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt("stopped in the fourth solve")
        return solve()

    s.solve = flaky
    with pytest.raises(KeyboardInterrupt, match="fourth solve"):
        adapt(s, PAPER, checkpoint=ck, progress=False)
    resumed = adapt(_cantilever(), PAPER, checkpoint=ck, resume=True, progress=False)
    _same(adapt(_cantilever(), PAPER, progress=False), resumed)
    # a finished checkpoint resumes to the same result without solving again
    again = adapt(_cantilever(), PAPER, checkpoint=ck, resume=True, progress=False)
    _same(resumed, again)


def test_checkpoint_of_another_model_is_refused_untouched(tmp_path):
    ck = tmp_path / "run.npz"
    adapt(_cantilever(), PAPER.replace(max_iterations=2), checkpoint=ck, progress=False)
    before = ck.read_bytes()
    with pytest.raises(CheckpointError, match="different model"):
        adapt(_cantilever(load=-15.0), PAPER, checkpoint=ck, resume=True, progress=False)
    with pytest.raises(CheckpointError, match="different model"):
        adapt(_cantilever(), PAPER.replace(bar_radius=SizeLimits(0.1, 2.0, 128, near_zero=0.001)),
              checkpoint=ck, resume=True, progress=False)
    assert ck.read_bytes() == before


def test_corrupted_checkpoint_is_a_clear_error(tmp_path):
    ck = tmp_path / "run.npz"
    adapt(_cantilever(), PAPER.replace(max_iterations=2), checkpoint=ck, progress=False)
    ck.write_bytes(ck.read_bytes()[:500])
    before = ck.read_bytes()
    with pytest.raises(CheckpointError, match="corrupted"):
        adapt(_cantilever(), PAPER, checkpoint=ck, resume=True, progress=False)
    assert ck.read_bytes() == before
    (tmp_path / "junk.npz").write_text("not a checkpoint")
    with pytest.raises(CheckpointError, match="junk.npz is corrupted or not a femurbook checkpoint"):
        adapt(_cantilever(), PAPER, checkpoint=tmp_path / "junk.npz", resume=True, progress=False)


def test_result_save_load_and_csv(tmp_path):
    res = adapt(_cantilever(), PAPER, progress=False)
    back = AdaptationResult.load(res.save(tmp_path / "r.npz"))
    _same(res, back)
    assert back.params == res.params
    text = history_csv(res, tmp_path / "h.csv").read_text().splitlines()
    assert text[0].split(",") == list(HISTORY_COLUMNS)
    assert len(text) == res.iterations + 2


def test_initial_sizes_are_snapped_and_validated():
    s = _cantilever()
    res = adapt(s, PAPER.replace(max_iterations=1), bar_radius=0.5 + 0.3 * PAPER.bar_radius.step, progress=False)
    np.testing.assert_allclose(res.bar_radius_at(0), 0.5, atol=0.5 * PAPER.bar_radius.step)
    with pytest.raises(ParameterError, match="params must be an AdaptationParameters"):
        adapt(s, {"target_strain": 1e-3}, progress=False)


def test_bars_and_shells_together(tmp_path):
    from _toy_femur import ToyFemur

    from femurbook.method.adaptation import shell_areas

    model = ToyFemur()
    s = model.structure()
    res = adapt(s, PAPER, checkpoint=tmp_path / "ck.npz", progress=False)
    assert res.converged and res.history["shells_unchanged"][-1] >= 0.99
    t = res.shell_thickness
    assert t.min() >= 0.1 and t.max() <= 10.0 and t.max() > 1.0      # the cortex grew
    assert res.history["cortical_volume_mm3"][-1] == pytest.approx(np.sum(t * shell_areas(s)))
    # shells above the minimum and below the maximum thickness end near the lazy zone
    free = (t > 0.1 + 1e-9) & (t < 10.0 - 1e-9)
    e = np.abs(res.shell_strain[free])
    assert np.all((e > 0.9 * 1000e-6) & (e < 1.1 * 1500e-6))
    # resuming a half-finished bar-and-shell run gives the same result
    ck = tmp_path / "half.npz"
    adapt(ToyFemur().structure(), PAPER.replace(max_iterations=3), checkpoint=ck, progress=False)
    _same(res, adapt(ToyFemur().structure(), PAPER, checkpoint=ck, resume=True, progress=False))


def test_history_splits_the_time_of_every_iteration(tmp_path):
    """The timing columns are there, non-negative, and the solve's parts add up to the solve."""
    res = adapt(_cantilever(), PAPER.replace(max_iterations=6), checkpoint=tmp_path / "c.npz", progress=False)
    h = res.history
    parts = sum(h[f"{k}_time_s"] for k in ("assembly", "factor", "substitution", "recovery"))
    for c in TIMING_COLUMNS:
        assert np.all(np.isfinite(h[c])) and np.all(h[c] >= 0), c
    # the parts are timed inside Structure.solve, the whole around it (the overhead between them
    # is a timing: benchmarks/solve_overhead.py prints it)
    assert np.all(parts <= h["solve_time_s"])
    assert np.all(np.diff(h["wall_time_s"]) > 0)


def test_checkpoint_of_another_shell_formulation_is_refused(tmp_path):
    # the same geometry, supports, loads and sizes with DKMT instead of DKT bending:
    # a different stiffness, so a DKT checkpoint must not resume it
    from _toy_femur import ToyFemur

    from femurbook.method.adaptation import CheckpointError

    ck = tmp_path / "dkt.npz"
    adapt(ToyFemur().structure(), PAPER.replace(max_iterations=2), checkpoint=ck, progress=False)
    m = ToyFemur()
    s = Structure(m.nodes)
    s.add_bars(m.bars, area=np.pi * m.bar_radius**2)
    s.add_shells(m.shells, thickness=m.shell_thickness, bending="dkmt")
    s.fix(m.fixed)
    s.add_load(m.load_nodes, m.load_forces)
    before = ck.read_bytes()
    with pytest.raises(CheckpointError, match="different model"):
        adapt(s, PAPER, checkpoint=ck, resume=True, progress=False)
    assert ck.read_bytes() == before


def test_checkpoint_appends_only_the_new_states(tmp_path, monkeypatch):
    """Each checkpoint write appends the iteration's new states to the states file and replaces a
    small index: the bytes written per iteration do not grow with the history."""
    from femurbook import io
    from femurbook.method import states as ckpt

    written = []
    real = io.append_at

    def counting(path, data, offset):
        written.append((offset, len(data)))
        real(path, data, offset)

    monkeypatch.setattr(ckpt, "append_at", counting)
    ck = tmp_path / "run.npz"
    res = adapt(_cantilever(), PAPER.replace(max_iterations=5), checkpoint=ck, progress=False)
    width = res.bar_sections.shape[1] * 2  # bytes of one state
    # the first write holds states 0 and 1, each later one its single new state, at the end of the last
    assert written[0] == (0, 2 * width) and all(w == (width * (i + 2), width) for i, w in enumerate(written[1:]))
    assert (tmp_path / "run.sections-a.bin").stat().st_size == len(res.bar_sections) * width
    with np.load(ck) as z:
        assert "bar_sections" not in z.files
    _same(res, adapt(_cantilever(), PAPER.replace(max_iterations=5), checkpoint=ck, resume=True, progress=False))


def test_states_beyond_the_index_are_ignored_and_overwritten(tmp_path):
    """A kill between the states append and the index write leaves rows the index does not count:
    the resume uses the counted ones only and overwrites the rest."""
    ck = tmp_path / "run.npz"
    adapt(_cantilever(), PAPER.replace(max_iterations=2), checkpoint=ck, progress=False)
    states = tmp_path / "run.sections-a.bin"
    states.write_bytes(states.read_bytes() + b"\x07" * 1000)  # a half-written block
    resumed = adapt(_cantilever(), PAPER, checkpoint=ck, resume=True, progress=False)
    _same(adapt(_cantilever(), PAPER, progress=False), resumed)
    assert states.stat().st_size == len(resumed.bar_sections) * resumed.bar_sections.shape[1] * 2


@pytest.mark.parametrize("damage", ["missing", "short", "altered"])
def test_damaged_states_file_is_a_clear_error(tmp_path, damage):
    ck = tmp_path / "run.npz"
    adapt(_cantilever(), PAPER.replace(max_iterations=2), checkpoint=ck, progress=False)
    states = tmp_path / "run.sections-a.bin"
    raw = states.read_bytes()
    if damage == "missing":
        states.unlink()
    elif damage == "short":
        states.write_bytes(raw[:-3])
    else:
        states.write_bytes(raw[:10] + bytes([raw[10] ^ 1]) + raw[11:])
    why = {"missing": "is missing", "short": "shorter than its index", "altered": "was altered"}[damage]
    with pytest.raises(CheckpointError, match=why):
        adapt(_cantilever(), PAPER, checkpoint=ck, resume=True, progress=False)


def test_a_fresh_run_keeps_the_old_checkpoint_usable_until_its_own_first_write(tmp_path):
    """A run started afresh over a checkpoint writes the other states file, so the old checkpoint
    stays whole until the new index replaces it; then the old states file goes."""
    from femurbook.method.adaptation import read_checkpoint

    ck = tmp_path / "run.npz"
    adapt(_cantilever(), PAPER.replace(max_iterations=2), checkpoint=ck, progress=False)
    seen = []
    adapt(_cantilever(), PAPER.replace(max_iterations=3), checkpoint=ck, progress=False,
          on_checkpoint=lambda i: seen.append(sorted(p.name for p in tmp_path.glob("run.sections-*"))))
    assert seen[0] == ["run.sections-b.bin"]
    assert read_checkpoint(ck).iterations == 3


def test_a_one_file_checkpoint_of_the_earlier_format_resumes(tmp_path):
    """Checkpoints written before the states file (format 1: every state in the .npz) are read and
    resumed to the same result; the run continues in the current format."""
    from _format2_structures import as_format1
    from femurbook.method.checkpoint import _read_checkpoint

    ck = tmp_path / "run.npz"
    adapt(_cantilever(), PAPER.replace(max_iterations=2), checkpoint=ck, progress=False)
    as_format1(ck, _cantilever(), trabecular_lengths(_cantilever()))
    assert _read_checkpoint(ck)[1] is None  # one file: no states log
    resumed = adapt(_cantilever(), PAPER, checkpoint=ck, resume=True, progress=False)
    _same(adapt(_cantilever(), PAPER, progress=False), resumed)
    with np.load(ck) as z:
        assert str(z["format"]) == "femurbook-adaptation-checkpoint-3"
