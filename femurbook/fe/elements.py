"""Element kinds behind one small interface, so the assembler needs no branch per kind.

An *element set* is every element of one kind in a structure (its bars, its shells or its
beams), with the geometry computed once when the assembly pattern is built. It tells the
assembler, vectorised over its elements:

* ``conn`` (ne, nodes per element) and ``edof(dof, dim)``, the global DOF numbers of each
  element's entries (ne, nd); ``rotational``: its nodes carry rotations (six DOFs);
* ``linear``: whether its stiffness is a sum of size terms c_i(size)·k_i with fixed unit
  matrices k_i (``unit_terms()``, ``coefficients(size)``), which lets re-sizing be a sparse
  product on K's fixed pattern; ``matrices(size)`` gives the (ne, nd, nd) element matrices
  in any case;
* ``nodal_forces(size, u_e, which)`` = K_e·u_e of the elements ``which`` (for reactions: only
  the elements touching a support) and ``recover(size, u_e)``, the strains and forces it adds
  to :class:`~femurbook.fe.result.Result`.

``size`` is the one array the adaptation changes: bar area (mm²), shell thickness (mm),
beam radius (mm); a solid's is its Young's modulus (MPa), which the adaptation leaves alone.

Each set class also describes its kind's *block*, what a :class:`~femurbook.fe.structure.Structure`
stores for it (:class:`Block`: connectivity and one array per value) and what a
:class:`~femurbook.fe.result.Result` gets back: ``kind`` (the block's name, "bars"),
``element`` (one of them, "bar"), ``values`` (the per-element arrays, the size first),
``results`` (the recovered fields and the shape of one element's entry; ``strain`` is the
kind's stimulus) and ``adapted`` (the mechanostat re-sizes it). :data:`KINDS` is the one
registry, in assembly order. A new kind implements these and is registered there; the
assembler, ``Structure``, ``Result`` and a run's fingerprint then need no change.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from . import bars as _bars
from . import beams as _beams
from . import shells as _shells
from . import solids as _solids


@dataclass
class Block:
    """The elements of one kind in a structure: ``conn`` (ne, nodes per element) and
    ``values``, one (ne,) array per name of its kind's ``values`` (sizes in mm or mm²,
    moduli in MPa)."""

    conn: np.ndarray
    values: dict

    def __len__(self) -> int:
        return len(self.conn)


class ElementSet:
    """The interface (see the module docstring); subclasses fill it for one kind."""

    kind = "?"
    element = "?"
    #: per-element arrays of the kind's block, the size (what ``set_size`` changes) first
    values: tuple = ()
    #: nodes per element (the first is the default of an empty block)
    nodes_per_element: tuple = (2,)
    #: recovered fields: name -> shape of one element's entry (a dict: one array per key)
    results: dict = {}
    #: the mechanostat re-sizes this kind (the trabecular bars or beams, the cortical shells)
    adapted = False
    rotational = False
    linear = True
    #: rotations at its nodes always get stiffness, however small the size (beams: 4EI/L, GJ/L > 0)
    stiffens_rotations = False
    #: drop the stored zeros of its scatter maps (storage only)
    sparse_terms = False
    conn: np.ndarray

    def __len__(self) -> int:
        return len(self.conn)

    def edof(self, dof: np.ndarray, dim: int) -> np.ndarray:
        """Global DOF numbers (ne, nd) of every element, all six DOFs of each node."""
        return dof[self.conn].reshape(len(self.conn), -1)

    def unit_terms(self) -> list[np.ndarray]:
        """Element matrices per unit of each size term (linear kinds only)."""
        raise NotImplementedError

    def keep_only(self, which) -> None:
        """Called once K's scatter maps hold the unit terms: a set may then let go of what it
        keeps for other elements than ``which`` (those touching a support, which the reactions
        need); anything it is asked for later it rebuilds, bit for bit."""

    def coefficients(self, size) -> list[np.ndarray]:
        """The (ne,) multipliers of :meth:`unit_terms` at these sizes."""
        raise NotImplementedError

    def matrices(self, size, which=None) -> np.ndarray:
        """Element stiffness matrices (ne, nd, nd) at these sizes, global axes; with ``which``
        (element numbers) only those elements' matrices."""
        out = None
        for c, k in zip(self.coefficients(size), self.unit_terms()):
            term = c[:, None, None] * k if which is None else c[which][:, None, None] * k[which]
            out = term if out is None else out + term
        return out

    def nodal_forces(self, size, u_e: np.ndarray, which=None) -> np.ndarray:
        """K_e·u_e (ne, nd) for the element DOF values u_e (ne, nd); with ``which`` (element
        numbers) of those elements only, u_e then their DOF values."""
        return np.einsum("eij,ej->ei", self.matrices(size, which), u_e)

    def recover(self, size, u_e: np.ndarray) -> dict:
        """This kind's recovered fields (its ``results``: strains, forces) at these sizes."""
        raise NotImplementedError

    @classmethod
    def from_block(cls, nodes: np.ndarray, block: Block, structure):
        """The set of ``block``'s elements on ``nodes`` (``structure`` for shared settings)."""
        raise NotImplementedError

    @classmethod
    def empty_block(cls) -> Block:
        """A block with no elements."""
        return Block(np.zeros((0, cls.nodes_per_element[0]), dtype=np.int64),
                     {name: np.zeros(0) for name in cls.values})

    @classmethod
    def empty_results(cls) -> dict:
        """The recovered fields of no elements, with their shapes."""
        return {name: ({k: np.zeros((0, *v)) for k, v in shape.items()} if isinstance(shape, dict)
                       else np.zeros((0, *shape))) for name, shape in cls.results.items()}


class BarSet(ElementSet):
    """Two-node bars (:mod:`femurbook.fe.bars`), axial stiffness E·A/L; size: area, mm²."""

    kind, element, values, adapted = "bars", "bar", ("area", "E"), True
    results = {"strain": (), "force": ()}

    def __init__(self, nodes, conn, E):
        self.conn, self.E = conn, E
        self.length, self.direction = _bars.bar_geometry(nodes, conn)

    @classmethod
    def from_block(cls, nodes, block, structure):
        return cls(nodes, block.conn, block.values["E"])

    def _unit(self, which=None):
        """Unit matrices (ne, 2d, 2d), built when needed and not kept (element by element, so
        those of ``which`` equal the full set's rows bit for bit)."""
        if which is None:
            return _bars.bar_unit_matrices(self.length, self.direction)
        return _bars.bar_unit_matrices(self.length[which], self.direction[which])

    def edof(self, dof, dim):
        return dof[self.conn][:, :, :dim].reshape(len(self.conn), 2 * dim)

    def unit_terms(self):
        return [self._unit()]

    def coefficients(self, area):
        return [self.E * area]

    def matrices(self, area, which=None):
        if which is None:
            return (self.E * area)[:, None, None] * self._unit()
        return (self.E * area)[which][:, None, None] * self._unit(which)

    def recover(self, area, u_e):
        d = u_e.shape[1] // 2
        strain = _bars.bar_strains(self.length, self.direction, u_e[:, :d], u_e[:, d:])
        return {"strain": strain, "force": self.E * area * strain}


class ShellSet(ElementSet):
    """Flat facet shells (:mod:`femurbook.fe.shells`): a membrane plus a plate bending
    formulation, both attributes of the set; size: thickness, mm.

    K = t·k_m + t³·k_b when the bending has no transverse shear (DKT); with shear (DKMT) the
    bending part is computed at the current thickness, rebuilt when the thickness changes.
    """

    kind, element, values, rotational, adapted = "shells", "shell", ("thickness", "E", "nu"), True, True
    nodes_per_element = (3,)
    results = {"strain": (), "membrane_strain": (3, 3), "surface_strain": {"top": (3,), "bottom": (3,)}}

    @classmethod
    def from_block(cls, nodes, block, structure):
        v = block.values
        return cls(nodes, block.conn, v["E"], v["nu"], v["thickness"], structure.membrane, structure.bending)

    def __init__(self, nodes, conn, E, nu, thickness, membrane: str, bending: str):
        self.conn, self.E, self.nu = conn, E, nu
        self.membrane, self.bending = membrane, _shells.bending_formulation(bending)
        self.linear = not self.bending.shear
        self.xyz = nodes[conn]
        self.km, self.kb = self._element_matrices(thickness)
        self.kb_thickness = np.array(thickness, copy=True)
        self._recovery = None
        self._kept = None  # after keep_only: the elements whose km, kb are still held

    def keep_only(self, which):
        if self.linear:
            self.km, self.kb = self._units(which)
            self._kept = np.asarray(which)

    def _units(self, which=None):
        """(km, kb) of every element, or of ``which``: held, or rebuilt when ``keep_only`` let them go."""
        if self._kept is None:
            return (self.km, self.kb) if which is None else (self.km[which], self.kb[which])
        if which is not None and np.array_equal(which, self._kept):
            return self.km, self.kb
        km, kb = self._element_matrices(None)  # the same computation as when the set was built
        return (km, kb) if which is None else (km[which], kb[which])

    def _element_matrices(self, thickness):
        if self.linear:
            return _shells.element_matrices(self.xyz, self.E, self.nu, self.membrane)
        return _shells.element_matrices(self.xyz, self.E, self.nu, self.membrane, bending=self.bending.name,
                                        thickness=thickness)

    def unit_terms(self):
        return list(self._units())

    def coefficients(self, t):
        return [t, t**3]

    def matrices(self, thickness, which=None):
        if self.linear:
            km, kb = self._units(which)
            t = (thickness if which is None else thickness[which])[:, None, None]
            return t * km + t**3 * kb
        t = thickness[:, None, None]
        if not np.array_equal(self.kb_thickness, thickness):  # shear-flexible bending: at this thickness
            _, self.kb = self._element_matrices(thickness)
            self.kb_thickness = np.array(thickness, copy=True)
        k = t * self.km + self.kb
        return k if which is None else k[which]

    def recover(self, thickness, u_e):
        if self._recovery is None:  # frames and strain operators of the fixed geometry, once
            self._recovery = _shells.recovery_geometry(self.xyz, self.membrane, self.bending.name)
        rec = _shells.surface_strains(self.xyz, thickness, u_e, self.membrane, bending=self.bending.name, nu=self.nu,
                                      geometry=self._recovery)
        return {"strain": rec["max_abs_principal"], "membrane_strain": rec["membrane"],
                "surface_strain": {"top": rec["top"], "bottom": rec["bottom"]}}


class BeamSet(ElementSet):
    """Two-node Euler–Bernoulli beams of circular section (:mod:`femurbook.fe.beams`):
    K = E·A·K_axial + E·I·K_flex; size: radius, mm.

    The unit matrices (2 × 144 values a beam) are built when needed and not kept.
    """

    kind, element, values, rotational, adapted = "beams", "beam", ("radius", "E", "nu"), True, True
    stiffens_rotations = sparse_terms = True
    results = {"strain": (), "axial_strain": (), "bending_strain": (2,), "force": ()}

    def __init__(self, nodes, conn, E, nu):
        self.conn, self.E, self.nu = conn, E, nu
        self.length, self.frames = _beams.beam_geometry(nodes, conn)

    @classmethod
    def from_block(cls, nodes, block, structure):
        return cls(nodes, block.conn, block.values["E"], block.values["nu"])

    def unit_terms(self):
        return list(_beams.unit_matrices(self.length, self.frames, self.nu))

    def coefficients(self, radius):
        sec = _beams.circle_section(radius)
        return [self.E * sec["A"], self.E * sec["I"]]

    def nodal_forces(self, radius, u_e, which=None):
        if which is None:
            return _beams.end_forces(self.length, self.frames, self.E, self.nu, radius, u_e)
        E, nu = (np.broadcast_to(v, self.length.shape)[which] for v in (self.E, self.nu))
        return _beams.end_forces(self.length[which], self.frames[which], E, nu, radius[which], u_e)

    def recover(self, radius, u_e):
        rec = _beams.surface_strains(self.length, self.frames, radius, u_e)
        return dict(strain=rec["surface"], axial_strain=rec["axial"], bending_strain=rec["bending"],
                    force=self.E * _beams.circle_section(radius)["A"] * rec["axial"])


class SolidSet(ElementSet):
    """Linear elastic tetrahedra, 4 or 10 nodes (:mod:`femurbook.fe.solids`), three DOFs a
    node: K = E·K_unit(ν); size: Young's modulus, MPa.

    The unit matrices are built when needed and not kept (element by element, so those of
    ``which`` equal the full set's rows bit for bit).
    """

    kind, element, values, nodes_per_element = "solids", "solid", ("E", "nu"), (4, 10)
    results = {"strain": (6,), "stress": (6,), "von_mises": ()}

    def __init__(self, nodes, conn, nu):
        self.conn, self.nu = conn, nu
        self.xyz = nodes[conn]

    @classmethod
    def from_block(cls, nodes, block, structure):
        return cls(nodes, block.conn, block.values["nu"])

    def _unit(self, which=None):
        if which is None:
            return _solids.unit_matrices(self.xyz, self.nu)
        return _solids.unit_matrices(self.xyz[which], np.broadcast_to(self.nu, (len(self.conn),))[which])

    def edof(self, dof, dim):
        return dof[self.conn][:, :, :3].reshape(len(self.conn), 3 * self.conn.shape[1])

    def unit_terms(self):
        return [self._unit()]

    def coefficients(self, E):
        return [E]

    def matrices(self, E, which=None):
        if which is None:
            return E[:, None, None] * self._unit()
        return E[which][:, None, None] * self._unit(which)

    def recover(self, E, u_e):
        rec = _solids.recover(self.xyz, E, self.nu, u_e)
        return {"strain": rec["solid_strain"], "stress": rec["solid_stress"], "von_mises": rec["solid_von_mises"]}


#: the element kinds, in assembly order: block name -> its set class (read-only)
KINDS = MappingProxyType({cls.kind: cls for cls in (BarSet, ShellSet, BeamSet, SolidSet)})
