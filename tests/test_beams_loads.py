"""Beams for trabeculae (chapter 9) together with the load options of chapter 8: several load
cases, the distributed hip contact and the free (3-2-1) supports, on a coarse femur."""
import json

import numpy as np
import pytest

from femurbook.cli import main
from femurbook.femur import loadcases as lc
from femurbook.method.adaptation import adapt, trabeculae
from femurbook.method.mechanostat import PAPER, update_bar_radius
from femurbook.pipeline.run import run_femur

EDGE = 12.0  # mm: the coarse femur of the shared `model` fixture (tests/conftest.py)
CASES = ("stance", "walking", "stairs")


def _beams(model, supports):
    s = lc.structure(model, supports, trabeculae="beams")
    assert trabeculae(s) == "beams" and len(s.bars) == 0 and len(s.beams) == len(model.bars)
    return s


@pytest.mark.parametrize("supports", ["fixed", "free"])
def test_beams_solve_every_case_like_separate_solves(model, supports):
    """One factorisation for three cases gives each case's beam strains as its own solve does."""
    cases = [lc.activity(n) for n in CASES]
    L = lc.case_loads(model, cases, "distributed", supports)
    rs = _beams(model, supports).solve_cases(L)
    for r, loads in zip(rs, L):
        one = _beams(model, supports)
        ids = np.flatnonzero(np.any(loads != 0, axis=1))
        one.add_load(ids, loads[ids, :3])
        ref = one.solve()
        scale = np.abs(ref.beam_strain).max()
        np.testing.assert_allclose(r.beam_strain, ref.beam_strain, rtol=0, atol=1e-9 * scale)
        assert r.residual < 1e-9


@pytest.mark.parametrize("name", CASES)
def test_free_supports_carry_nothing_with_beams(model, name):
    """The free supports' bound (reactions below 1 % of the hip contact force) holds
    with beams too: the 3-2-1 support holds translations only and the load set is in equilibrium."""
    case = lc.activity(name)
    r = _beams(model, "free").solve_cases(lc.case_loads(model, [case], "distributed", "free"))[0]
    jcf = np.linalg.norm(case.hip_contact)
    assert np.abs(r.reactions).sum(axis=0).max() < 0.01 * jcf


def test_beams_stimulus_is_the_largest_surface_strain_over_the_cases(model):
    """State 1 of a beams run with three cases is the paper's rule applied to each beam's
    largest |surface strain| over the cases, computed here from the separate cases."""
    L = lc.case_loads(model, [lc.activity(n) for n in CASES], "distributed", "free")
    s = _beams(model, "free")
    rs = s.solve_cases(L)
    res = adapt(s, PAPER.replace(max_iterations=1), model.bar_radius, model.shell_thickness, progress=False,
                cases=L)
    e = np.array([r.beam_strain for r in rs])
    stim = e[np.argmax(np.abs(e), axis=0), np.arange(e.shape[1])]
    expected = PAPER.bar_radius.section_index(update_bar_radius(res.bar_radius_at(0), stim, PAPER))
    assert np.array_equal(res.bar_sections[1], expected)
    # every case governs some beams: the combination is not one case in disguise
    governing = np.argmax(np.abs(e), axis=0)
    assert all(np.mean(governing == k) > 0.01 for k in range(len(CASES)))


def test_run_beams_with_the_load_options_records_them(model, tmp_path, capsys):
    out = tmp_path / "beams-all"
    summary = run_femur(out, model=model, max_iter=2, progress=False, make_figures=False, log=lambda *a: None,
                        loads=",".join(CASES), contact="distributed", supports="free", trabeculae="beams")
    saved = json.loads((out / "summary.json").read_text())
    assert saved["trabeculae"] == "beams"
    assert [c["name"] for c in saved["load_cases"]] == list(CASES)
    assert saved["contact"] == "distributed" and saved["supports"] == "free"
    assert summary["iterations"] == 2 and summary["effective_bars"] > 0
    # every node carries rotations with beams: 6 DOF each
    assert saved["dof"] == 6 * len(model.nodes)
    # the same folder resumed as a bars run is another run: refused (--resume keeps the run's options), nothing changed
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["run", "--out", str(out), "--no-progress", "--no-figures", "--resume", "--trabeculae", "bars",
                 "--loads", ",".join(CASES), "--contact", "distributed", "--supports", "free"]) == 2
    assert "it was started with --trabeculae beams, not --trabeculae bars" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
