"""``Structure``: bars, flat shells, beams and solid tetrahedra on a set of nodes, assembled and solved.

Units throughout: mm, N, MPa; strains are dimensionless (not microstrain).

This module is the public face: input (checked by :mod:`~femurbook.fe.checks`), supports,
loads, re-sizing and the solve with its mechanism check. Behind it, each element kind is an
element set (:mod:`~femurbook.fe.elements`), the DOF map and fixed-pattern assembly are in
:mod:`~femurbook.fe.assembly`, the recovery of strains and reactions in
:mod:`~femurbook.fe.result`, and the factorisation in the structure's own
:class:`~femurbook.fe.solve.Solver`, which keeps its symbolic analysis between solves.

Each element kind is a block of the structure (``blocks``, through the one registry
:data:`~femurbook.fe.elements.KINDS`): its connectivity and per-element arrays, also the
attributes ``bars``, ``bar_area``, ``bar_E``, ``shells``, ``shell_thickness`` and so on.

Nodes touched by a shell or a beam carry six DOFs (ux uy uz rx ry rz, shared where they
meet); nodes of bars or solids only carry three (two in a plane structure). The sparsity
pattern is built once; ``set_size`` (and ``set_bar_area``, ``set_shell_thickness``,
``set_beam_radius``) only recompute the values (a bar's stiffness is linear in A, a shell's
t·K_m + t³·K_b, a beam's E·A·K_a + E·I·K_f, a solid's E·K_unit).
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from ..errors import FemurbookError, MechanismError
from . import assembly as _assembly
from . import checks
from .assembly import DOF_NAMES  # noqa: F401 (public here)
from .checks import MAX_COORDINATE  # noqa: F401 (public here)
from .elements import KINDS, Block
from .factor import REFINE_TOL, SingularMatrixError, diagonal, residual_floor
from .geometry import bar_vectors, triangle_areas
from .material import E_BONE, NU_BONE
from .plates import BENDINGS
from .result import Result, overflow_message, recover
from .solids import check_tets
from .solve import Solver

#: A pivot smaller than this fraction of its diagonal entry marks a mechanism.
MECHANISM_PIVOT_RATIO = 1e-11
#: a diagonal entry at most this fraction of the largest one of the same kind (translation or
#: rotation) at its own node is round-off: the DOF has no stiffness at all
ZERO_DIAGONAL = 1e-14
#: largest |force| (N) or |moment| (N·mm) accepted at a node: far beyond any physical load
MAX_LOAD = 1e15
#: a displacement beyond this many times the structure's size is no answer of a linear
#: (small-displacement) solve: the sizes, moduli or loads are outside any physical range
MAX_DISPLACEMENT_RATIO = 1e6
#: units of the block values a too-large displacement names (Poisson's ratios are left out)
UNITS = {"area": "mm²", "thickness": "mm", "radius": "mm", "E": "MPa"}


def node_scale(asm: _assembly.Assembly, diag: np.ndarray) -> np.ndarray:
    """(nfree,) for each free DOF the largest |diagonal| among the free DOFs of its own node and
    kind (translations N/mm, rotations N·mm/rad). What a DOF's stiffness is measured against: a
    node held only by thin elements has small but real stiffness, whatever the rest holds."""
    node, comp = np.nonzero(asm.dof >= 0)
    free = asm.free_index[asm.dof[node, comp]]
    keep = free >= 0
    group = 2 * node[keep] + (comp[keep] >= 3)
    free = free[keep]
    largest = np.zeros(2 * len(asm.dof))
    np.maximum.at(largest, group, np.abs(diag[free]))
    out = np.zeros(asm.nfree)
    out[free] = largest[group]
    return out


class Structure:
    """A bar, shell and beam structure on fixed nodes.

    ``solver``: a backend name (see :mod:`femurbook.fe.solve`), a :class:`~femurbook.fe.solve.Solver`
    to use (and share), or None for a solver of its own with the default backend.

    >>> import numpy as np
    >>> s = Structure(np.array([[0.0, 0, 0], [100.0, 0, 0]]))
    >>> s.add_bars([[0, 1]], area=10.0, E=200000.0)
    >>> s.fix([0], "all"); s.fix([1], "y z")
    >>> s.add_load([1], [1000.0, 0, 0])
    >>> round(float(s.solve().displacement[1, 0]), 6)   # P·L/(E·A)
    0.05
    """

    def __init__(self, nodes, solver=None):
        X = checks.coordinates(nodes)
        self.nodes = X
        self.dim = X.shape[1]
        n = len(X)
        #: kind -> :class:`~femurbook.fe.elements.Block`, every kind of the registry (empty ones too)
        self.blocks = {name: cls.empty_block() for name, cls in KINDS.items()}
        self.membrane = None
        self.bending = None
        self._fixed = np.zeros((n, 6), dtype=bool)
        self._fixed_explicit_rotation = np.zeros((n, 3), dtype=bool)
        self._load = np.zeros((n, 6))
        self._assembly = None  # the DOF map and K's pattern, built lazily, dropped on topology change
        self.solver = solver

    @property
    def solver(self) -> Solver:
        """The :class:`~femurbook.fe.solve.Solver` this structure factors with (its symbolic
        analysis is kept between solves); assign a backend name or a Solver to change it."""
        return self._solver

    @solver.setter
    def solver(self, value) -> None:
        self._solver = value if isinstance(value, Solver) else Solver(value)

    # ------------------------------------------------------------------ input
    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def supports(self) -> np.ndarray:
        """(n, 6) bool copy: True where a DOF (x y z rx ry rz) is fixed."""
        return self._fixed.copy()

    def formulation(self) -> dict:
        """The dimension, the number of elements of each kind present and the shells'
        formulation: what, besides the blocks' arrays, shapes K."""
        out = {"dim": self.dim, "membrane": self.membrane, "bending": self.bending}
        out.update({name: len(b) for name, b in self.blocks.items() if len(b)})
        if len(self.solids):
            out["solid_nodes"] = self.solids.shape[1]
        return out

    def _append(self, kind: str, conn: np.ndarray, **values) -> None:
        """Add checked elements and their per-element arrays to ``kind``'s block."""
        block = self.blocks[kind]
        self.blocks[kind] = Block(np.vstack([block.conn.reshape(-1, conn.shape[1]), conn]),
                                  {k: np.concatenate([block.values[k], values[k]]) for k in KINDS[kind].values})
        self._assembly = None

    def add_bars(self, conn, area, E: float = E_BONE) -> None:
        """Add two-node bars; ``area`` in mm² (scalar or (m,)), ``E`` in MPa (scalar or (m,))."""
        c = checks.connectivity(conn, 2, "bar", self.n_nodes)
        m = len(c)
        A = checks.positive_finite("bar area", area, m)
        Ev = checks.positive_finite("Young's modulus E of the bars", E, m)
        checks.two_node_lengths(self.nodes, c, "bar")
        checks.no_duplicates(np.vstack([self.bars, c]), "bar",
                             " (merge duplicates, e.g. with femurbook.method.network.unique_bars)")
        self._append("bars", c, area=A, E=Ev)

    def add_shells(
        self, conn, thickness, E: float = E_BONE, nu: float = NU_BONE, membrane: str = "opt", bending: str = "dkt"
    ) -> None:
        """Add flat three-node shells; ``thickness`` in mm, ``E`` in MPa, ``nu`` in (−1, 0.5).

        ``membrane`` is "opt" (Felippa's optimal triangle with drilling freedom, the
        default) or "cst" (constant strain triangle, for teaching). ``bending`` is
        "dkt" (discrete Kirchhoff triangle, thin plates, the default) or "dkmt"
        (discrete Kirchhoff–Mindlin triangle, with transverse shear).
        """
        if self.dim != 3:
            raise FemurbookError("shells need 3D nodes: this is a plane (n, 2) structure")
        if not isinstance(membrane, str) or membrane not in ("opt", "cst"):
            raise FemurbookError(f"membrane must be 'opt' or 'cst', got {checks._short(membrane)}")
        if not isinstance(bending, str) or bending not in BENDINGS:
            raise FemurbookError(f"bending must be 'dkt' or 'dkmt', got {checks._short(bending)}")
        if self.membrane is not None and (membrane, bending) != (self.membrane, self.bending):
            raise FemurbookError(
                f"all shells of a structure share one formulation; this one uses membrane {self.membrane!r}"
                f" and bending {self.bending!r}"
            )
        c = checks.connectivity(conn, 3, "shell", self.n_nodes)
        k = len(c)
        t = checks.positive_finite("shell thickness", thickness, k)
        Ev = checks.positive_finite("Young's modulus E of the shells", E, k)
        nuv = checks.shell_poisson(nu, k)
        checks.triangles(self.nodes, c)
        checks.no_duplicates(np.vstack([self.shells, c]), "shell", " (a triangle given twice would count its cortex twice)")
        self._append("shells", c, thickness=t, E=Ev, nu=nuv)
        self.membrane = membrane
        self.bending = bending

    def add_beams(self, conn, radius=None, E: float = E_BONE, nu: float = NU_BONE, *, area=None) -> None:
        """Add two-node Euler–Bernoulli beams of circular section (:mod:`femurbook.fe.beams`).

        Give ``radius`` in mm or ``area`` in mm² (r = √(A/π)), scalar or (m,); ``E`` in
        MPa and ``nu`` in (−1, 0.5) (G = E/(2(1+ν)) for torsion), scalar or (m,). Beam
        nodes get rotations, shared with any shell meeting them.
        """
        if self.dim != 3:
            raise FemurbookError("beams need 3D nodes: this is a plane (n, 2) structure")
        if (radius is None) == (area is None):
            raise FemurbookError("give the beams either a radius (mm) or an area (mm²), not both or neither")
        c = checks.connectivity(conn, 2, "beam", self.n_nodes)
        m = len(c)
        r = (checks.positive_finite("beam radius", radius, m) if area is None
             else np.sqrt(checks.positive_finite("beam area", area, m) / np.pi))
        Ev = checks.positive_finite("Young's modulus E of the beams", E, m)
        nuv = np.asarray(nu, dtype=float)
        nuv = np.full(m, float(nuv)) if nuv.ndim == 0 else nuv
        if nuv.shape != (m,) or not np.all(np.isfinite(nuv) & (nuv > -1.0) & (nuv < 0.5)):
            raise FemurbookError(f"Poisson's ratio nu of the beams must be a scalar or {m} values in (-1, 0.5)")
        checks.two_node_lengths(self.nodes, c, "beam")
        checks.no_duplicates(np.vstack([self.beams, c]), "beam")
        self._append("beams", c, radius=r, E=Ev, nu=nuv)

    def add_solids(self, conn, E, nu: float = 0.3) -> None:
        """Add linear elastic tetrahedra (:mod:`femurbook.fe.solids`): ``conn`` (m, 4) or (m, 10)
        in CalculiX's node order, all of one kind in a structure; ``E`` in MPa and ``nu`` in
        (−1, 0.5), scalar or (m,). Solid nodes carry three DOFs; a node shared with bars,
        shells or beams joins them (a bonded interface)."""
        if self.dim != 3:
            raise FemurbookError("solids need 3D nodes: this is a plane (n, 2) structure")
        arr = np.asarray(conn)
        width = arr.shape[1] if arr.ndim == 2 and arr.shape[1] in (4, 10) else 4
        if len(self.solids) and width != self.solids.shape[1]:
            raise FemurbookError(f"all solids of a structure have one node count; this one has "
                                 f"{self.solids.shape[1]}-node tetrahedra, not {width}-node ones")
        c = checks.connectivity(conn, width, "solid", self.n_nodes)
        m = len(c)
        Ev = checks.positive_finite("Young's modulus E of the solids", E, m)
        nuv = np.asarray(nu, dtype=float)
        nuv = np.full(m, float(nuv)) if nuv.ndim == 0 else nuv
        if nuv.shape != (m,) or not np.all(np.isfinite(nuv) & (nuv > -1.0) & (nuv < 0.5)):
            raise FemurbookError(f"Poisson's ratio nu of the solids must be a scalar or {m} values in (-1, 0.5)")
        check_tets(self.nodes, c)
        checks.no_duplicates(np.vstack([self.solids.reshape(-1, width), c]), "solid")
        self._append("solids", c, E=Ev, nu=nuv)

    def set_size(self, kind: str, size) -> None:
        """Re-size every element of ``kind`` (its block's first value: bar area mm², shell
        thickness mm, beam radius mm, solid E MPa; scalar or one per element); connectivity and
        K's pattern are kept."""
        cls = KINDS.get(kind) if isinstance(kind, str) else None
        if cls is None:
            raise FemurbookError(f"no element kind {checks._short(kind)}; the kinds are {', '.join(KINDS)}")
        block = self.blocks[kind]
        block.values[cls.values[0]] = checks.positive_finite(f"{cls.element} {cls.values[0]}", size, len(block))

    def set_beam_radius(self, radius) -> None:
        """Re-size every beam (radius in mm, scalar or (m,)): A and I follow; connectivity and pattern kept."""
        self.set_size("beams", radius)

    def fix(self, node_ids, dofs="all") -> None:
        """Fix DOFs (zero displacement/rotation) at nodes: "all" or e.g. "x y z", "z rx ry"."""
        ids = checks.node_ids(node_ids, self.n_nodes, "fix()")
        cols = checks.dof_names(dofs, self.dim)
        explicit = not (isinstance(dofs, str) and dofs.strip() == "all")
        for c in cols:
            self._fixed[ids, c] = True
            if c >= 3 and explicit:
                self._fixed_explicit_rotation[ids, c - 3] = True
        self._assembly = None

    def add_load(self, node_ids, force) -> None:
        """Add nodal forces, N: one (d,) vector for every node, or one row per node."""
        ids, F = checks.vector_load(node_ids, force, "force", self.dim, self.n_nodes, MAX_LOAD)
        np.add.at(self._load[:, : self.dim], ids, F)

    def add_moment(self, node_ids, moment) -> None:
        """Add nodal moments, N·mm (shell or beam nodes only: bar-only nodes have no rotations)."""
        if self.dim != 3:
            raise FemurbookError("moments need a 3D structure with shells or beams")
        ids, M = checks.vector_load(node_ids, moment, "moment", 3, self.n_nodes, MAX_LOAD)
        np.add.at(self._load[:, 3:], ids, M)

    def clear_loads(self) -> None:
        """Remove every applied force and moment."""
        self._load[:] = 0.0

    @property
    def loads(self) -> np.ndarray:
        """Applied nodal loads, (n, 6): forces (N) then moments (N·mm)."""
        return self._load.copy()

    def set_bar_area(self, area) -> None:
        """Re-size every bar (mm², scalar or (m,)); connectivity and pattern are kept."""
        self.set_size("bars", area)

    def set_shell_thickness(self, thickness) -> None:
        """Re-size every shell (mm, scalar or (k,)); connectivity and pattern are kept."""
        self.set_size("shells", thickness)

    # --------------------------------------------------------------- assembly
    def _element_sets(self) -> list:
        """This structure's element sets, in the registry's order (bars, shells, beams, solids)."""
        return [cls.from_block(self.nodes, self.blocks[name], self) for name, cls in KINDS.items()
                if len(self.blocks[name])]

    def _assembly_data(self) -> _assembly.Assembly:
        if self._assembly is None:
            self._assembly = _assembly.build(self.n_nodes, self.dim, self._element_sets(), self._fixed,
                                             self._fixed_explicit_rotation, self._load)
        return self._assembly

    def _sizes(self, asm: _assembly.Assembly) -> list:
        return [self.blocks[s.kind].values[s.values[0]] for s in asm.sets]

    def stiffness(self) -> sp.csr_matrix:
        """Stiffness matrix of the free DOFs (supports removed), N/mm and N·mm/rad, CSR."""
        asm = self._assembly_data()
        return _assembly.stiffness(asm, self._sizes(asm))

    # ------------------------------------------------------------------ solve
    def _mechanism_message(self, asm: _assembly.Assembly, free_dof: int, why: str) -> str:
        full = np.flatnonzero(asm.free_index == free_dof)[0]
        node, comp = np.argwhere(asm.dof == full)[0]
        return (
            f"the structure is a mechanism or not fully supported: node {node} can move in DOF "
            f"'{DOF_NAMES[comp]}' without straining any element ({why}); add supports with fix() or "
            "elements that restrain it"
        )

    def solve(self) -> Result:
        """Assemble, apply supports and loads, solve K u = f and recover strains and reactions."""
        return self._solve_loads(self._load[None])[0]

    def solve_cases(self, loads) -> list[Result]:
        """Solve several load cases with one assembly and one factorisation.

        ``loads`` (c, n, 6) forces (N) and moments (N·mm) per node, or (c, n, d) forces only;
        the loads set with ``add_load`` are not used. Returns one :class:`Result` per case;
        their ``timings`` are those of the whole call (one assembly, one factorisation,
        one multi-right-hand-side substitution and c recoveries). One case is solved exactly
        as ``solve``; with several, the multi-RHS substitution can differ from single solves
        in the last bits.
        """
        n = self.n_nodes
        try:
            L = np.asarray(loads, dtype=float)
        except (TypeError, ValueError):
            raise FemurbookError(f"loads must be an array (cases, {n}, 6) or (cases, {n}, {self.dim}) of numbers "
                                 "(N, N·mm)") from None
        if L.ndim != 3 or L.shape[1] != n or L.shape[2] not in (self.dim, 6) or L.shape[0] == 0:
            raise FemurbookError(f"loads must be an array (cases, {n}, 6) or (cases, {n}, {self.dim}), "
                                 f"got shape {L.shape}")
        if not np.all(np.isfinite(L)):
            case = int(np.flatnonzero(~np.all(np.isfinite(L.reshape(len(L), -1)), axis=1))[0])
            raise FemurbookError(f"the loads of case {case} contain NaN or infinite values")
        full = np.zeros((len(L), n, 6))
        full[:, :, : L.shape[2]] = L
        asm = self._assembly_data()
        bad = np.argwhere((full[:, :, 3:] != 0).any(axis=2) & ~asm.rotational[None])
        if bad.size:
            c, i = bad[0]
            raise FemurbookError(f"case {c} applies a moment at node {i}, where only bars meet: moments need shell nodes"
                                 " or beam nodes")
        return self._solve_loads(full)

    def _solve_loads(self, loads: np.ndarray) -> list[Result]:
        """The solve behind ``solve`` and ``solve_cases``: loads (c, n, 6)."""
        t_start = time.perf_counter()
        new_pattern = self._assembly is None
        asm = self._assembly_data()
        t_pattern = time.perf_counter() - t_start if new_pattern else 0.0
        sizes = self._sizes(asm)
        K = _assembly.stiffness(asm, sizes)
        nf = asm.nfree
        if nf == 0:
            raise FemurbookError("every DOF is fixed: there is nothing to solve")
        diag = diagonal(K, asm.diagonal)
        zero = np.flatnonzero(np.abs(diag) <= ZERO_DIAGONAL * node_scale(asm, diag))
        if zero.size and asm.rotation_stiff is not None:
            # a beam gives every rotation at its nodes stiffness (4EI/L, GJ/L > 0) however thin it is:
            # a near-zero beam's r⁴ makes it small against the thickest shell, never zero
            zero = zero[~asm.rotation_stiff[zero]]
        if zero.size:
            raise MechanismError(self._mechanism_message(asm, zero[0], "it has no stiffness at all"))
        has = asm.dof >= 0
        F = np.zeros((len(loads), asm.total))  # loads by global DOF number, one row per case
        F[:, asm.dof[has]] = loads[:, has]
        t_assembled = time.perf_counter()
        try:
            factor = self.solver.factorize(K)
        except SingularMatrixError:  # exactly singular: locate the mechanism on a slightly shifted matrix
            shifted = K + sp.diags(1e-13 * diag)
            ratio = self.solver.factorize(shifted).pivot_ratio
            raise MechanismError(self._mechanism_message(asm, int(np.argmin(np.abs(ratio))), "a zero pivot")) from None
        ratio = factor.pivot_ratio
        weak = int(np.argmin(ratio))
        if not ratio[weak] > MECHANISM_PIVOT_RATIO:
            raise MechanismError(
                self._mechanism_message(asm, weak, f"pivot {ratio[weak]:.1e} of its diagonal stiffness")
            )
        t_factored = time.perf_counter()
        results, t_sub, t_rec = [], 0.0, 0.0
        if len(F) > 1:  # several cases: one multi-right-hand-side substitution for all of them
            t = time.perf_counter()
            U, r_norms = factor.solve_many(np.ascontiguousarray(F[:, ~asm.fixed].T))
            t_sub += time.perf_counter() - t
        for c, f in enumerate(F):
            t = time.perf_counter()
            f_free = f[~asm.fixed]
            if len(F) > 1:
                u_free, r_norm = U[:, c], r_norms[c]
            else:
                u_free, r_norm = factor.solve_with_residual(f_free)  # r_norm = ‖f − K u‖, as refinement left it
            t_solved = time.perf_counter()
            t_sub += t_solved - t
            if not np.all(np.isfinite(u_free)):
                # every pivot passed the mechanism check: the answer is beyond double precision
                raise FemurbookError(overflow_message(float(np.abs(f_free).max())))
            f_norm = max(np.linalg.norm(f_free), 1e-300)
            residual = float(r_norm / f_norm)
            if not np.isfinite(residual):
                raise FemurbookError(overflow_message(float(np.abs(f_free).max()) if f_free.size else 0.0))
            residual_bound = max(REFINE_TOL, residual_floor(K, u_free, f_free) / f_norm)
            results.append(recover(asm, sizes, self.dim, f, u_free, residual, residual_bound))
            self._check_displacement(results[-1].displacement)
            t_rec += time.perf_counter() - t_solved
        timings = dict(assembly=t_assembled - t_start, factor=t_factored - t_assembled, substitution=t_sub,
                       recovery=t_rec, pattern=t_pattern, analysis=factor.analysis_time,
                       numeric_factor=factor.factor_time)
        for r in results:
            r.timings = dict(timings)
        return results

    def _check_displacement(self, u: np.ndarray) -> None:
        """Refuse an answer whose displacements exceed :data:`MAX_DISPLACEMENT_RATIO` times the
        structure's size, naming the smallest sizes and moduli (the usual cause)."""
        size = float(np.ptp(self.nodes, axis=0).max()) if self.n_nodes > 1 else 0.0
        size = size if size > 0 else 1.0
        umax = float(np.abs(u).max()) if u.size else 0.0
        if not umax > MAX_DISPLACEMENT_RATIO * size:
            return
        node = int(np.argmax(np.abs(u).max(axis=1)))
        parts = [f"{cls.element} {name} {self.blocks[kind].values[name].min():.3g} {UNITS[name]}"
                 for kind, cls in KINDS.items() if len(self.blocks[kind]) for name in cls.values if name in UNITS]
        raise FemurbookError(
            f"the solve gives a displacement of {umax:.3g} mm at node {node}, {umax / size:.2g} times the structure's "
            f"size of {size:.3g} mm: no small-displacement answer. The sizes or moduli are far too small, or the "
            f"loads far too large, for mm, N and MPa (smallest: {', '.join(parts)})")

    def release(self) -> None:
        """Free what the last solve keeps for the next one: the solver's factor and symbolic
        analysis and K's pattern (GBs on a fine femur); the next solve builds them again."""
        self.solver.clear()
        self._assembly = None

    # ---------------------------------------------------------------- helpers
    @property
    def bar_length(self) -> np.ndarray:
        """Length of every bar, mm."""
        return bar_vectors(self.nodes, self.bars)[1]

    @property
    def beam_length(self) -> np.ndarray:
        """Length of every beam, mm."""
        return bar_vectors(self.nodes, self.beams)[1]

    @property
    def shell_area(self) -> np.ndarray:
        """Mid-surface area of every shell, mm²."""
        if len(self.shells) == 0:
            return np.zeros(0)
        return triangle_areas(self.nodes, self.shells)

    @property
    def n_dof(self) -> int:
        """Number of DOFs before supports are applied."""
        return self._assembly_data().total

    def free_dof_index(self) -> np.ndarray:
        """(n, 6) int array: the row of ``stiffness()`` holding each node's DOF
        ``x y z rx ry rz``, or -1 where that DOF is fixed or absent (rotations at
        bar-only nodes, z in a plane structure). Free DOFs are numbered node by node."""
        asm = self._assembly_data()
        out = np.full((self.n_nodes, 6), -1, dtype=np.int64)
        has = asm.dof >= 0
        out[has] = asm.free_index[asm.dof[has]]
        return out


def _block_property(kind: str, value: str | None) -> property:
    """The attribute of ``kind``'s connectivity (``value`` None) or of one of its values."""
    if value is None:
        def get(self):
            return self.blocks[kind].conn

        def put(self, conn):
            self.blocks[kind].conn = conn
            self._assembly = None
        return property(get, put, doc=f"(ne, nodes) node numbers of the {kind}")

    def get_value(self):
        return self.blocks[kind].values[value]

    def put_value(self, array):
        self.blocks[kind].values[value] = array
    return property(get_value, put_value, doc=f"(ne,) {value} of the {kind}")


for _kind, _cls in KINDS.items():  # bars, bar_area, bar_E, shells, shell_thickness, ...
    setattr(Structure, _kind, _block_property(_kind, None))
    for _value in _cls.values:
        setattr(Structure, f"{_cls.element}_{_value}", _block_property(_kind, _value))
del _kind, _cls, _value
