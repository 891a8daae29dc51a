"""Three small runs whose checkpoints of format 2 (femurbook 0.6) are kept in tests/data/:
``tests/test_checkpoint_formats.py`` resumes them with this femurbook. :func:`as_format1`
rewrites a checkpoint in format 1 for the tests that resume that one.

The files were written by femurbook 0.6.0 with::

    python tests/_format2_structures.py tests/data

They cover every part of that format's fingerprint: bars and a shell under two load cases,
beams, and a bar network bonded to a solid tetrahedron.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from femurbook import Structure
from femurbook.method.mechanostat import PAPER

#: iterations each kept checkpoint holds (the runs converge later)
ITERATIONS = 1


def tripod() -> Structure:
    """Three bars from an apex to a shelled triangle base, fixed at the base."""
    th = np.radians([0, 120, 240])
    nodes = np.vstack([[0, 0, 40.0], np.column_stack([40 * np.cos(th), 40 * np.sin(th), np.zeros(3)])])
    s = Structure(nodes)
    s.add_bars([[0, 1], [0, 2], [0, 3]], area=np.pi * 0.01)
    s.add_shells([[1, 2, 3]], 1.0)
    s.fix([1, 2, 3])
    s.add_load([0], [0.0, 0.0, -30.0])
    return s


def tripod_cases() -> np.ndarray:
    """Two load cases at the tripod's apex (N): straight down, and down and sideways."""
    cases = np.zeros((2, 4, 6))
    cases[0, 0, :3] = [0.0, 0.0, -30.0]
    cases[1, 0, :3] = [10.0, 0.0, -20.0]
    return cases


def beam_pair() -> Structure:
    """Two beams in an L, fixed at the corner's far end, loaded at the free end."""
    s = Structure(np.array([[0.0, 0, 0], [20.0, 0, 0], [20.0, 15.0, 0]]))
    s.add_beams([[0, 1], [1, 2]], radius=0.3)
    s.fix([0])
    s.add_load([2], [0.0, 0.0, -2.0])
    return s


def bars_on_solid() -> Structure:
    """A corner tetrahedron (E = 1000 MPa) fixed on its base, its apex held by two bars to fixed
    nodes and loaded sideways."""
    nodes = np.array([[0.0, 0, 0], [10.0, 0, 0], [0, 10.0, 0], [0, 0, 10.0], [10.0, 10.0, 20.0], [-5.0, 8.0, 25.0]])
    s = Structure(nodes)
    s.add_solids([[0, 1, 2, 3]], 1000.0, nu=0.3)
    s.add_bars([[3, 4], [3, 5]], area=np.pi * 0.04)
    s.fix([0, 1, 2, 4, 5])
    s.add_load([3], [2.0, 3.0, 0.0])
    return s


#: name -> (structure, adapt keyword arguments)
RUNS = {
    "tripod-cases": (tripod, lambda: dict(cases=tripod_cases(), stimulus="daily", cycles=[1000.0, 50.0])),
    "beam-pair": (beam_pair, dict),
    "bars-on-solid": (bars_on_solid, dict),
}


def as_format1(checkpoint: Path, structure: Structure, lengths) -> None:
    """Rewrite a run's checkpoint in format 1 (every state in the ``.npz``, no states file), with
    the fingerprint that format carries; ``lengths`` of the trabecular elements (mm)."""
    from femurbook.method.checkpoint import _read_checkpoint, fingerprint_format2
    from femurbook.method.record import _result_arrays

    res, log = _read_checkpoint(checkpoint)
    res.bar_length, res.shell_area = np.asarray(lengths, float), structure.shell_area
    arrays = _result_arrays(res)
    arrays.update(format=np.array("femurbook-adaptation-checkpoint-1"), fingerprint=np.array(
        fingerprint_format2(structure, PAPER, res.bar_sections[0], res.shell_sections[0])))
    np.savez(checkpoint, **arrays)
    log.path.unlink()


def write(folder: Path) -> None:
    from femurbook.method.adaptation import adapt

    for name, (make, kwargs) in RUNS.items():
        adapt(make(), PAPER.replace(max_iterations=ITERATIONS), checkpoint=folder / f"format2-{name}.npz",
              progress=False, **kwargs())


if __name__ == "__main__":
    write(Path(sys.argv[1]))
