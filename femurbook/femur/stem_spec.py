"""A stem described in a TOML file: read, checked key by key, turned into the operated femur's inputs.

The file has a ``name`` and four tables, every key optional (the shipped default,
``femurbook/data/stem-default.toml``, shows them all): ``[stem]`` the geometry of
:class:`~femurbook.femur.stem.Stem` (mm, degrees), ``[material]`` its ``E`` (MPa), ``nu``,
``name`` and ``source``, ``[osteotomy]`` the neck cut (:class:`~femurbook.femur.stem.Osteotomy`),
``[mesh]`` the bone's ``edge`` and the ``stem_edge`` (mm). A bad file is refused with one line
that names the file, the key and what to write instead (:class:`~femurbook.errors.StemSpecError`).
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..errors import ParameterError, StemSpecError
from .stem import Osteotomy, Stem

#: the shipped default stem description
DEFAULT_SPEC = Path(__file__).resolve().parent.parent / "data" / "stem-default.toml"

#: every key a stem file may hold: table -> {key: (kind, what it is)}
KEYS = {
    "stem": {"length": ("length", "the body's length, tip to top, mm"),
             "proximal": ("pair", "two half-widths of the top section, mm, e.g. [10.0, 7.0]"),
             "distal": ("pair", "two half-widths of the tip section, mm, e.g. [4.5, 4.5]"),
             "neck_angle": ("number", "degrees between body and neck, 95 to 170"),
             "offset": ("length", "mm from the body axis to the head centre"),
             "neck_radius": ("length", "mm"), "head_radius": ("length", "mm")},
    "material": {"name": ("text", "the material's name"), "E": ("modulus", "Young's modulus, MPa"),
                 "nu": ("number", "Poisson's ratio, between -1 and 0.5"),
                 "source": ("text", "where the modulus comes from")},
    "osteotomy": {"level": ("length", "mm below the head centre"),
                  "angle": ("number", "degrees to the shaft axis, 10 to 80")},
    "mesh": {"edge": ("length", "the bone's surface edge, mm"), "stem_edge": ("length", "the edge near the stem, mm")},
}


@dataclass(frozen=True)
class StemSpec:
    """A checked stem description: the stem, the cut and the mesh sizes (mm), with its words."""

    stem: Stem = field(default_factory=Stem)
    osteotomy: Osteotomy = field(default_factory=Osteotomy)
    edge: float = 9.0
    stem_edge: float = 3.0
    name: str = "stem"
    material: str = ""
    source: str = ""
    path: str = "<stem>"

    def with_stem(self, **changes) -> "StemSpec":
        """The same description with stem fields changed (e.g. ``E=210000.0``, ``length=150.0``),
        checked as the file's keys are."""
        known = dict(KEYS["stem"], E=KEYS["material"]["E"], nu=KEYS["material"]["nu"])
        for key, v in changes.items():
            if key not in known:
                raise StemSpecError(f"a stem has no {key!r}; change one of {', '.join(known)}")
            _value("the stem's", key, *known[key], v)
        try:
            return replace(self, stem=replace(self.stem, **changes))
        except ParameterError as err:
            raise StemSpecError(str(err)) from None

    def to_dict(self) -> dict:
        s, c = self.stem, self.osteotomy
        return {"name": self.name, "file": self.path,
                "stem": {"length": s.length, "proximal": list(s.proximal), "distal": list(s.distal),
                         "neck_angle": s.neck_angle, "offset": s.offset, "neck_radius": s.neck_radius,
                         "head_radius": s.head_radius},
                "material": {"name": self.material, "E": s.E, "nu": s.nu, "source": self.source},
                "osteotomy": {"level": c.level, "angle": c.angle},
                "mesh": {"edge": self.edge, "stem_edge": self.stem_edge}}


def _value(where, key, kind, what, v):
    """The value ``v`` of ``key`` checked as ``kind``; a one-line StemSpecError otherwise."""
    if kind == "text":
        if not isinstance(v, str):
            raise StemSpecError(f"{where} {key} must be text in quotes ({what}), got {v!r}")
        return v
    if kind == "pair":
        if not (isinstance(v, list) and len(v) == 2 and all(_number(x) and x > 0 for x in v)):
            raise StemSpecError(f"{where} {key} must be {what}; got {v!r}")
        return (float(v[0]), float(v[1]))
    if not _number(v):
        raise StemSpecError(f"{where} {key} must be a number ({what}), got {v!r}")
    if kind in ("length", "modulus") and v <= 0:
        raise StemSpecError(f"{where} {key} must be positive ({what}), got {v!r}")
    if kind == "modulus" and v < 1000.0:
        raise StemSpecError(f"{where} {key} = {v!r} is in MPa: a stem material is 1000 MPa or more (a metal about 100000), "
                            f"give {v * 1000:g} if you meant GPa")
    return float(v)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def parse_stem_spec(data: dict, path: str = "<stem>") -> StemSpec:
    """A :class:`StemSpec` from the parsed TOML ``data`` of the file ``path``."""
    top = set(data) - set(KEYS) - {"name"}
    if top:
        key = sorted(top)[0]
        raise StemSpecError(f"{path}: unknown key {key!r}; a stem file has name and the tables "
                            f"{', '.join('[' + t + ']' for t in KEYS)}")
    values = {}
    for table, known in KEYS.items():
        part = data.get(table, {})
        where = f"{path}: [{table}]"
        if not isinstance(part, dict):
            raise StemSpecError(f"{path}: {table} must be a table [{table}] with keys {', '.join(known)}")
        for key, v in part.items():
            if key not in known:
                raise StemSpecError(f"{where} has no key {key!r}; its keys are {', '.join(known)}")
            values[(table, key)] = _value(where, key, *known[key], v)
    name = data.get("name", "stem")
    if not isinstance(name, str):
        raise StemSpecError(f"{path}: name must be text in quotes, got {name!r}")
    stem_args = {k: v for (t, k), v in values.items() if t == "stem"}
    stem_args.update({k: v for (t, k), v in values.items() if t == "material" and k in ("E", "nu")})
    cut_args = {k: v for (t, k), v in values.items() if t == "osteotomy"}
    try:
        stem, cut = Stem(**stem_args), Osteotomy(**cut_args)
    except ParameterError as err:
        raise StemSpecError(f"{path}: {err}") from None
    mesh = {k: v for (t, k), v in values.items() if t == "mesh"}
    return StemSpec(stem=stem, osteotomy=cut, edge=mesh.get("edge", 9.0), stem_edge=mesh.get("stem_edge", 3.0),
                    name=name, material=values.get(("material", "name"), ""),
                    source=values.get(("material", "source"), ""), path=str(path))


def read_stem_spec(path=None) -> StemSpec:
    """The stem described in the TOML file ``path`` (None: the shipped default)."""
    p = Path(DEFAULT_SPEC if path is None else path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StemSpecError(f"--implant {p}: no such file; give the path of a stem TOML file "
                            f"(the default is {DEFAULT_SPEC})") from None
    except (OSError, UnicodeDecodeError) as err:
        raise StemSpecError(f"--implant {p}: cannot be read ({err}); give a readable UTF-8 TOML file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise StemSpecError(f"{p}: not valid TOML ({err}); see {DEFAULT_SPEC.name} for the format") from None
    return parse_stem_spec(data, str(p))
