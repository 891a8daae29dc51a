"""``femurbook run`` end to end on a tiny stand-in model (the real femur is exercised by chapter 6)."""
import json

import numpy as np
import pytest

import femurbook.cli as cli
import femurbook.pipeline.run as pipeline_run
from _toy_femur import ToyFemur
from femurbook.method.adaptation import AdaptationResult
from femurbook.method.mechanostat import PAPER
from femurbook.pipeline.output import json_default

SUMMARY_KEYS = ("iterations", "converged", "effective_bars", "total_bars", "trabecular_volume_mm3",
                "cortical_volume_mm3", "connectivity_base", "connectivity_converged", "bvtv", "wall_time_s",
                "parameters")
TIMING = ("wall_time_s", "build_time_s", "adaptation_time_s", "adaptation_time_this_session_s",
          "mean_solve_time_s", "time_split_s")


@pytest.fixture
def toy(monkeypatch):
    monkeypatch.setattr(pipeline_run, "build_femur", lambda edge=None, quick=False: ToyFemur())


def _strip(summary):
    return {k: v for k, v in summary.items() if k not in TIMING}


def test_run_writes_everything(tmp_path, toy):
    out = tmp_path / "res"
    assert cli.main(["run", "--out", str(out), "--no-progress"]) == 0
    for f in ("summary.json", "history.csv", "converged.npz", "converged.vtu", "results.md",
              "fig4_mechanostat_zones.png", "fig5_coronal_slices.png", "fig6_tension_compression.png",
              "convergence.png", "cortical_thickness.png"):
        assert (out / f).stat().st_size > 0, f
    s = json.loads((out / "summary.json").read_text())
    for k in SUMMARY_KEYS:
        assert k in s, k
    assert set(s["bvtv"]) == {"5", "10", "15"} and set(s["connectivity_base"]) == {"mean", "sd"}
    res = AdaptationResult.load(out / "converged.npz")
    assert s["effective_bars"] == res.effective_bars and s["iterations"] == res.iterations
    assert s["converged"] is True and s["parameters"]["mechanostat"]["target_strain"] == 1250e-6
    rows = (out / "history.csv").read_text().splitlines()
    assert len(rows) == res.iterations + 2
    assert "| 63,682 (29%) |" in (out / "results.md").read_text()
    import meshio

    mesh = meshio.read(out / "converged.vtu")
    model = ToyFemur()
    assert mesh.points.shape == model.nodes.shape
    assert [len(c.data) for c in mesh.cells] == [len(model.bars), len(model.shells)]


def test_refuses_another_runs_folder_unless_forced(tmp_path, toy, capsys):
    out = tmp_path / "res"
    pipeline_run.run_femur(out, model=ToyFemur(), progress=False, make_figures=False, log=lambda *a: None)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert cli.main(["run", "--out", str(out), "--no-progress", "--no-figures"]) == 2
    assert "already holds the results" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert cli.main(["run", "--out", str(out), "--no-progress", "--no-figures", "--force", "--max-iter", "3"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["iterations"] == 3 and s["converged"] is False and "NOT converged" in s["message"]


def test_resume_continues_to_the_same_result(tmp_path, toy):
    full = pipeline_run.run_femur(tmp_path / "a", model=ToyFemur(), progress=False, make_figures=False, log=lambda *a: None)
    part = pipeline_run.run_femur(tmp_path / "b", model=ToyFemur(), max_iter=4, progress=False, make_figures=False,
                         log=lambda *a: None)
    assert not part["converged"]
    # --resume continues with the run's own options, its limit of 4 iterations among them: a higher one is given
    assert cli.main(["run", "--out", str(tmp_path / "b"), "--resume", "--max-iter", str(PAPER.max_iterations),
                     "--no-progress", "--no-figures"]) == 0
    resumed = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert _strip(json.loads(json.dumps(full, default=json_default))) == _strip(resumed)


def test_resume_refuses_a_checkpoint_of_another_model(tmp_path, monkeypatch, capsys):
    out = tmp_path / "res"
    pipeline_run.run_femur(out, model=ToyFemur(), max_iter=2, progress=False, make_figures=False, log=lambda *a: None)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    monkeypatch.setattr(pipeline_run, "build_femur", lambda edge=None, quick=False: ToyFemur(rings=6))
    assert cli.main(["run", "--out", str(out), "--resume", "--no-progress", "--no-figures"]) == 2
    assert "different model" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_bad_options_are_clear_errors(tmp_path, capsys):
    assert cli.main(["run", "--edge", "-2", "--out", str(tmp_path / "x")]) == 2
    assert "--edge" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert cli.main(["run", "--out", str(tmp_path / "file")]) == 2
    with pytest.raises(SystemExit, match="^2$"):  # argparse's usage error
        cli.main(["fly"])
    assert "invalid choice: 'fly'" in capsys.readouterr().err


def test_load_run(tmp_path):
    out = tmp_path / "res"
    s = pipeline_run.run_femur(out, model=ToyFemur(), progress=False, make_figures=False, log=lambda *a: None)
    summary, result, geom = pipeline_run.load_run(out)
    assert summary["effective_bars"] == result.effective_bars == s["effective_bars"]
    np.testing.assert_array_equal(geom["bars"], ToyFemur().bars)


def test_the_cli_holds_no_pipeline_names(monkeypatch):
    """The command line only parses: the run lives in femurbook.pipeline, and code that imports or
    patches it through ``femurbook.cli`` fails at once instead of patching a name the run never reads."""
    with pytest.raises(ImportError, match="cannot import name 'run_femur'"):
        from femurbook.cli import run_femur  # noqa: F401
    with pytest.raises(AttributeError, match="has no attribute 'build_femur'"):
        monkeypatch.setattr(cli, "build_femur", lambda edge=None, quick=False: ToyFemur())
    for name in ("figures", "write_vtu", "time_split", "load_run", "prepare_folder"):
        assert not hasattr(cli, name), name
