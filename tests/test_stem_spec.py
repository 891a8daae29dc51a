"""Stem description files (femurbook.femur.stem_spec) and ``femurbook run --implant``'s checks:
a bad file is refused with one line that names the file, the key and the fix, before any mesh
is built and before the output folder is touched."""
import pytest

from femurbook.cli import main
from femurbook.errors import StemSpecError
from femurbook.femur import stem_spec
from femurbook.femur.stem import Osteotomy, Stem


def test_the_shipped_default_is_the_documented_stem():
    s = stem_spec.read_stem_spec()
    assert s.stem == Stem() and s.osteotomy == Osteotomy()
    assert (s.edge, s.stem_edge) == (9.0, 3.0)
    assert s.stem.E == 110000.0 and "Ti-6Al-4V" in s.material and "doi" in s.source


def test_a_partial_file_keeps_the_defaults(tmp_path):
    p = tmp_path / "cocr.toml"
    p.write_text('name = "cobalt-chrome"\n[material]\nE = 210000.0\n[stem]\nlength = 140\n')
    s = stem_spec.read_stem_spec(p)
    assert s.stem.E == 210000.0 and s.stem.length == 140.0 and s.stem.proximal == Stem().proximal
    assert s.name == "cobalt-chrome" and s.path == str(p)
    assert s.with_stem(E=20000.0).stem.E == 20000.0 and s.stem.E == 210000.0


BAD = [
    ("[stem]\nlenght = 120\n", r"\[stem\] has no key 'lenght'; its keys are length, "),
    ("[stem]\nlength = \"long\"\n", r"\[stem\] length must be a number"),
    ("[stem]\nlength = -5\n", r"\[stem\] length must be positive"),
    ("[stem]\nproximal = [10.0]\n", r"\[stem\] proximal must be two half-widths"),
    ("[material]\nE = 110\n", r"\[material\] E = 110 is in MPa.*give 110000"),
    ("[material]\nE = true\n", r"\[material\] E must be a number"),
    ("[stems]\nlength = 1\n", r"unknown key 'stems'; a stem file has name and the tables \[stem\]"),
    ("stem = 3\n", r"stem must be a table \[stem\]"),
    ("[stem]\nneck_angle = 60\n", r"neck_angle must lie between 95 and 170"),
    ("[osteotomy]\nangle = 5\n", r"osteotomy angle must lie between 10 and 80"),
    ("[stem\nlength = 1\n", r"not valid TOML"),
    ("name = 3\n", r"name must be text"),
]


@pytest.mark.parametrize("text, message", BAD)
def test_bad_files_are_refused_in_one_line_naming_the_key(tmp_path, text, message):
    p = tmp_path / "stem.toml"
    p.write_text(text)
    with pytest.raises(StemSpecError, match=message) as err:
        stem_spec.read_stem_spec(p)
    msg = str(err.value)
    assert "\n" not in msg and str(p) in msg


def test_a_missing_file_names_the_default():
    with pytest.raises(StemSpecError, match=r"no such file.*stem-default.toml"):
        stem_spec.read_stem_spec("/nonexistent/stem.toml")


def test_the_command_line_prints_one_line_and_leaves_the_folder_alone(tmp_path, capsys):
    p = tmp_path / "stem.toml"
    p.write_text("[stem]\nlenght = 120\n")
    out = tmp_path / "results"
    assert main(["run", "--implant", str(p), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("femurbook: error: ") and "lenght" in err and "\n" not in err
    assert not out.exists()
    assert main(["run", "--implant", "default", "--loads", "walking", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "--loads does not apply" in err and "\n" not in err and not out.exists()


def test_a_folder_with_results_is_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "results"
    out.mkdir()
    (out / "operated.json").write_text("{}")
    assert main(["run", "--implant", "default", "--out", str(out), "--no-progress"]) == 2
    assert "already holds results" in capsys.readouterr().err
    assert (out / "operated.json").read_text() == "{}"


def _study(tmp_path, text):
    from femurbook.pipeline.study.spec import load_study

    p = tmp_path / "study.toml"
    p.write_text('[study]\nname = "stems"\ndesign = "grid"\n' + text)
    return load_study(p)


def test_a_study_over_stem_material_and_length(tmp_path):
    (tmp_path / "stem.toml").write_text('[material]\nname = "cobalt-chrome"\nE = 210000.0\n')
    s = _study(tmp_path, '[base]\nimplant = "stem.toml"\n[factors]\nstem_E = [110000.0, 20000.0]\n'
                         'stem_length = [130.0, 150.0]\n[outputs]\ncollect = ["gruen.7.total_change_pct"]\n')
    assert len(s.runs) == 4
    cfg = s.run_config(s.runs[0])
    assert cfg["implant"] == str((tmp_path / "stem.toml").resolve()) and cfg["stem_E"] in (110000.0, 20000.0)


@pytest.mark.parametrize("text, message", [
    ('[factors]\nstem_E = [1e5]\n', r"stem_E changes the hip stem: give implant too"),
    ('[base]\nimplant = "missing.toml"\n[factors]\nstem_E = [1e5]\n', r"no such file"),
    ('[base]\nimplant = "default"\n[factors]\nstem_E = [110.0]\n', r"E = 110.0 is in MPa"),
    ('[base]\nimplant = "default"\n[factors]\nk = [8]\n', r"an implant run is the quick femur.*k does not apply"),
])
def test_bad_implant_studies_are_refused_before_any_run(tmp_path, text, message):
    from femurbook.pipeline.study import StudyError

    with pytest.raises(StudyError, match=message) as err:
        _study(tmp_path, text)
    assert "\n" not in str(err.value)
