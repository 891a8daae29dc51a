"""The options of a run are defined once (femurbook.pipeline.options): the command line, the run,
its run.json record and the study files all take them from there."""
import inspect

import pytest

from femurbook import cli
from femurbook.errors import FemurbookError
from femurbook.pipeline import options
from femurbook.pipeline.run import RUN_OPTIONS, run_femur
from femurbook.pipeline.study import CATEGORICAL_FACTORS, StudyError, parse_study
from femurbook.pipeline.study import runner as study_runner

BASE = {"quick": True, "max_iter": 3}


def _study(factors, base=BASE):
    return {"study": {"name": "t", "design": "grid"}, "base": dict(base), "factors": factors,
            "outputs": {"collect": ["iterations"]}}


def test_every_option_is_a_flag_of_femurbook_run_and_a_parameter_of_run_femur():
    text = cli._parser()._subparsers._group_actions[0].choices["run"].format_help()
    params = inspect.signature(run_femur).parameters
    for o in options.OPTIONS:
        assert o.flag in text, o.flag
        assert o.name in params, o.name
        # run_femur's default stands for the option's default: None (resolved to it) or the default itself
        assert params[o.name].default in (None, o.default), o.name


def test_the_flags_parse_into_the_options_by_name():
    args = cli._parser().parse_args(["run", "--trabeculae", "beams", "--stimulus", "daily", "--cycles",
                                     "walking=6000", "--loads", "walking", "--body-weight", "700"])
    got = options.from_arguments(args)
    assert got["trabeculae"] == "beams" and got["stimulus"] == "daily" and got["body_weight"] == 700.0
    assert got["loads"] == "walking" and got["cycles"] == "walking=6000" and got["quick"] is False
    assert got["contact"] is None                      # not given: the run's default (or a resumed run's own)
    with pytest.raises(SystemExit):
        cli._parser().parse_args(["run", "--trabeculae", "springs"])


def test_run_json_records_the_recorded_options_with_the_papers_defaults():
    assert RUN_OPTIONS == {"edge": None, "quick": False, "max_iter": None, "loads": None, "cycles": None,
                           "body_weight": None, "contact": "point", "supports": "fixed", "stimulus": "max",
                           "trabeculae": "bars"}


def test_cycles_text_parses_and_bad_text_is_one_line():
    assert options.parse_cycles("walking=6000, stairs=50") == {"walking": 6000.0, "stairs": 50.0}
    assert options.parse_cycles("") == {}
    for bad in ("walking", "walking=often"):
        with pytest.raises(FemurbookError, match="--cycles wants name=number pairs"):
            options.parse_cycles(bad)


def test_a_choice_outside_the_choices_is_named():
    with pytest.raises(FemurbookError, match=r"--trabeculae must be one of bars, beams, got 'springs'"):
        options.check_choices(trabeculae="springs")
    options.check_choices(trabeculae=None, contact="distributed")


def test_a_study_may_vary_every_categorical_run_option():
    for name in options.STUDY_CHOICES:
        assert name in CATEGORICAL_FACTORS
    study = parse_study(_study({"trabeculae": ["bars", "beams"], "stimulus": ["max"]}))
    cfgs = [study.run_config(r) for r in study.runs]
    assert sorted(c["trabeculae"] for c in cfgs) == ["bars", "beams"]
    assert all(c["stimulus"] == "max" and c["contact"] == "point" for c in cfgs)


def test_a_daily_stimulus_in_a_study_needs_activities_and_their_cycles():
    with pytest.raises(StudyError, match="cycles per day"):
        parse_study(_study({"stimulus": ["daily"]}))
    study = parse_study(_study({"stimulus": ["daily"]}, base={**BASE, "loads": "walking,stairs",
                                                              "cycles": "walking=6000,stairs=50"}))
    (cfg,) = [study.run_config(r) for r in study.runs]
    assert cfg["stimulus"] == "daily" and cfg["cycles"] == "walking=6000,stairs=50"


def test_the_study_runner_passes_every_run_option_it_varies(tmp_path, monkeypatch):
    seen = {}

    class Stop(Exception):
        pass

    def fake_run_femur(**kw):
        seen.update(kw)
        raise Stop("recorded")

    monkeypatch.setattr("femurbook.pipeline.run.run_femur", fake_run_femur)
    monkeypatch.setattr(study_runner, "model_for", lambda cfg: (object(), None))
    study = parse_study(_study({"trabeculae": ["beams"]}, base={**BASE, "loads": "walking,stairs", "stimulus": "daily",
                                                                 "cycles": "walking=6000,stairs=50",
                                                                 "contact": "distributed"}))
    (run,) = study.runs
    res = study_runner.execute_run(run.id, study.run_config(run), str(tmp_path / run.id))
    assert res["state"] == "failed" and "recorded" in res["error"]      # the fake run stopped after recording
    assert seen["trabeculae"] == "beams" and seen["stimulus"] == "daily" and seen["contact"] == "distributed"
    assert seen["supports"] == "fixed" and seen["cycles"] == {"walking": 6000.0, "stairs": 50.0}
    assert seen["loads"] == "walking,stairs"


def test_an_implant_run_refuses_the_run_options_it_does_not_take():
    for name, value in (("trabeculae", "beams"), ("stimulus", "daily"), ("contact", "distributed")):
        factors = {name: [value], "implant": ["default"]}
        base = {**BASE, "loads": "walking", "cycles": "walking=6000"} if name == "stimulus" else BASE
        with pytest.raises(StudyError, match=r"an implant run is the quick femur under the paper's loads; "
                                             r"(loads|cycles|trabeculae|stimulus|contact) does not apply"):
            parse_study(_study(factors, base=base))


def test_a_study_figure_labels_its_axes_with_units():
    from femurbook.pipeline.study import axis_label

    assert axis_label("target_strain") == ("target strain (µε)", 1e6)   # 0.00125 drawn as 1250
    assert axis_label("mode_2") == ("shape mode 2 (SD)", 1.0)
    assert axis_label("trabecular_volume_mm3") == ("trabecular volume (mm³)", 1.0)
    assert axis_label("edge") == ("edge (mm)", 1.0)
    assert axis_label("iterations") == ("iterations", 1.0)            # a count has no unit
