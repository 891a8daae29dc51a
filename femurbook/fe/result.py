"""``Result``: what a solve returns, and its recovery from the solved displacements.

Units: mm, N, MPa, rad; strains are dimensionless (not microstrain).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import FemurbookError
from . import assembly as _assembly
from .elements import KINDS


@dataclass
class Result:
    """What ``Structure.solve`` returns.

    displacement : (n, d) mm (d = 3, or 2 for a plane structure)
    rotation : (n, 3) rad, zero at bar-only nodes
    reactions : (n, 6) N and N·mm: forces and moments the supports exert on the structure
    residual : relative residual ‖K u − f‖ / ‖f‖ of the solve
    residual_bound : what the solve promises for it: max(REFINE_TOL, round-off floor / ‖f‖)
        (``femurbook.fe.solve.residual_floor``); ``residual <= residual_bound`` on every machine
    timings : wall seconds of the solve's steps: "assembly" (values into the fixed pattern,
        loads; the first solve also builds the pattern), "factor" (numeric factorisation; the
        first solve also the symbolic analysis), "substitution" (triangular solves and
        refinement), "recovery" (reactions and strains); and inside those "pattern" (the DOF map
        and K's pattern, 0 once built), "analysis" (the symbolic analysis, 0 once done) and
        "numeric_factor" (the numeric factorisation alone, with its value gather and pivot read)
    blocks : {kind: {field: array}} for every kind of :data:`~femurbook.fe.elements.KINDS`
        (empty arrays for a kind the structure does not have); ``strain`` is each kind's
        stimulus. Every field is also the attribute ``<element>_<field>``:

    bar_strain : (m,) axial strain, extension positive
    bar_force : (m,) axial force, N, tension positive
    shell_strain : (k,) largest |in-plane principal strain| over top and bottom surfaces
    shell_membrane_strain : (k, 3, 3) mid-surface membrane strain tensor at the centroid, global axes
    shell_surface_strain : dict with "top" and "bottom" (k, 3) [exx, eyy, gxy] at the centroid, in
        each triangle's own axes (x along edge 1→2, z its normal; they differ from triangle to
        triangle: ``femurbook.fe.shells.strain_tensor`` turns them into global tensors)
    beam_strain : (mb,) largest surface strain of each beam over both ends, |ε_axial| + r·|κ|,
        signed as its axial strain (the beams' stimulus, :func:`femurbook.fe.beams.surface_strains`)
    beam_axial_strain : (mb,) axial strain of each beam, extension positive
    beam_bending_strain : (mb, 2) bending surface strain r·|κ| at ends a and b
    beam_force : (mb,) axial force, N, tension positive
    solid_strain : (ms, 6) strain at each solid's centroid, [xx yy zz xy yz zx] with engineering
        shears, global axes (:mod:`femurbook.fe.solids`)
    solid_stress : (ms, 6) stress at each solid's centroid, MPa, same order
    solid_von_mises : (ms,) von Mises equivalent stress at each solid's centroid, MPa
    """

    displacement: np.ndarray
    rotation: np.ndarray
    reactions: np.ndarray
    residual: float
    timings: dict = field(default_factory=dict)
    residual_bound: float = float("nan")
    blocks: dict = field(default_factory=lambda: {name: cls.empty_results() for name, cls in KINDS.items()})

    def with_strains(self, strains: dict) -> "Result":
        """A copy whose kinds in ``strains`` ({kind: array}) have that ``strain`` instead (their
        other fields kept): how several load cases' stimuli become one result."""
        unknown = sorted(set(strains) - set(self.blocks))
        if unknown:
            raise FemurbookError(f"no element kind {unknown[0]!r}; the kinds are {', '.join(self.blocks)}")
        for kind, e in strains.items():
            if np.shape(e) != np.shape(self.blocks[kind]["strain"]):
                raise FemurbookError(f"the {kind}' strains must have shape {np.shape(self.blocks[kind]['strain'])}, "
                                     f"got {np.shape(e)}")
        blocks = {kind: dict(fields, **({"strain": strains[kind]} if kind in strains else {}))
                  for kind, fields in self.blocks.items()}
        return replace(self, blocks=blocks)


def _field(kind: str, name: str) -> property:
    def get(r):
        return r.blocks[kind][name]

    def put(r, value):
        r.blocks[kind][name] = value
    return property(get, put, doc=f"{name.replace('_', ' ')} of the {kind} (see Result)")


for _kind, _cls in KINDS.items():  # the attributes bar_strain, bar_force, shell_strain, ...
    for _name in _cls.results:
        setattr(Result, f"{_cls.element}_{_name}", _field(_kind, _name))
del _kind, _cls, _name


def overflow_message(fmax: float) -> str:
    return (f"the solve overflowed double precision (largest load {fmax:.3g}): the loads, sizes or moduli "
            "are far outside any physical range; check their units (N, mm, MPa)")


def recover(asm, sizes: list, dim: int, f: np.ndarray, u_free: np.ndarray, residual: float,
            residual_bound: float) -> Result:
    """Displacements, reactions and strains of one solved case: ``f`` (total,) the loads by DOF,
    ``u_free`` the solution on the free DOFs, ``sizes`` one array per element set."""
    n = len(asm.dof)
    has = asm.dof >= 0
    u_full = np.zeros(asm.total)
    u_full[~asm.fixed] = u_free
    node_u = np.zeros((n, 6))
    node_u[has] = u_full[asm.dof[has]]
    react_full = _assembly.internal_forces(asm, sizes, u_full) - f
    react_full[~asm.fixed] = 0.0
    reactions = np.zeros((n, 6))
    reactions[has] = react_full[asm.dof[has]]

    blocks = {name: cls.empty_results() for name, cls in KINDS.items()}
    for s, size, edof in zip(asm.sets, sizes, asm.edofs):
        rec = s.recover(size, u_full[edof])
        if not np.all(np.isfinite(rec["strain"])):  # the kind's stimulus
            raise FemurbookError(overflow_message(float(np.abs(f).max()) if f.size else 0.0))
        blocks[s.kind] = rec
    return Result(displacement=node_u[:, :dim].copy(), rotation=node_u[:, 3:].copy(), reactions=reactions,
                  residual=residual, residual_bound=residual_bound, blocks=blocks)
