"""The study file's schema (femurbook.pipeline.study.schema): the one-line errors of the cases a new
user meets, the lines they name, the limits, the generated page, and property tests -- generated
bad study files give one-line StudyErrors and nothing else, generated valid ones round-trip."""
import datetime
import itertools
import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from femurbook.pipeline.study import (DEFAULT_OUTPUTS, MAX_RUNS, OUTPUTS, Study, StudyError, load_study,
                                      parse_study, run_count)
from femurbook.pipeline.study.catalogue import CHOICES
from femurbook.pipeline.study.schema import key_lines, study_schema

ROOT = Path(__file__).resolve().parent.parent
SETTINGS = dict(derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                       HealthCheck.function_scoped_fixture])


# --------------------------------------------------------------------------- a TOML writer for the tests
def _str(s: str) -> str:
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return _str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, (datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_str(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml(d: dict) -> str:
    """TOML text of a dict: top-level values that are not tables first, then one [table] per table."""
    head = [f"{_str(k)} = {_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    tables = [f"[{_str(k)}]\n" + "".join(f"{_str(x)} = {_value(y)}\n" for x, y in v.items())
              for k, v in d.items() if isinstance(v, dict)]
    return "\n".join(head) + ("\n\n" if head else "") + "\n".join(tables)


def _load(tmp_path, text, name="s.toml") -> Study:
    f = tmp_path / name
    f.write_text(text, encoding="utf-8")
    return load_study(f)


def _error(tmp_path, text) -> str:
    with pytest.raises(StudyError) as err:
        _load(tmp_path, text)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(tmp_path / "s.toml"))
    return msg[len(str(tmp_path / "s.toml")):]


# --------------------------------------------------------------------------- what a new user meets
@pytest.mark.parametrize("text, message", [
    ('study = "ci"\n[factors]\nk = [12]\n',
     ", line 1: [study]: expected a table of name, design, seed, samples, description, found 'ci' (text)"),
    ('outputs = 5\n[factors]\nk = [12]\n',
     ", line 1: [outputs]: expected a table with collect = [output names], found 5 (a whole number)"),
    ('base = 3\n[factors]\nk = [12]\n',
     ", line 1: [base]: expected a table of run options and factor values, found 3 (a whole number)"),
    ('[factors]\nk = [12]\n\n[outputs]\ncollect = [["iterations"]]\n',
     ", line 5: [outputs] collect (item 1): expected an output name, found ['iterations'] (a list)"),
    ('[factors]\nk = [12]\n[outputs]\ncollect = "iterations"\n',
     ", line 4: [outputs] collect: expected a list of output names, found 'iterations' (text)"),
    ('[study]\ndesign = "latin"\n[factors]\nk = [12]\n',
     ", line 2: [study] design: expected one of 'grid', 'one-at-a-time', 'random', 'sobol', found 'latin' (text)"),
    ('[base]\nquick = true\nside = "middle"\n[factors]\nk = [12]\n',
     ", line 3: [base] side: expected one of 'left', 'right', found 'middle' (text)"),
    ('[base]\nunits = "furlong"\n[factors]\nk = [12]\n',
     ", line 2: [base] units: expected one of 'cm', 'in', 'm', 'mm', found 'furlong' (text)"),
    ('[base]\nquick = "yes"\n[factors]\nk = [12]\n',
     ", line 2: [base] quick: expected true or false, found 'yes' (text)"),
    ('[factors]\n\n\nk = [12, 2.5e3]\n',
     ", line 4: factor k (item 2): expected a whole number from 3 to 64, found 2500.0, outside the range "
     "the model accepts"),
    ('[factors]\nk = [12]\nmode_1 = [0.5, nan]\n', ", line 3: factor mode_1 (item 2): expected a finite number, found nan"),
    ('[factors]\nk = [12]\n[factors.mode_2]\nrange = [-1.0, 1.0]\nlevles = 3\n',
     ", line 5: factor mode_2: unknown key 'levles' (did you mean 'levels'?); expected one of: range, levels, "
     "distribution"),
    ('[factors]\nk = [12]\nmode_2.range = [-1.0]\nmode_2.levels = 3\n',
     ", line 3: factor mode_2 range: expected [low, high] (two values), found [-1.0] (a list)"),
    ('[factors]\nk = [12]\nwhen = 2024-05-01\n',
     ", line 3: unknown factor 'when'; expected one of: target_strain, lazy_zone_low, lazy_zone_high, "
     "resorption_strain, k, edge, load_scale, stem_E, stem_length, surface, loads, cycles, implant, contact, "
     "supports, stimulus, trabeculae, mode_1 ... mode_26"),
    ('[factors]\nk = [12]\n[factor]\n', ", line 3: unknown table [factor] (did you mean 'factors'?); a study file "
                                         "has the tables [study], [base], [factors], [outputs]"),
    ('[study]\nname = "x"\n', ": the file has no [factors] table: expected a table of at least one factor to vary"),
    ('[factors]\nk = [12, 12.0]\n', ", line 2: factor k: values repeat, found [12, 12.0] (a list); give each value once"),
    ('[study\nname = 1', ", line 1, column 7: not valid TOML: Expected ']' at the end of a table declaration"),
    ('[factors]\nk = [12]\n[study]\nseed = -1\n',
     ", line 4: [study] seed: expected a whole number from 0 to 4294967295, found -1, outside the allowed range"),
])
def test_a_bad_study_file_is_named_in_one_line_with_its_key_line_expected_and_found(tmp_path, text, message):
    assert _error(tmp_path, text) == message


def test_the_surface_of_a_file_name_the_file_system_refuses_is_a_study_error(tmp_path):
    msg = _error(tmp_path, '[factors]\nsurface = ["a\\u0000b.stl"]\n')
    assert msg.startswith(", line 2: run-000") and "not a usable file name" in msg
    msg = _error(tmp_path, '[factors]\nsurface = ["' + "x" * 5000 + '.stl"]\n')
    assert msg.startswith(", line 2: run-000") and "does not exist" in msg


def test_a_file_that_is_not_a_study_file(tmp_path):
    (tmp_path / "s.toml").write_bytes(b"[factors]\nk = [12]\n# \xff\xfe\n")
    with pytest.raises(StudyError, match="not UTF-8 text"):
        load_study(tmp_path / "s.toml")
    (tmp_path / "s.toml").write_bytes(b"# " + b"x" * 2_000_000)
    with pytest.raises(StudyError, match="a study file is at most 1,000,000 bytes"):
        load_study(tmp_path / "s.toml")
    with pytest.raises(StudyError, match="is a folder, not a study file"):
        load_study(tmp_path)


def test_the_cli_prints_one_line_for_a_bad_study_file(tmp_path, capsys):
    from femurbook.cli import main

    (tmp_path / "s.toml").write_text('study = "ci"\n[factors]\nk = [12]\n')
    assert main(["study", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "[study]: expected a table" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_key_lines_finds_tables_dotted_keys_and_skips_multiline_values():
    text = "\n".join([
        "# a study",                                   # 1
        "[study]",                                     # 2
        'name = "x"',                                  # 3
        '"design" = "grid"',                           # 4
        'description = """',                          # 5
        "samples = 3",                                 # 6  (inside the string: not a key)
        '"""',                                         # 7
        "[factors.mode_1]",                            # 8
        "range = [",                                   # 9
        "  -1.0, 1.0]",                                # 10
        "levels = 3",                                  # 11
        "[factors]",                                   # 12
        "k = {range = [3, 9], levels = 2}",            # 13
        "mode_2 . levels = 2",                         # 14
    ])
    lines = key_lines(text)
    assert lines[("study",)] == 2 and lines[("study", "name")] == 3 and lines[("study", "design")] == 4
    assert ("study", "samples") not in lines
    assert lines[("factors", "mode_1")] == 8 and lines[("factors", "mode_1", "range")] == 9
    assert lines[("factors", "mode_1", "levels")] == 11
    assert lines[("factors",)] == 12 and lines[("factors", "k")] == 13 and lines[("factors", "mode_2", "levels")] == 14


# --------------------------------------------------------------------------- the generated page
def test_the_committed_documentation_is_the_schemas():
    """docs/ holds what `python -m femurbook.pipeline.study.docs` writes from the schema today."""
    from femurbook.pipeline.study.docs import DOC_FILES

    for name, make in DOC_FILES.items():
        assert (ROOT / "docs" / name).read_text() == make(), (
            f"docs/{name} is out of date: run python -m femurbook.pipeline.study.docs")


def test_the_schema_is_a_valid_json_schema_naming_every_factor_and_output():
    from jsonschema import Draft202012Validator

    from femurbook.femur.model import PAPER_EDGE
    from femurbook.pipeline.study import DEFAULTS, known_factors

    schema = study_schema()
    Draft202012Validator.check_schema(schema)
    v = Draft202012Validator(schema)
    # the stem factors have no paper value (None: the stem file's); the default stem's stands in
    stem = {"stem_E": 110000.0, "stem_length": 130.0}
    for name in known_factors():    # the paper's value of every factor is a valid level, and a valid [base] value
        paper = (0.0 if name.startswith("mode_") else PAPER_EDGE if name == "edge" else stem[name] if name in stem
                 else DEFAULTS[name])
        assert v.is_valid({"base": {name: paper}, "factors": {name: [paper]}}), name
        assert not v.is_valid({"factors": {name + "x": [paper]}})
    assert schema["properties"]["outputs"]["properties"]["collect"]["items"]["enum"] == list(OUTPUTS)
    assert not v.is_valid({"factors": {"mode_0": [1.0]}}) and not v.is_valid({"factors": {"mode_27": [1.0]}})
    # [base]'s options are the runner's, with the units and sides the model reads
    from femurbook.femur.surface import UNITS
    from femurbook.pipeline.study import BASE_KEYS
    from femurbook.pipeline.study.schema import BASE_OPTIONS

    assert set(BASE_OPTIONS) == set(BASE_KEYS)
    assert BASE_OPTIONS["units"]["enum"] == sorted(UNITS) and BASE_OPTIONS["side"]["enum"] == ["left", "right"]


# --------------------------------------------------------------------------- valid study files
_STRAINS = {"target_strain": (1.01e-3, 1.49e-3), "lazy_zone_low": (3e-4, 1.2e-3),
            "lazy_zone_high": (1.3e-3, 0.02), "resorption_strain": (1e-5, 9e-4)}
_FLOAT = {**_STRAINS, "edge": (4.0, 20.0), "load_scale": (0.1, 10.0), **{f"mode_{i}": (-3.0, 3.0) for i in (1, 2, 26)}}
_ACTIVITIES = ["stance", "walking", "stairs", "sit_to_stand"]


def _values(name):
    if name in _FLOAT:
        lo, hi = _FLOAT[name]
        return st.floats(lo, hi, allow_nan=False)
    if name == "k":
        return st.integers(3, 64)
    if name in CHOICES:
        return st.sampled_from(CHOICES[name])
    assert name == "loads"
    return st.lists(st.sampled_from(_ACTIVITIES), min_size=1, max_size=3, unique=True).map(",".join)


@st.composite
def valid_studies(draw):
    design = draw(st.sampled_from(["grid", "one-at-a-time", "random", "sobol"]))
    numeric = ["k", "edge", "load_scale", "mode_1", "mode_2", "mode_26", draw(st.sampled_from(sorted(_STRAINS)))]
    pool = numeric if design == "sobol" else numeric + ["loads", "contact", "supports"]
    names = draw(st.lists(st.sampled_from(pool), min_size=1, max_size=3, unique=True))
    if "load_scale" in names:       # load_scale scales the paper's load case only
        names = [n for n in names if n not in ("loads", "contact", "supports")]
    factors = {}
    for n in names:
        kind = "list" if n not in _FLOAT and n != "k" else draw(st.sampled_from(
            ["range"] if design == "sobol" else ["list", "range"] + (["distribution"] if design == "random"
                                                                      and n.startswith("mode_") else [])))
        if kind == "list":
            factors[n] = draw(st.lists(_values(n), min_size=1, max_size=3, unique_by=str))
        elif kind == "distribution":
            factors[n] = {"distribution": "normal"}
        else:
            lo, hi = sorted(draw(st.lists(_values(n), min_size=2, max_size=2, unique=True)))
            factors[n] = {"range": [lo, hi]}
            if design in ("grid", "one-at-a-time"):
                factors[n]["levels"] = draw(st.integers(2, 4))
    head = {"name": draw(st.text(st.characters(blacklist_categories=("Cs",)), min_size=1, max_size=20)),
            "design": design}
    if design in ("random", "sobol"):
        head["seed"] = draw(st.integers(0, 2**32 - 1))
        head["samples"] = draw(st.sampled_from([1, 2, 4, 8]))    # Saltelli's scheme: a power of 2
    base = {}
    if draw(st.booleans()) and "edge" not in names:
        base["quick"] = True
    if draw(st.booleans()):
        base["max_iter"] = draw(st.integers(1, 100))
    if draw(st.booleans()):
        base["side"] = draw(st.sampled_from(["left", "right"]))
    study = {"study": head, "base": base, "factors": factors}
    if draw(st.booleans()):
        study["outputs"] = {"collect": draw(st.lists(st.sampled_from(list(OUTPUTS)), min_size=1, max_size=4,
                                                     unique=True))}
    return study


def _as_file(study: Study) -> dict:
    """A study file (as a dict) of a parsed study: its factors as the study holds them."""
    head = {"name": study.name, "design": study.design}
    if study.seed is not None:
        head.update(seed=study.seed, samples=study.samples)
    return {"study": head, "base": dict(study.base), "factors": study.factors,
            "outputs": {"collect": study.outputs}}


@settings(max_examples=60, **SETTINGS)
@given(data=valid_studies())
def test_valid_study_files_round_trip(tmp_path_factory, data):
    pytest.importorskip("SALib")
    tmp = tmp_path_factory.mktemp("valid")
    study = _load(tmp, toml(data))
    # what the file says, the study holds
    assert study.name == data["study"]["name"] and study.design == data["study"]["design"]
    assert study.base == data["base"]
    assert study.outputs == data.get("outputs", {}).get("collect", list(DEFAULT_OUTPUTS))
    for n, spec in data["factors"].items():
        got = study.factors[n]
        if isinstance(spec, list):
            assert got == spec and [type(v) for v in got] == [type(v) for v in spec]
        elif "levels" in spec:
            assert got[0] == spec["range"][0] and got[-1] == spec["range"][1]
            assert len(got) == spec["levels"] or n == "k"
        else:
            assert got == spec
    # the runs: as many as counted; a grid of lists is their product, each combination once
    assert 1 <= len(study.runs) <= run_count(study.design, data["factors"], data["study"].get("samples"))
    assert [r.id for r in study.runs] == [f"run-{i:03d}" for i in range(len(study.runs))]
    if study.design == "grid":
        names = list(study.factors)
        assert {tuple(r.values[n] for n in names) for r in study.runs} == set(
            itertools.product(*(study.factors[n] for n in names)))
        assert len(study.runs) == math.prod(len(study.factors[n]) for n in names)
    # and the study, written back as a file, is the same study
    again = _load(tmp, toml(_as_file(study)), name="again.toml")
    assert again.to_dict() == study.to_dict()


# --------------------------------------------------------------------------- bad study files
_junk = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(st.characters(blacklist_categories=("Cs",)),
                                                                       max_size=12)
    | st.dates() | st.sampled_from(["grid", "sobol", "mode_1", "k", "range", "levels", "normal", "iterations",
                                    "left", "mm", "point", "stance,walking", ""]),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
        st.sampled_from(["range", "levels", "distribution", "collect", "name", "k", "mode_1", "x"]) | st.text(max_size=5),
        inner, max_size=3),
    max_leaves=8)


def _paths(d, prefix=()):
    yield prefix
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _paths(v, (*prefix, i))


def _set(d, path, value):
    for p in path[:-1]:
        d = d[p]
    d[path[-1]] = value


def _no_none(v):
    """TOML has no null: a None becomes an empty table, which TOML has."""
    if v is None:
        return {}
    if isinstance(v, dict):
        return {k: _no_none(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_no_none(x) for x in v]
    return v


@st.composite
def bad_studies(draw):
    study = json.loads(json.dumps(draw(valid_studies())))
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(study))[1:]
        action = draw(st.sampled_from(["replace", "add", "delete"]))
        path = draw(st.sampled_from(paths)) if paths else ()
        if action == "replace" and path:
            _set(study, path, _no_none(draw(_junk)))
        elif action == "delete" and path:
            parent = study
            for p in path[:-1]:
                parent = parent[p]
            del parent[path[-1]]
        else:
            target = study
            for p in path:
                if not isinstance(target[p], (dict, list)):
                    break
                target = target[p]
            junk = _no_none(draw(_junk))
            if isinstance(target, dict):
                target[draw(st.text(max_size=8))] = junk
            elif isinstance(target, list):
                target.append(junk)
    return study


def _one_line_or_study(path):
    try:
        return load_study(path)
    except StudyError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.startswith(str(path)), msg
        return None


@settings(max_examples=200, **SETTINGS)
@given(data=bad_studies())
def test_generated_bad_study_files_give_one_line_study_errors(tmp_path_factory, data):
    tmp = tmp_path_factory.mktemp("bad")
    f = tmp / "s.toml"
    f.write_text(toml(data), encoding="utf-8")
    study = _one_line_or_study(f)
    if study is not None:                    # the changes left a valid study: it holds at most MAX_RUNS runs
        assert 1 <= len(study.runs) <= MAX_RUNS


@settings(max_examples=100, **SETTINGS)
@given(text=st.one_of(
    st.text(max_size=200),
    st.lists(st.sampled_from(["[study]", "[base]", "[factors]", "[outputs]", "[factors.mode_1]", "k = [12]",
                              "mode_1 = [1.0]", "range = [0, 1]", "levels = 3", 'design = "random"', "seed = 1",
                              "samples = 3", "quick = true", "collect = []", "x = 1", "[[factors]]", "= 1", "\"",
                              "mode_1 = {distribution = \"normal\"}", "edge = 5", "k = 12"]),
             max_size=8).map("\n".join)))
def test_generated_text_gives_a_study_or_one_line_error(tmp_path_factory, text):
    tmp = tmp_path_factory.mktemp("text")
    f = tmp / "s.toml"
    f.write_text(text, encoding="utf-8")
    _one_line_or_study(f)


@settings(max_examples=100, **SETTINGS)
@given(data=st.dictionaries(st.sampled_from(["study", "base", "factors", "outputs", "other"]), _junk, max_size=4))
def test_generated_documents_give_one_line_study_errors(data):
    """parse_study on any parsed document (the API's entry, no file): a Study or one StudyError line."""
    try:
        parse_study(data, source="api.toml")
    except StudyError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("api.toml")


def test_a_preset_in_base_reaches_every_run(tmp_path):
    """[base] preset: every run's parameters are the preset's, the factors on top of it."""
    from femurbook.method import presets
    from femurbook.pipeline.study.spec import params_for

    path = tmp_path / "s.toml"
    path.write_text('[base]\npreset = "phillips2015"\nquick = true\n[factors]\ntarget_strain = [1200e-6, 1300e-6]\n')
    study = load_study(path)
    cfgs = [study.run_config(r) for r in study.runs]
    assert [c["preset"] for c in cfgs] == ["phillips2015"] * 2
    p = params_for(cfgs[1], presets.parameters(cfgs[1]["preset"]))
    assert p.bar_radius.spacing == "area" and p.shell_relaxation == 0.5 and p.shell_thickness.maximum == 8.0
    assert p.mechanostat.target_strain == 1300e-6
    path.write_text('[base]\npreset = "phillips2016"\n[factors]\nk = [12]\n')
    with pytest.raises(StudyError, match=r"line 2: \[base\] preset: expected one of .*phillips2015.*found 'phillips2016'"):
        load_study(path)
