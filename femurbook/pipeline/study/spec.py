"""The study file: a TOML document read, validated and expanded into runs.

:func:`load_study` reads the file and :func:`parse_study` checks it against the schema
(:mod:`.schema`, built from the catalogue), then the rules that tie keys together and the
number of runs, naming any problem with its file, line and key; the design
(``grid``, ``one-at-a-time``, ``random``, or ``sobol``: Saltelli's scheme through SALib)
expands the factors into :class:`Run` objects, and every run's parameters are built at
once so that inconsistent values fail before any run starts.
"""
from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import FemurbookError
from .catalogue import (BASE_KEYS, CATEGORICAL_FACTORS, DEFAULT_OUTPUTS, DEFAULTS, INTEGER_FACTORS, NUMERIC_FACTORS,
                        StudyError, _default, _is_mode)
from .schema import DESIGNS, MAX_FILE_BYTES, MAX_RUNS, check_study_data, fail, key_lines, shown, where

STUDY_FORMAT = "femurbook-study-1"


@dataclass(frozen=True)
class Run:
    """One run of a study: its id (``run-NNN``) and the value of every factor."""

    id: str
    values: dict


@dataclass
class Study:
    """A validated study: base configuration, factors, outputs and the expanded runs."""

    name: str
    design: str
    base: dict
    factors: dict          # name -> list of levels, or {"range": [lo, hi]} / {"distribution": "normal"}
    outputs: list
    runs: list = field(default_factory=list)
    seed: int | None = None
    samples: int | None = None
    source: str = "<study>"
    folder: Path = Path(".")

    def to_dict(self) -> dict:
        return {"format": STUDY_FORMAT, "name": self.name, "design": self.design, "base": self.base,
                "factors": self.factors, "outputs": self.outputs, "seed": self.seed, "samples": self.samples,
                "runs": [{"id": r.id, "values": r.values} for r in self.runs]}

    def run_config(self, run: Run) -> dict:
        """Everything :func:`execute_run` needs for ``run``: base values with the run's factors on top."""
        cfg = {"quick": False, "max_iter": None, "figures": False, "units": "mm", "side": "left", "preset": ""}
        cfg.update({k: v for k, v in self.base.items() if k in BASE_KEYS})
        values = {k: v for k, v in self.base.items() if k not in BASE_KEYS}
        values.update(run.values)
        cfg["modes"] = {int(k[5:]): float(v) for k, v in values.items() if _is_mode(k) and float(v) != 0.0}
        for name in list(NUMERIC_FACTORS) + list(CATEGORICAL_FACTORS):
            cfg[name] = values.get(name, DEFAULTS[name])
        if cfg["surface"]:
            p = Path(cfg["surface"])
            cfg["surface"] = str(p if p.is_absolute() else (self.folder / p).resolve())
        if cfg["implant"] and cfg["implant"] != "default":
            p = Path(cfg["implant"])
            cfg["implant"] = str(p if p.is_absolute() else (self.folder / p).resolve())
        return cfg


def _fail(source, msg, path=(), lines=None):
    fail(source, msg, path, lines)


def _clean(name, v):
    """A value the schema accepted, as the runs use it (shape modes and numbers as floats, k an int)."""
    if name in CATEGORICAL_FACTORS:
        return v
    return int(v) if name in INTEGER_FACTORS else float(v)


def _check_loads(source, name, v, path, lines):
    if name == "loads" and v:
        from ...femur.loadcases import parse_activities

        try:
            parse_activities(v)
        except FemurbookError as exc:
            _fail(source, f"{where(path)}: {exc}", path, lines)


def _levels(source, name, spec, design, lines=None):
    """The factor's spec (schema-checked) cleaned: a list of levels, or a dict with a range or a
    distribution (random, sobol)."""
    path = ["factors", name]
    if isinstance(spec, list):
        vals = [_clean(name, v) for v in spec]
        for i, v in enumerate(vals):
            _check_loads(source, name, v, path + [i], lines)
        if len(set(map(str, vals))) != len(vals):
            _fail(source, f"{where(path)}: values repeat, found {shown(spec)}; give each value once", path, lines)
        return vals
    if "distribution" in spec:
        if set(spec) != {"distribution"}:
            _fail(source, f"{where(path)}: a distribution takes no range or levels", path, lines)
        if design != "random":
            _fail(source, f"{where(path)}: a distribution needs design = \"random\", found {design!r}", path, lines)
        return {"distribution": "normal"}
    if "range" not in spec:
        _fail(source, f"{where(path)}: expected range = [low, high]"
                      f"{' and levels = n' if design in ('grid', 'one-at-a-time') else ''}, found {shown(spec)}",
              path, lines)
    lo, hi = (_clean(name, v) for v in spec["range"])
    if not lo < hi:
        _fail(source, f"{where(path)}: range {spec['range']} must be [low, high] with low < high",
              path, lines)
    if design in ("random", "sobol"):
        if "levels" in spec:
            _fail(source, f"{where(path)}: levels make no sense for design = {design!r}; give range only",
                  path, lines)
        return {"range": [lo, hi]}
    if "levels" not in spec:
        _fail(source, f"{where(path)}: a range needs levels = a whole number >= 2 for design = {design!r}",
              path, lines)
    vals = np.linspace(lo, hi, int(spec["levels"]))
    if name in INTEGER_FACTORS:
        vals = np.unique(np.round(vals).astype(int))
    return [_clean(name, float(v)) for v in vals]


def run_count(design: str, factors: dict, samples) -> int:
    """How many runs ``factors`` (name -> list of levels, or a range/levels or distribution table)
    expand into, counted without expanding them (an upper bound where whole-number levels merge)."""
    counts = [len(f) if isinstance(f, list) else int(f.get("levels", 1)) for f in factors.values()]
    if design == "grid":
        return math.prod(counts)
    if design == "one-at-a-time":
        return 1 + sum(counts)
    if design == "random":
        return int(samples)
    return int(samples) * (len(factors) + 2)


def _expand(study: Study) -> list[dict]:
    names = list(study.factors)
    f = study.factors
    if study.design == "grid":
        return [dict(zip(names, combo)) for combo in itertools.product(*(f[n] for n in names))]
    if study.design == "one-at-a-time":
        base = {n: study.base.get(n, _default(n)) for n in names}
        rows = [dict(base)]
        for n in names:
            for v in f[n]:
                row = dict(base, **{n: v})
                if row not in rows:
                    rows.append(row)
        return rows
    if study.design == "random":
        rng = np.random.default_rng(study.seed)
        rows = [{} for _ in range(study.samples)]
        for n in names:  # one factor at a time, in file order: adding a factor keeps the others' draws
            spec = f[n]
            if isinstance(spec, list):
                draws = [spec[i] for i in rng.integers(0, len(spec), study.samples)]
            elif "distribution" in spec:
                from ...femur.shape_model import MAX_SD

                draws = np.clip(rng.standard_normal(study.samples), -MAX_SD, MAX_SD).tolist()
            else:
                draws = rng.uniform(*spec["range"], study.samples).tolist()
                if n in INTEGER_FACTORS:
                    draws = [int(round(d)) for d in draws]
            for row, d in zip(rows, draws):
                row[n] = d
        return rows
    # sobol: Saltelli's scheme through SALib
    problem = sobol_problem(study)
    try:
        from SALib.sample import sobol as sobol_sample
    except ImportError:
        raise StudyError(f"{study.source}: design = \"sobol\" needs SALib: pip install SALib") from None
    x = sobol_sample.sample(problem, study.samples, calc_second_order=False, seed=study.seed)
    return [{n: (int(round(v)) if n in INTEGER_FACTORS else float(v)) for n, v in zip(names, row)} for row in x]


def sobol_problem(study: Study) -> dict:
    """The SALib problem of a sobol design: names and [low, high] bounds of its factors."""
    return {"num_vars": len(study.factors), "names": list(study.factors),
            "bounds": [study.factors[n]["range"] for n in study.factors]}


def _check_run(study: Study, run: Run, lines=None):
    """Build the run's parameters and check its model's inputs now, so that inconsistent values (a
    reversed lazy zone, a missing surface, a bad side) fail before any run starts."""
    from ...femur.model import check_inputs
    from ...method.mechanostat import PAPER

    src = study.source
    label = f"{run.id} ({_describe(run.values)})"
    try:
        cfg = study.run_config(run)
    except (OSError, ValueError) as exc:
        _fail(src, f"{label}: surface {run.values.get('surface', study.base.get('surface'))!r} is not a usable "
                   f"file name ({exc})", ["factors", "surface"] if "surface" in run.values else ["base", "surface"],
              lines)
    try:
        params_for(cfg, PAPER)
    except FemurbookError as exc:
        _fail(src, f"{label}: {exc}", [], lines)
    if cfg["surface"]:
        try:
            exists = Path(cfg["surface"]).is_file()
        except (OSError, ValueError):
            exists = False
        if not exists:
            _fail(src, f"{run.id}: surface file {cfg['surface']} does not exist",
                  ["factors", "surface"] if "surface" in run.values else ["base", "surface"], lines)
    if cfg["surface"] and cfg["modes"]:
        _fail(src, f"{run.id}: shape modes apply to the LLP26 femur only, not to the surface {cfg['surface']}",
              [], lines)
    if cfg["load_scale"] != 1.0 and (cfg["loads"] or cfg["contact"] != "point" or cfg["supports"] != "fixed"):
        _fail(src, f"{run.id}: load_scale scales the paper's load case only; not with loads, contact "
                   "or supports changed", [], lines)
    try:   # the load options as the run will check them: a daily stimulus needs activities and their cycles
        from ..options import parse_cycles
        from ..run import load_setup

        load_setup(cfg["loads"] or None, cfg["contact"], cfg["supports"], cfg["stimulus"], None,
                   parse_cycles(cfg["cycles"]) if cfg["cycles"] else None)
    except FemurbookError as exc:
        _fail(src, f"{label}: {exc}", [], lines)
    if cfg["edge"] is not None and cfg["quick"]:
        _fail(src, "give either quick = true or an edge, not both", ["base", "quick"], lines)
    _check_implant(src, run, cfg, lines)
    try:
        check_inputs(cfg["edge"], cfg["surface"] or None, cfg["units"], cfg["side"], cfg["modes"] or None)
    except FemurbookError as exc:
        _fail(src, f"{label}: {exc}", [], lines)


def _check_implant(src, run: Run, cfg: dict, lines=None):
    """An implant run's stem file read and its stem built now; stem factors only with an implant;
    an implant run is the quick femur under the paper's loads."""
    from ...femur.stem_spec import read_stem_spec

    stem_keys = [k for k in ("stem_E", "stem_length") if cfg[k] is not None]
    if not cfg["implant"]:
        if stem_keys:
            _fail(src, f"{run.id}: {stem_keys[0]} changes the hip stem: give implant too (a stem file, or \"default\")",
                  ["factors", stem_keys[0]] if stem_keys[0] in run.values else ["base", stem_keys[0]], lines)
        return
    where = ["factors", "implant"] if "implant" in run.values else ["base", "implant"]
    others = [k for k in ("surface", "loads", "edge") if cfg[k]] + [k for k in ("k", "load_scale") if
                                                                     cfg[k] != DEFAULTS[k]] + (["modes"] if cfg["modes"] else [])
    from ..options import STUDY_CHOICES

    others += [k for k in ("cycles",) if cfg[k]] + [k for k in STUDY_CHOICES if cfg[k] != STUDY_CHOICES[k].default]
    if others:
        name = others[0]
        _fail(src, f"{run.id}: an implant run is the quick femur under the paper's loads; {name} does not apply to it",
              where, lines)
    try:
        spec = read_stem_spec(None if cfg["implant"] == "default" else cfg["implant"])
        changes = {k: v for k, v in (("E", cfg["stem_E"]), ("length", cfg["stem_length"])) if v is not None}
        spec.with_stem(**changes)
    except FemurbookError as exc:
        _fail(src, f"{run.id}: {exc}", where, lines)


def _describe(values: dict) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items()) or "base"


def parse_study(data: dict, source: str = "<study>", folder=".", lines=None) -> Study:
    """A :class:`Study` from the parsed TOML dict, validated; :class:`StudyError` names any problem.

    The schema (:mod:`.schema`) first, then the rules across keys, the number of runs (before any
    is expanded) and every run's parameters. ``lines``: where the file's keys are (:func:`key_lines`).
    """
    check_study_data(data, source, lines)
    head = data.get("study", {})
    name = head.get("name", Path(source).stem)
    design = head.get("design", "grid")
    seed, samples = head.get("seed"), head.get("samples")
    if design in ("random", "sobol"):
        if samples is None:
            _fail(source, f"[study] design = {design!r} needs samples = a whole number >= 1", ["study", "design"], lines)
        if seed is None:
            _fail(source, f"[study] design = {design!r} needs seed = a whole number (results must be repeatable)",
                  ["study", "design"], lines)

    base = {}
    for k, v in data.get("base", {}).items():
        base[k] = v if k in BASE_KEYS else _clean(k, v)
        if k not in BASE_KEYS:
            _check_loads(source, k, v, ["base", k], lines)

    factors = {}
    for k, spec in data["factors"].items():
        if k in base:
            _fail(source, f"factor {k} is both in [base] and in [factors]; keep one", ["factors", k], lines)
        factors[k] = _levels(source, k, spec, design, lines)
    if design == "sobol":
        bad = [k for k, s in factors.items() if not (isinstance(s, dict) and "range" in s)]
        if bad:
            _fail(source, f"design = \"sobol\" needs every factor as range = [low, high]; not {', '.join(bad)}",
                  ["factors", bad[0]], lines)
    n = run_count(design, factors, samples)
    if n > MAX_RUNS:
        _fail(source, f"the {design} design expands into {n:,} runs; at most {MAX_RUNS:,} are allowed: use "
                      "fewer factors or levels, or design = \"random\" with fewer samples",
              ["study", "samples"] if design in ("random", "sobol") else ["factors"], lines)

    collect = data.get("outputs", {}).get("collect", list(DEFAULT_OUTPUTS))
    study = Study(name=name, design=design, base=base, factors=factors, outputs=list(collect), seed=seed,
                  samples=samples, source=source, folder=Path(folder))
    rows = _expand(study)
    width = max(3, len(str(len(rows) - 1)))
    study.runs = [Run(f"run-{i:0{width}d}", row) for i, row in enumerate(rows)]
    for run in study.runs:
        _check_run(study, run, lines)
    if base.get("surface"):
        _check_base_surface(study, lines)
    return study


def _check_base_surface(study: Study, lines=None):
    """Read the surface every run of the study uses ([base] surface), with its units and side, and
    check it measures like an adult femur: a wrong file, unit or side is named before any run."""
    from ...femur.model import femur_surface

    cfg = study.run_config(study.runs[0])
    try:
        femur_surface(cfg["surface"], cfg["units"], cfg["side"])
    except (FemurbookError, OSError, ValueError) as exc:  # ValueError: a decoding error of an unreadable file
        text = (str(exc).splitlines() or [type(exc).__name__])[0]
        _fail(study.source, f"[base] surface {study.base['surface']!r}: {text}", ["base", "surface"], lines)


def load_study(path) -> Study:
    """Read and validate a study file (TOML)."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib
    path = Path(path)
    try:
        size = path.stat().st_size
        if path.is_dir():
            raise StudyError(f"{path} is a folder, not a study file")
        if size > MAX_FILE_BYTES:
            raise StudyError(f"{path} holds {size:,} bytes; a study file is at most {MAX_FILE_BYTES:,} bytes "
                             "(is it the right file?)")
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise StudyError(f"no study file {path}") from None
    except UnicodeDecodeError as exc:
        raise StudyError(f"cannot read study file {path}: it is not UTF-8 text ({exc.reason} at byte "
                         f"{exc.start})") from None
    except OSError as exc:
        raise StudyError(f"cannot read study file {path}: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise StudyError(f"{path}: not a study file: its values are nested hundreds of levels deep (a study file has four)") from None
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"\s*\(at line (\d+), column (\d+)\)$", msg)
        where_ = f", line {m.group(1)}, column {m.group(2)}" if m else ""
        msg = msg[:m.start()] if m else msg.replace(" (at end of document)", "")
        raise StudyError(f"{path}{where_}: not valid TOML: {msg}") from None
    return parse_study(data, source=str(path), folder=path.parent.resolve(), lines=key_lines(text))


def params_for(cfg: dict, base_params):
    """The run's :class:`~femurbook.method.mechanostat.AdaptationParameters` (mechanostat values replaced)."""
    from dataclasses import replace

    m = base_params.mechanostat
    m = replace(m, target_strain=cfg["target_strain"], lazy_zone=(cfg["lazy_zone_low"], cfg["lazy_zone_high"]),
                resorption_strain=cfg["resorption_strain"])
    params = base_params.replace(mechanostat=m)
    if cfg.get("max_iter") is not None:
        params = params.replace(max_iterations=cfg["max_iter"])
    return params
