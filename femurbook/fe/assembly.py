"""The DOF map and the fixed-pattern assembly of a structure's element sets.

Nodes touched by an element set whose nodes carry rotations (shells, beams) get six DOFs
(ux uy uz rx ry rz), the others ``dim`` (bar-only nodes: no rotation is ever left without
stiffness). The sparsity pattern of K is built once (:func:`build`); re-sizing only puts new
values into it (:func:`stiffness`): for kinds linear in their size terms by one sparse
product per term (top88's ``sK`` rescaled, generalised), else element by element.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import FemurbookError
from .elements import ElementSet
from .factor import diagonal_slots

DOF_NAMES = ("x", "y", "z", "rx", "ry", "rz")


@dataclass
class Assembly:
    """Everything the solve needs that does not change when the structure is re-sized.

    dof : (n, 6) global DOF number of each node's x y z rx ry rz, -1 where absent
    total : number of DOFs before supports; fixed : (total,) True where supported
    free_index : (total,) row of K (free DOFs only) of each DOF, -1 where fixed; nfree
    rotational : (n,) nodes that carry rotations
    sets : the element sets, in assembly order; edofs : their (ne, nd) DOF numbers
    keep, slot : which element-matrix entries land in K (free row and column) and in which slot;
        None once the scatter maps hold them (:func:`element_slots` rebuilds them)
    supported : per set, the elements with a supported DOF (the only ones a reaction needs)
    diagonal : (nfree,) position of each diagonal entry in K.data
    indices, indptr : K's CSR pattern
    scatter : per set, one sparse map (nnz, ne) per size term, K.data = Σ S_i @ c_i; None when
        some set is not linear in its sizes (then K is assembled element by element)
    rotation_stiff : (nfree,) rotations that an element always stiffens (beam nodes), or None
    """

    dof: np.ndarray
    total: int
    fixed: np.ndarray
    free_index: np.ndarray
    nfree: int
    rotational: np.ndarray
    sets: list
    edofs: list
    keep: np.ndarray
    slot: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    scatter: list | None
    rotation_stiff: np.ndarray | None
    supported: list | None = None
    diagonal: np.ndarray | None = None


def build(n: int, dim: int, sets: list[ElementSet], fixed_dofs: np.ndarray, explicit_rotation: np.ndarray,
          load: np.ndarray) -> Assembly:
    """The DOF map, supports and K's pattern for ``n`` nodes in ``dim`` dimensions.

    ``fixed_dofs`` (n, 6) bool, ``explicit_rotation`` (n, 3) rotations named in ``fix``,
    ``load`` (n, 6): checked against the DOFs the nodes have.
    """
    if not any(len(s) for s in sets):
        raise FemurbookError("the structure has no elements: add bars, shells or beams before solving")
    rotational = np.zeros(n, dtype=bool)  # nodes with rotations: shell and beam nodes
    for s in sets:
        if s.rotational:
            rotational[s.conn.ravel()] = True
    ndof = np.where(rotational, 6, dim)
    start = np.concatenate([[0], np.cumsum(ndof)[:-1]])
    dof = np.full((n, 6), -1, dtype=np.int64)
    for c in range(6):
        has = ndof > c
        dof[has, c] = start[has] + c
    total = int(ndof.sum())

    # supports: explicit rotation fixes at bar-only nodes are an error
    bad = np.argwhere(explicit_rotation & ~rotational[:, None])
    if bad.size:
        i, c = bad[0]
        raise FemurbookError(
            f"node {i} carries no rotations (only bars meet there), so its DOF '{DOF_NAMES[3 + c]}' cannot be fixed"
        )
    bad = np.argwhere((load[:, 3:] != 0) & ~rotational[:, None])
    if bad.size:
        i = bad[0][0]
        raise FemurbookError(
            f"a moment is applied at node {i}, where only bars meet: moments need shell nodes or beam nodes")
    fixed = np.zeros(total, dtype=bool)
    fixed[dof[fixed_dofs & (dof >= 0)]] = True
    nfree = int((~fixed).sum())
    free_index = np.full(total, -1, dtype=np.int64)
    free_index[~fixed] = np.arange(nfree)

    sets = [s for s in sets if len(s)]
    edofs = [s.edof(dof, dim) for s in sets]
    rotation_stiff = None
    stiff = [s for s in sets if s.stiffens_rotations]
    if stiff:
        rot = free_index[dof[np.unique(np.concatenate([s.conn.ravel() for s in stiff])), 3:].ravel()]
        rotation_stiff = np.zeros(nfree, dtype=bool)
        rotation_stiff[rot[rot >= 0]] = True

    # every element-matrix entry whose row and column are free, and its CSR slot
    keep = _keep(fixed, edofs)
    indices, indptr, slot = _pattern(n, dof, free_index, nfree, sets, edofs, keep)
    asm = Assembly(dof=dof, total=total, fixed=fixed, free_index=free_index, nfree=nfree, rotational=rotational,
                   sets=sets, edofs=edofs, keep=keep, slot=slot, indices=indices, indptr=indptr, scatter=None,
                   rotation_stiff=rotation_stiff,
                   supported=[np.flatnonzero(fixed[e].any(axis=1)) for e in edofs],
                   diagonal=diagonal_slots(indptr, indices))
    if all(s.linear for s in sets):
        asm.scatter = _scatter_maps(asm, len(indices))
        asm.keep = asm.slot = None  # in the maps now: K is assembled by them alone
        for s, which in zip(sets, asm.supported):
            s.keep_only(which)
    for a in (asm.indices, asm.indptr):
        a.flags.writeable = False  # K's pattern, shared by every K and the solver's analysis
    return asm


def element_slots(asm: Assembly) -> tuple[np.ndarray, np.ndarray]:
    """(keep, slot) of :class:`Assembly`: which element-matrix entries land in K and in which
    slot of K.data, in element order (built again when the assembly let them go)."""
    if asm.slot is not None:
        return asm.keep, asm.slot
    keep = _keep(asm.fixed, asm.edofs)
    return keep, _pattern(len(asm.dof), asm.dof, asm.free_index, asm.nfree, asm.sets, asm.edofs, keep)[2]


def _keep(fixed: np.ndarray, edofs: list) -> np.ndarray:
    free = ~fixed
    return np.concatenate([(free[e][:, :, None] & free[e][:, None, :]).ravel() for e in edofs])


def _pattern(n: int, dof: np.ndarray, free_index: np.ndarray, nfree: int, sets: list, edofs: list,
             keep: np.ndarray) -> tuple:
    """K's CSR pattern (indices, indptr) and the slot of every kept element entry, built from
    node pairs: two nodes that share an element couple a block of their DOFs (their first
    ``w`` components, w = the widest element joining them: 6 with rotations, else ``dim``).

    The blocks are laid out row by row, (node a, component i) then node b then component j,
    which is the sorted CSR order of the free DOFs (numbered node by node); sorting the
    ~10⁶ element node pairs replaces sorting the ~10⁷ element entries.
    """
    pair_keys, pair_width = [], []
    for s, e in zip(sets, edofs):
        c = s.conn.astype(np.int64)
        pair_keys.append((c[:, :, None] * n + c[:, None, :]).ravel())
        pair_width.append(np.full(pair_keys[-1].size, e.shape[1] // c.shape[1]))
    upair, inv = np.unique(np.concatenate(pair_keys), return_inverse=True)
    width = np.zeros(len(upair), dtype=np.int64)
    np.maximum.at(width, inv, np.concatenate(pair_width))
    total = int(np.sum(width * width))  # entries of the full layout
    # int32 wherever the counts allow: half the memory traffic of the ~10⁷-entry arrays below
    itype = np.int32 if max(nfree, total, len(free_index)) < 2**31 else np.int64
    a, b = upair // n, upair % n
    first = (np.cumsum(width) - width).astype(itype)  # segment number of (pair p, component 0)
    seg_pair = np.repeat(np.arange(len(upair), dtype=itype), width)
    seg_comp = np.arange(len(seg_pair), dtype=itype) - first[seg_pair]
    order = np.argsort(a[seg_pair] * 6 + seg_comp, kind="stable")  # by (a, i), pairs kept in b order
    run = width[seg_pair][order].astype(itype)  # segment lengths in CSR order
    starts = np.cumsum(run, dtype=itype) - run  # where each segment begins in the full layout
    seg_start = np.empty(len(seg_pair), dtype=itype)
    seg_start[order] = starts
    # the full layout (fixed DOFs included) in CSR order, then the free rows and columns kept
    ent_comp = np.arange(total, dtype=itype) - np.repeat(starts, run)
    # a node's DOFs are numbered consecutively: DOF (b, j) is dof[b, 0] + j
    fi = free_index.astype(itype)
    row = np.repeat(fi[dof[a[seg_pair], seg_comp]][order], run)
    col = fi[np.repeat(dof[:, 0].astype(itype)[b[seg_pair[order]]], run) + ent_comp]
    del ent_comp
    kept = (row >= 0) & (col >= 0)
    compress = np.cumsum(kept, dtype=itype) - 1  # full layout position -> CSR slot
    indices = col[kept]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(row[kept], minlength=nfree))]).astype(itype)
    del row, col, kept
    # every element entry (e, node α, comp i, node β, comp j) in the full layout
    inv = inv.astype(itype)
    slots, offset, kept_at = [], 0, 0
    for s, e in zip(sets, edofs):
        ne, nn = s.conn.shape
        w = e.shape[1] // nn
        p = inv[offset:offset + ne * nn * nn].reshape(ne, nn, 1, nn, 1)
        offset += ne * nn * nn
        comp = np.arange(w, dtype=itype)
        pos = seg_start[first[p] + comp[None, None, :, None, None]] + comp
        slots.append(compress[pos.ravel()[keep[kept_at:kept_at + pos.size]]])
        kept_at += pos.size
    return indices, indptr, np.concatenate(slots)


def _scatter_maps(asm: Assembly, nnz: int) -> list:
    """Sparse maps from per-element size terms to the values of K's fixed pattern.

    Bars: K.data = S_bar @ (E·A); DKT shells add S_m @ t + S_b @ t³; beams S_a @ (E·A) +
    S_f @ (E·I). Re-sizing is then one sparse product per term instead of building every
    element matrix again.
    """
    out, offset, kept = [], 0, 0
    for s, e in zip(asm.sets, asm.edofs):
        n_el, w = len(s), e.shape[1]
        keep = asm.keep[offset:offset + n_el * w * w]
        ptr = np.concatenate([[0], np.cumsum(keep.reshape(n_el, w * w).sum(axis=1))])
        rows = asm.slot[kept:kept + int(ptr[-1])]
        maps = []
        for mat in s.unit_terms():
            # column e holds element e's kept entries, in order: built by columns, used by rows
            S = sp.csc_matrix((mat.ravel()[keep], rows, ptr), shape=(nnz, n_el)).tocsr()
            if s.sparse_terms:
                S.eliminate_zeros()  # storage only: a beam's K_axial has 36 non-zeros of 144
            elif maps:  # the same pattern as the set's first map: share its index arrays
                S = sp.csr_matrix((S.data, maps[0].indices, maps[0].indptr), shape=S.shape)
            maps.append(S)
        out.append(maps)
        offset, kept = offset + keep.size, kept + rows.size
    return out


def stiffness(asm: Assembly, sizes: list) -> sp.csr_matrix:
    """K of the free DOFs (N/mm, N·mm/rad) at ``sizes`` (one array per set, in ``asm.sets`` order)."""
    if asm.scatter is None:  # element by element
        asm.keep, asm.slot = element_slots(asm)  # held from now on (the maps, if any, are not used)
        values = np.concatenate([s.matrices(size).ravel() for s, size in zip(asm.sets, sizes)])[asm.keep]
        data = np.bincount(asm.slot, weights=values, minlength=len(asm.indices))
    else:
        data = np.zeros(len(asm.indices))
        for s, size, maps in zip(asm.sets, sizes, asm.scatter):
            for S, c in zip(maps, s.coefficients(size)):
                data += S @ c
    nf = asm.nfree
    K = sp.csr_matrix((data, asm.indices, asm.indptr), shape=(nf, nf))
    K.has_sorted_indices = K.has_canonical_format = True  # so by construction: no O(nnz) checks later
    return K


def internal_forces(asm: Assembly, sizes: list, u_full: np.ndarray) -> np.ndarray:
    """K u at every supported DOF (N, N·mm; what the reactions need), from element-level
    products of only the elements touching a support; the free DOFs' entries are partial."""
    f = np.zeros(asm.total)
    for s, size, edof, which in zip(asm.sets, sizes, asm.edofs, asm.supported):
        if which.size:
            fe = s.nodal_forces(size, u_full[edof[which]], which)
            f += np.bincount(edof[which].ravel(), weights=fe.ravel(), minlength=asm.total)
    return f
