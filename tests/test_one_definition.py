"""One definition per idea: the paper's bone material and the fallback head radius are written
once, and every default that needs them reads that one definition."""
from __future__ import annotations

import ast
import inspect
from pathlib import Path

from femurbook import Structure
from femurbook.fe.material import E_BONE, NU_BONE
from femurbook.femur.landmarks import HEAD_RADIUS
from femurbook.femur.model import FemurModel
from femurbook.plane.domains import femur_domain

PACKAGE = Path(__file__).resolve().parents[1] / "femurbook"
#: a number, the one module allowed to write it, what it is
SINGLE = {18000.0: ("fe/material.py", "E of bone, MPa"), 23.0: ("femur/landmarks.py", "the fallback head radius, mm")}


def _numbers(path: Path):
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Constant) and type(node.value) is float:  # counts (23 bins) are not these
            yield node.lineno, node.value


def test_the_material_and_the_head_radius_are_written_once():
    found = [f"{p.relative_to(PACKAGE)}:{line}: {v:g} ({SINGLE[v][1]})"
             for p in sorted(PACKAGE.rglob("*.py")) for line, v in _numbers(p)
             if v in SINGLE and p.relative_to(PACKAGE).as_posix() != SINGLE[v][0]]
    assert not found, "write these as the named constant:\n" + "\n".join(found)


def test_the_reader_finds_a_written_number(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("def f(E=18000.0, r=23.0, n=23):\n    return E * 2.0\n", encoding="utf-8")
    assert sorted(v for _, v in _numbers(probe)) == [2.0, 23.0, 18000.0]


def test_every_default_reads_the_one_definition():
    assert (E_BONE, NU_BONE) == (18000.0, 0.3)  # the paper, p. 47 (Turner et al. 1999)
    for method, names in ((Structure.add_bars, ("E",)), (Structure.add_shells, ("E", "nu")),
                          (Structure.add_beams, ("E", "nu"))):
        params = inspect.signature(method).parameters
        assert [params[n].default for n in names] == [E_BONE, NU_BONE][: len(names)], method.__name__
    fields = FemurModel.__dataclass_fields__
    assert (fields["E"].default, fields["nu"].default) == (E_BONE, NU_BONE)
    assert inspect.signature(femur_domain).parameters["head_radius"].default == HEAD_RADIUS
