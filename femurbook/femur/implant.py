"""The femur after a total hip replacement as a model: the cut femur, the stem, one mesh.

The geometry (:class:`~femurbook.femur.stem.Stem`, :class:`~femurbook.femur.stem.Osteotomy`,
re-exported here) is done by libraries made for it: manifold3d builds the stem and does the
booleans (cut femur ∩ stem and cut femur − stem in one split, stem − cut femur), so the curves
where the surfaces meet carry the same vertices, and gmsh re-meshes the three surfaces (bone
outside, interface, stem outside) and fills the two volumes. The interface is one gmsh surface
shared by both volumes: bone and stem tetrahedra meet on common nodes (bonded).

:func:`build_operated_model` turns this into an :class:`OperatedModel`: the bone's bars (every
bone node joined to its 16 nearest bone neighbours, none through the stem) and shells (its
outer surface and the cut face), the stem's 4-node tetrahedra, the distal supports, the joint
contact force on the stem's head and the muscle forces where they act on the intact femur.
Units: mm, N, MPa. It needs the ``implant`` extra (``pip install femurbook[implant]``).

Discrete choices: the contact nodes are the stem-head surface nodes nearest to the contact
point, distances rounded to 1e-6 mm, the lower node first on a tie (stable sort); a bar is
through the stem by the strict tolerances of :func:`bars_through`. gmsh runs single-threaded
with a fixed seed (the same mesh on every run of one machine and gmsh release).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import GeometryError
from ..fe.material import E_BONE, NU_BONE
from . import landmarks as _lm
from .loads import JCF_NODES, TABLE1, fixed_nodes
from .meshing import gmsh_session
from .stem import TITANIUM_E, TITANIUM_NU, Osteotomy, Stem, _manifold3d, _positive  # noqa: F401 (public here)

#: vertices of the boolean surfaces are matched on this grid (mm): the curves where the
#: surfaces meet come out of one boolean with identical vertices, the grid only lists them once
GRID = 2.0 ** -30


@dataclass
class OperatedModel:
    """The operated femur as plain arrays (mm, N, MPa), femur frame.

    nodes (n, 3): bone and stem nodes; bars (m, 2) and bar_radius (m,), shells (k, 3) and
    shell_thickness (k,): the bone; bone_tets (b, 4) its volume mesh; stem_tets (s, 4) the
    stem's solids (E ``stem.E``, ν ``stem.nu``); interface (i,) the nodes bone and stem share;
    fixed, load_nodes, load_forces as in :class:`~femurbook.femur.model.FemurModel`;
    load_groups {name: node ids}; landmarks; stem, osteotomy: the specification; info.
    """

    nodes: np.ndarray
    bars: np.ndarray
    shells: np.ndarray
    bar_radius: np.ndarray
    shell_thickness: np.ndarray
    bone_tets: np.ndarray
    stem_tets: np.ndarray
    interface: np.ndarray
    fixed: np.ndarray
    load_nodes: np.ndarray
    load_forces: np.ndarray
    landmarks: dict
    stem: Stem
    osteotomy: Osteotomy
    load_groups: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    E: float = E_BONE
    nu: float = NU_BONE

    @property
    def bar_area(self) -> np.ndarray:
        return np.pi * self.bar_radius**2

    def total_load(self) -> np.ndarray:
        return self.load_forces.sum(axis=0)

    def structure(self, membrane: str = "opt"):
        """The ready ``Structure``: bone bars and shells, stem tetrahedra, supports, loads."""
        from ..fe.structure import Structure

        s = Structure(self.nodes)
        s.add_bars(self.bars, self.bar_area, E=self.E)
        s.add_shells(self.shells, self.shell_thickness, E=self.E, nu=self.nu, membrane=membrane)
        s.add_solids(self.stem_tets, E=self.stem.E, nu=self.stem.nu)
        s.fix(self.fixed, "all")
        s.add_load(self.load_nodes, self.load_forces)
        return s


# --------------------------------------------------------------------------- geometry
def _runs(solid, stem_id):
    """(vertices, triangles, from_stem) of a manifold: which triangles come from the stem's surface."""
    mesh = solid.to_mesh64()
    V = np.asarray(mesh.vert_properties, float)[:, :3]
    T = np.asarray(mesh.tri_verts, np.int64).reshape(-1, 3)
    from_stem = np.zeros(len(T), dtype=bool)
    bounds = np.asarray(mesh.run_index, np.int64) // 3
    for k, oid in enumerate(np.asarray(mesh.run_original_id)):
        from_stem[bounds[k]:bounds[k + 1]] = oid == stem_id
    return V, T, from_stem


def cut_plane(cut: Osteotomy, lm: dict) -> tuple[np.ndarray, float]:
    """The cut as it is made: (unit normal towards the removed head, rounded to 1e-9; offset,
    mm, on the 2^-10 mm grid): the plane normal·x = offset."""
    from .model import quantize

    point, normal = cut.plane(lm)
    normal = np.round(normal, 9)
    return normal, float(quantize(normal @ point))


def operated_surfaces(vertices, faces, lm: dict, stem: Stem, cut: Osteotomy):
    """The three surfaces of the operated femur, on one set of points (mm): (points (p, 3),
    [bone outside (cut face included), interface, stem outside], each (t, 3)); plus the
    volumes (mm³) of the stem inside the cut femur and of the stem below the cut plane, which
    agree when the stem stays inside the bone."""
    from .model import quantize

    m3 = _manifold3d()
    femur = m3.Manifold(m3.Mesh64(vert_properties=np.asarray(vertices, float),
                                  tri_verts=np.asarray(faces, np.uint64))).as_original()
    if femur.status() != m3.Error.NoError:
        raise GeometryError(f"the femur surface is not a closed manifold for the cut ({femur.status()})")
    # the booleans' inputs on exact grids, as the femur surface is: the stem's vertices on the
    # model's 2^-10 mm grid, the cut's normal to 1e-9 and its offset to the grid
    mesh = stem.solid(lm).to_mesh64()
    S = m3.Manifold(m3.Mesh64(vert_properties=quantize(np.asarray(mesh.vert_properties, float)[:, :3]),
                              tri_verts=np.asarray(mesh.tri_verts, np.uint64))).as_original()
    stem_id = S.original_id()
    normal, offset = cut_plane(cut, lm)
    keep = (tuple(-normal), -offset)  # the half-space below the cut: normal·x <= offset
    C = femur.trim_by_plane(*keep)
    inside, bone = C.split(S)
    outside = S - C
    below = S.trim_by_plane(*keep)
    VB, TB, sB = _runs(bone, stem_id)
    VO, TO, sO = _runs(outside, stem_id)
    tri = np.concatenate([VB[TB[~sB]], VB[TB[sB]], VO[TO[sO]]])
    key = np.round(tri.reshape(-1, 3) / GRID)
    uniq, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    points = key[first] * GRID
    inv = inv.reshape(-1, 3)
    sizes = np.cumsum([0, int((~sB).sum()), int(sB.sum()), int(sO.sum())])
    groups = [inv[sizes[k]:sizes[k + 1]] for k in range(3)]
    groups = [g[(g[:, 0] != g[:, 1]) & (g[:, 1] != g[:, 2]) & (g[:, 2] != g[:, 0])] for g in groups]
    return points, groups, float(inside.volume()), float(below.volume())


def _open_edges(tri):
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    return int((np.unique(e, axis=0, return_counts=True)[1] != 2).sum())


def stem_points(stem: Stem, lm: dict, stem_edge: float) -> np.ndarray:
    """Points (p, 3), mm, on the stem's surface at most ``stem_edge``/2 apart: where the mesh size is ``stem_edge``."""
    return np.asarray(stem.solid(lm).refine_to_length(0.5 * stem_edge).to_mesh64().vert_properties, float)[:, :3]


def size_fields(gmsh, surfaces, points, edge: float, stem_edge: float, interior_ratio: float, ramp_ratio: float):
    """The mesh sizes of an operated or intact femur in an open gmsh model: ``edge`` (mm) at the
    bone's outer ``surfaces``, ``interior_ratio``·edge inside, ramping over ``ramp_ratio``·edge;
    ``stem_edge`` within reach of the ``points`` (gmsh point tags) along the stem; then the
    meshing options both builds use."""
    fields = []
    for key, ids, near, far, dist in (("SurfacesList", surfaces, edge, interior_ratio * edge, ramp_ratio * edge),
                                      ("PointsList", points, stem_edge, edge, 4.0 * max(edge, stem_edge))):
        fd = gmsh.model.mesh.field.add("Distance")
        gmsh.model.mesh.field.setNumbers(fd, key, ids)
        gmsh.model.mesh.field.setNumber(fd, "Sampling", 20)
        ft = gmsh.model.mesh.field.add("Threshold")
        gmsh.model.mesh.field.setNumber(ft, "InField", fd)
        for name, value in (("SizeMin", near), ("SizeMax", far), ("DistMin", 0.0), ("DistMax", dist)):
            gmsh.model.mesh.field.setNumber(ft, name, value)
        fields.append(ft)
    fmin = gmsh.model.mesh.field.add("Min")
    gmsh.model.mesh.field.setNumbers(fmin, "FieldsList", fields)
    gmsh.model.mesh.field.setAsBackgroundMesh(fmin)
    for name, value in (("Mesh.MeshSizeExtendFromBoundary", 0), ("Mesh.MeshSizeFromCurvature", 0),
                        ("Mesh.MeshSizeFromPoints", 0), ("Mesh.Algorithm", 6), ("Mesh.Algorithm3D", 1),
                        ("Mesh.Optimize", 1), ("Mesh.OptimizeNetgen", 0)):
        gmsh.option.setNumber(name, value)


def mesh_operated(points, groups, near_points, edge: float, stem_edge: float, interior_ratio=0.57, ramp_ratio=1.43,
                  seed=1, algorithm=6):
    """gmsh tetrahedra of the bone and the stem, sharing the interface: (nodes (n, 3),
    bone_tets, stem_tets), positively numbered (CalculiX order). Sizes: ``edge`` on the bone's
    outer surface, ``interior_ratio``·edge inside (reached at ``ramp_ratio``·edge), ``stem_edge``
    at the ``near_points`` (:func:`stem_points`), growing to ``edge`` over 4·edge."""
    key = {tuple(sorted(t)): k for k, g in enumerate(groups) for t in g.tolist()}
    with gmsh_session("operated") as gmsh:
        for name in ("Mesh.MaxNumThreads1D", "Mesh.MaxNumThreads2D", "Mesh.MaxNumThreads3D"):
            gmsh.option.setNumber(name, 1)
        gmsh.option.setNumber("Mesh.RandomSeed", seed)
        first = 1
        for k, g in enumerate(groups):
            s = gmsh.model.addDiscreteEntity(2)
            if k == 0:
                gmsh.model.mesh.addNodes(2, s, np.arange(1, len(points) + 1), points.ravel())
            gmsh.model.mesh.addElements(2, s, [2], [np.arange(first, first + len(g))], [(g + 1).ravel()])
            first += len(g)
        gmsh.model.mesh.classifySurfaces(math.radians(40.0), True, True, math.pi)
        gmsh.model.mesh.createGeometry()
        label = {}
        for _, s in gmsh.model.getEntities(2):
            tri = np.asarray(gmsh.model.mesh.getElements(2, s)[2][0], np.int64).reshape(-1, 3) - 1
            kinds = {key.get(tuple(sorted(t)), -1) for t in tri.tolist()}
            if len(kinds) != 1 or -1 in kinds:
                raise GeometryError("gmsh merged the bone's and the stem's surfaces: try another stem_edge")
            label[s] = kinds.pop()
        outer = [s for s, k in label.items() if k == 0]
        stem_surfaces = [s for s, k in label.items() if k in (1, 2)]
        vb = gmsh.model.geo.addVolume([gmsh.model.geo.addSurfaceLoop([s for s, k in label.items() if k in (0, 1)])])
        vs = gmsh.model.geo.addVolume([gmsh.model.geo.addSurfaceLoop(stem_surfaces)])
        near_ids = [gmsh.model.geo.addPoint(*map(float, p)) for p in near_points]
        gmsh.model.geo.synchronize()
        size_fields(gmsh, outer, near_ids, edge, stem_edge, interior_ratio, ramp_ratio)
        gmsh.option.setNumber("Mesh.Algorithm", algorithm)
        try:
            gmsh.model.mesh.generate(3)
        except Exception as err:  # gmsh raises a bare Exception on a surface it cannot fill
            raise GeometryError(f"gmsh could not mesh the operated femur: {err}") from None
        tags, coords, _ = gmsh.model.mesh.getNodes()
        tets = [np.asarray(gmsh.model.mesh.getElements(3, v)[2][0], np.int64).reshape(-1, 4) for v in (vb, vs)]
    used = np.unique(np.concatenate(tets))
    pos = np.full(int(tags.max()) + 1, -1)
    pos[tags.astype(np.int64)] = np.arange(len(tags))
    lookup = np.full(int(tags.max()) + 1, -1)
    lookup[used] = np.arange(len(used))
    nodes = np.asarray(coords, float).reshape(-1, 3)[pos[used]]
    out = []
    for t in tets:
        t = lookup[t]
        a, b, c, d = (nodes[t[:, k]] for k in range(4))
        neg = np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) < 0
        t[neg] = t[neg][:, [0, 2, 1, 3]]
        out.append(t)
    return nodes, out[0], out[1]


#: a point is inside a tetrahedron when each barycentric coordinate exceeds this (points on a
#: face, such as a bar lying along the interface, are not inside)
INSIDE_TOL = 1e-6


def _in_tets(p, xyz):
    """(p, t) barycentric test of points p (p, 3) against tetrahedra xyz (p, t, 4, 3)."""
    A = np.stack([xyz[..., 1, :] - xyz[..., 0, :], xyz[..., 2, :] - xyz[..., 0, :], xyz[..., 3, :] - xyz[..., 0, :]],
                 axis=-1)
    lam = np.linalg.solve(A, (p[:, None, :] - xyz[..., 0, :])[..., None])[..., 0]
    return (lam > INSIDE_TOL).all(axis=-1) & (lam.sum(axis=-1) < 1.0 - INSIDE_TOL)


def inside_tets(points, nodes, tets) -> np.ndarray:
    """(p,) True where a point lies strictly inside one of the tetrahedra (every barycentric
    coordinate > ``INSIDE_TOL``). Candidates: the tets whose centroid lies within their own
    largest centroid-to-corner distance of the point (so none that could contain it is missed):
    the tets up to twice the median size through a KD-tree, the larger ones against every point."""
    from scipy.spatial import cKDTree

    p = np.asarray(points, float)
    out = np.zeros(len(p), dtype=bool)
    if not len(p):
        return out
    xyz = nodes[tets]
    centre = xyz.mean(axis=1)
    size = np.linalg.norm(xyz - centre[:, None], axis=2).max(axis=1)
    small = size <= 2.0 * np.median(size)
    reach = size[small].max()
    xs, big = xyz[small], xyz[~small]
    tree = cKDTree(centre[small])
    todo, k = np.arange(len(p)), 32
    while len(todo):
        k = min(k, len(xs))
        _, near = tree.query(p[todo], k=k, distance_upper_bound=reach)
        near = near.reshape(len(todo), k)
        valid = near < len(xs)
        hit = _in_tets(p[todo], xs[np.where(valid, near, 0)]) & valid
        out[todo] |= hit.any(axis=1)
        # points whose k candidates all lie within reach may have more: again with twice as many
        todo = todo[valid.all(axis=1) & ~out[todo]] if k < len(xs) else todo[:0]
        k *= 2
    for chunk in range(0, len(big), 64):
        rest = np.flatnonzero(~out)
        b = big[chunk:chunk + 64]
        out[rest] |= _in_tets(p[rest], np.broadcast_to(b, (len(rest),) + b.shape)).any(axis=1)
    return out


def bars_through(nodes, bars, tets) -> np.ndarray:
    """(m,) True for the bars that pass through the solid of ``tets``: a bar's open segment
    meets a surface triangle of the solid that does not touch its ends (Möller–Trumbore; the
    triangle closed, its edges and corners included, by ``INSIDE_TOL``; the segment open), or,
    meeting the surface at its ends only, has its midpoint inside. So a bar that touches the
    solid anywhere but at its ends is through; one along a surface triangle is not."""
    from scipy.spatial import cKDTree

    faces = boundary_faces(tets)
    F = nodes[faces]
    centre = F.mean(axis=1)
    reach = np.linalg.norm(F - centre[:, None], axis=2).max()
    a, b = nodes[bars[:, 0]], nodes[bars[:, 1]]
    mid, half = 0.5 * (a + b), 0.5 * np.linalg.norm(b - a, axis=1)
    lists = cKDTree(centre).query_ball_point(mid, half + reach)
    counts = np.array([len(x) for x in lists])
    bar = np.repeat(np.arange(len(bars)), counts)
    face = np.concatenate([np.asarray(x, np.int64) for x in lists]) if counts.sum() else np.zeros(0, np.int64)
    touch = (faces[face][:, :, None] == bars[bar][:, None, :]).any(axis=(1, 2))
    bar, face = bar[~touch], face[~touch]
    o, d = a[bar], b[bar] - a[bar]
    e1, e2 = F[face, 1] - F[face, 0], F[face, 2] - F[face, 0]
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-12 * np.linalg.norm(d, axis=1) * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = o - F[face, 0]
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = np.einsum("ij,ij->i", d, qv) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    eps = INSIDE_TOL
    hit = ok & (u > -eps) & (v > -eps) & (u + v < 1 + eps) & (t > eps) & (t < 1 - eps)
    out = np.zeros(len(bars), dtype=bool)
    out[bar[hit]] = True
    # a bar with an end off the surface would have to cross it to enter: only bars with both
    # ends on the surface are left to test
    on = np.zeros(len(nodes), dtype=bool)
    on[faces.ravel()] = True
    near = np.flatnonzero(~out & on[bars[:, 0]] & on[bars[:, 1]])
    for f in (1 / 3, 1 / 2, 2 / 3):  # all inside or all outside; three, in case one sits on an inner face
        out[near] |= inside_tets((1 - f) * a[near] + f * b[near], nodes, tets)
    return out


def boundary_faces(tets: np.ndarray) -> np.ndarray:
    """The faces (f, 3) of a tet mesh that belong to one tet only, numbered outward."""
    faces = np.concatenate([tets[:, [1, 2, 3]], tets[:, [0, 3, 2]], tets[:, [0, 1, 3]], tets[:, [0, 2, 1]]])
    key = np.sort(faces, axis=1)
    _, inv, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return faces[count[inv.ravel()] == 1]


def _without(faces, other):
    """``faces`` whose node set is not among ``other``'s."""
    a = np.sort(faces, axis=1)
    b = {tuple(r) for r in np.sort(other, axis=1).tolist()}
    return faces[np.array([tuple(r) not in b for r in a.tolist()], dtype=bool)] if len(faces) else faces


#: polygon sides tried in turn for the stem's round sections when gmsh cannot mesh the operated
#: femur with the stem's own (the first that meshes is used and recorded in ``info``)
SEGMENT_RETRIES = (96, 128, 80)
#: the starts of the mesh-stage errors that another polygon may avoid
MESH_FAILURES = ("gmsh could not mesh", "gmsh did not re-mesh", "gmsh merged", "the cut femur and the stem do not close")


def _mesh_stage(v, f, lm, stem, osteotomy, edge, stem_edge, k):
    """The booleans, the mesh and the bars of the operated femur with this ``stem``; GeometryError when one fails."""
    from ..method.network import knn_bars

    points, groups, inside, below = operated_surfaces(v, f, lm, stem, osteotomy)
    if abs(inside - below) > 1e-6 * below:
        raise GeometryError(f"the stem leaves the bone below the cut ({below - inside:.3g} mm³ of it lies outside "
                            "the femur): make it thinner or shorter")
    if _open_edges(np.vstack(groups[:2])) or _open_edges(np.vstack(groups[1:])):
        raise GeometryError("the cut femur and the stem do not close into two volumes; change the stem or the cut")
    nodes, bone_tets, stem_tets = mesh_operated(points, groups, stem_points(stem, lm, stem_edge), edge, stem_edge)
    bone_nodes = np.unique(bone_tets)
    stem_nodes = np.unique(stem_tets)
    interface = np.intersect1d(bone_nodes, stem_nodes)
    # bars: 16 nearest bone neighbours, none passing through the stem
    bars = bone_nodes[knn_bars(nodes[bone_nodes], k)]
    through = bars_through(nodes, bars, stem_tets)
    bars = bars[~through]
    stem_faces, bone_faces = boundary_faces(stem_tets), boundary_faces(bone_tets)
    shells = _without(bone_faces, stem_faces)  # the bone's outer surface and its cut face
    free_faces = _without(stem_faces, bone_faces)  # the stem's free surface (neck and head)
    shared = _without(stem_faces, free_faces)
    longest = np.linalg.norm(nodes[shared] - nodes[np.roll(shared, 1, axis=1)], axis=2).max()
    if longest > 2.0 * max(edge, stem_edge):  # gmsh kept the booleans' slivers instead of re-meshing
        raise GeometryError(f"gmsh did not re-mesh the bone-stem interface (an edge of {longest:.0f} mm): "
                            "try a slightly different stem_edge or stem")
    return nodes, bone_tets, stem_tets, interface, bars, through, shells, free_faces


def build_operated_model(stem: Stem | None = None, osteotomy: Osteotomy | None = None, edge: float = 9.0,
                         stem_edge: float = 3.0, bar_radius: float = 0.1, shell_thickness: float = 0.1,
                         k: int = 16) -> OperatedModel:
    """The operated LLP26 mean left femur: bone bars and shells, stem tetrahedra, the paper's loads.

    ``edge`` is the bone's surface edge (mm; the quick femur's 9 by default), ``stem_edge`` the
    edge on and near the stem. The joint contact force of Table 1 is spread over the 7 stem-head
    surface nodes nearest to where its line of action through the head centre enters the head;
    the abductors and the iliotibial band act on the greater trochanter's tip and lateral point
    (the finder of the intact femur); the nodes within 10 mm of the distal end are fixed.
    If gmsh cannot mesh the femur with the stem's round sections as given, the sections of
    :data:`SEGMENT_RETRIES` sides are tried in turn (the same stem up to its polygon's area
    deficit); ``info["stem_segments"]`` and the model's ``stem`` say which was used.
    """
    from .model import femur_surface

    stem = stem or Stem()
    osteotomy = osteotomy or Osteotomy()
    _positive("the mesh edge", edge)
    _positive("the stem's mesh edge stem_edge", stem_edge)
    v, f, lm = femur_surface()
    tried = []
    for n in dict.fromkeys((stem.segments,) + SEGMENT_RETRIES):
        try:
            used = stem if n == stem.segments else replace(stem, segments=n)
            nodes, bone_tets, stem_tets, interface, bars, through, shells, free_faces = _mesh_stage(
                v, f, lm, used, osteotomy, edge, stem_edge, k)
            stem = used
            break
        except GeometryError as err:
            if not str(err).startswith(MESH_FAILURES):
                raise
            tried.append(f"{n} sides: {err}")
    else:
        raise GeometryError(f"gmsh could not mesh the operated femur with its stem's sections of "
                            f"{', '.join(str(n) for n in dict.fromkeys((stem.segments,) + SEGMENT_RETRIES))} sides "
                            f"({tried[0]}); change the stem's length, widths or stem_edge slightly")
    stem_nodes = np.unique(stem_tets)
    # loads
    jcf = TABLE1["joint_contact"]
    u = jcf / np.linalg.norm(jcf)
    g = stem.placement(lm)
    free_stem = np.unique(free_faces)
    target = g["head"] - stem.head_radius * u
    d = np.round(np.linalg.norm(nodes[free_stem] - target, axis=1), 6)
    jcf_nodes = free_stem[np.argsort(d, kind="stable")[:JCF_NODES]]
    surface = np.unique(shells)
    tip, lateral = _lm.greater_trochanter(nodes[surface], lm["shaft_point"][0], lm["length"])
    groups_out = {"joint_contact": (jcf_nodes, jcf / JCF_NODES),
                  "abductors": (surface[[tip]], TABLE1["abductors"]),
                  "iliotibial_band": (surface[[lateral]], TABLE1["iliotibial_band"])}
    forces = np.zeros((len(nodes), 3))
    for ids, force in groups_out.values():
        np.add.at(forces, ids, force)
    load_nodes = np.flatnonzero(np.any(forces != 0, axis=1))
    fixed = fixed_nodes(nodes)
    if np.isin(fixed, stem_nodes).any():
        raise GeometryError("the stem reaches the fixed distal end of the femur: make it shorter")
    land = dict(lm)
    land.update({f"stem_{key}": val for key, val in g.items()})
    normal, offset = cut_plane(osteotomy, lm)
    point = osteotomy.plane(lm)[0]
    land["osteotomy_normal"] = normal
    land["osteotomy_point"] = point - normal * ((normal @ point - offset) / (normal @ normal))  # on the cut
    info = {"edge": edge, "stem_edge": stem_edge, "nodes": int(len(nodes)), "bone_tets": int(len(bone_tets)),
            "stem_tets": int(len(stem_tets)), "interface_nodes": int(len(interface)), "bars": int(len(bars)),
            "bars_through_stem": int(through.sum()), "shells": int(len(shells)), "stem_free_faces": int(len(free_faces)),
            "stem_volume_closed_form": stem.volume(lm),
            "stem_segments": stem.segments}
    return OperatedModel(nodes=nodes, bars=bars, shells=shells, bar_radius=np.full(len(bars), float(bar_radius)),
                         shell_thickness=np.full(len(shells), float(shell_thickness)), bone_tets=bone_tets,
                         stem_tets=stem_tets, interface=interface, fixed=fixed, load_nodes=load_nodes,
                         load_forces=forces[load_nodes], landmarks=land, stem=stem, osteotomy=osteotomy,
                         load_groups={name: ids for name, (ids, _) in groups_out.items()}, info=info)


__all__ = ["Stem", "Osteotomy", "OperatedModel", "build_operated_model", "operated_surfaces", "mesh_operated",
           "boundary_faces", "inside_tets", "bars_through", "cut_plane", "stem_points"]
