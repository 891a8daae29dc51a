"""Tetrahedral meshes of a closed surface with gmsh (deterministic settings).

The input triangle surface is handed to gmsh as a discrete surface, which gmsh
re-parametrises (``classifySurfaces`` + ``createGeometry``) and re-meshes at the
target edge length before filling the volume with tetrahedra (Delaunay).
gmsh runs single-threaded with a fixed random seed, so the same input gives the
same mesh.
"""
from __future__ import annotations

import math
import signal
import threading
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError, MissingLibraryError, ParameterError
from ..fe.geometry import tet_edges

#: nodes per mm^3 of volume at unit target edge (interior edge), measured on femur meshes
NODE_DENSITY = 0.65
#: calibration point of the memory estimate: nodes and peak resident memory (bytes) of a whole
#: ``femurbook run --edge 2.65`` (four times the paper's nodes; PARDISO), as recorded in
#: ``benchmarks/results/run_4x.txt``. The estimate scales linearly below it and as n^(4/3)
#: (the fill of a 3D sparse factor) beyond it.
MEASURED_NODES, MEASURED_BYTES = 95_953, 6.3e9
#: largest memory estimate accepted, GB
MAX_GB = 8.0


@dataclass
class TetMesh:
    nodes: np.ndarray       # (n, 3) mm
    tets: np.ndarray        # (t, 4) node ids
    triangles: np.ndarray   # (s, 3) node ids of the boundary, outward normals

    def edges(self) -> np.ndarray:
        """Unique tet edges (e, 2)."""
        return tet_edges(self.tets)

    def edge_lengths(self) -> np.ndarray:
        e = self.edges()
        return np.linalg.norm(self.nodes[e[:, 1]] - self.nodes[e[:, 0]], axis=1)

    def surface_nodes(self) -> np.ndarray:
        return np.unique(self.triangles)


#: what gmsh's wheel needs on a bare Debian/Ubuntu server (the README's environment notes)
GMSH_LIBRARIES = ("libglu1-mesa libgl1 libxrender1 libxcursor1 libxfixes3 libxext6 libxft2 libfontconfig1 "
                  "libxinerama1 libgomp1")


def _import_gmsh_single_threaded():
    """``import gmsh`` with its OpenMP runtime started on one thread.

    gmsh's OpenMP runtime takes its thread count from ``OMP_NUM_THREADS`` when it is loaded, and
    some of gmsh's work on reparametrised surfaces depends on that count even with every gmsh
    thread option at 1: the operated femur's mesh had 4854 nodes with two threads and 4856 with
    one. So the variable is 1 while gmsh loads, whatever the machine or the study worker sets,
    and is put back at once (numpy's and MKL's threads are not touched)."""
    import os
    import sys

    if "gmsh" in sys.modules:
        return sys.modules["gmsh"]
    saved = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        import gmsh
    finally:
        if saved is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = saved
    return gmsh


def load_gmsh():
    """The ``gmsh`` module; :class:`MissingLibraryError` (one line, naming what to install) where it
    cannot be loaded, e.g. on a server without the OpenGL client libraries its wheel links."""
    try:
        gmsh = _import_gmsh_single_threaded()
    except (ImportError, OSError) as err:
        why = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise MissingLibraryError(
            f"gmsh cannot be loaded ({why}); meshing a femur needs it (the shipped and cached femurs do not). "
            f"Install gmsh's libraries, on Debian/Ubuntu: sudo apt-get install {GMSH_LIBRARIES}") from None
    return gmsh


@contextmanager
def gmsh_session(name: str = "femurbook"):
    """A gmsh session with femurbook's deterministic settings; yields the ``gmsh`` module.

    Initialises gmsh (unless a session is already open, which is then reused and left
    open), adds a model ``name``, and on the way out -- normally or on any error --
    removes that model, finalises a session it opened and puts back the SIGINT handler
    that was in place before. (gmsh resets SIGINT to the default action so that Ctrl-C
    can stop a long mesh; its own ``finalize`` does not restore the handler, which left
    Ctrl-C killing the process without a message.)
    """
    gmsh = load_gmsh()
    main_thread = threading.current_thread() is threading.main_thread()
    handler = signal.getsignal(signal.SIGINT) if main_thread else None
    own = not gmsh.isInitialized()
    try:
        if own:
            # gmsh can only install its Ctrl-C handler from the main thread
            gmsh.initialize(["-noenv"], readConfigFiles=False, interruptible=main_thread)
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.Verbosity", 1)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.add(name)
        yield gmsh
    finally:
        try:
            if gmsh.isInitialized():
                try:
                    gmsh.model.remove()
                except Exception:  # pragma: no cover - nothing to remove
                    pass
                if own:
                    gmsh.finalize()
        finally:
            if main_thread and handler is not None and signal.getsignal(signal.SIGINT) is not handler:
                signal.signal(signal.SIGINT, handler)


def estimate_nodes(volume_mm3: float, edge_mm: float) -> int:
    """Expected number of tet-mesh nodes for a volume at a target (interior) edge length."""
    return int(NODE_DENSITY * volume_mm3 / edge_mm ** 3)


def estimate_memory(n_nodes: int) -> float:
    """Rough peak memory (bytes) of building and solving a model of ``n_nodes`` nodes."""
    return MEASURED_BYTES * (n_nodes / MEASURED_NODES) ** (4.0 / 3.0 if n_nodes > MEASURED_NODES else 1.0)


def check_size(volume_mm3: float, edge_mm: float, max_gb: float = MAX_GB, edge=None):
    """Refuse a mesh size whose memory estimate is too large, before meshing; returns the node estimate.

    ``edge_mm`` is the interior edge the estimate uses; ``edge`` the (surface) edge the
    user asked for, quoted in the message when given."""
    if not (isinstance(edge_mm, (int, float, np.floating)) and math.isfinite(edge_mm) and edge_mm > 0):
        raise ParameterError(f"edge length must be a positive number of mm, got {edge_mm!r}")
    n = estimate_nodes(volume_mm3, edge_mm)
    gb = estimate_memory(n) / 1e9
    if gb > max_gb:
        asked = f"edge {edge_mm:g} mm" if edge is None else f"edge {edge:g} mm (interior {edge_mm:.3g} mm)"
        raise ParameterError(
            f"{asked} would give about {n:,} nodes and need about {gb:.0f} GB to solve; "
            f"the limit is {max_gb:g} GB: choose a larger edge"
        )
    return n


def tet_mesh(vertices, faces, edge: float, interior: float | None = None, ramp: float | None = None,
             seed: int = 1, optimize: bool = True) -> TetMesh:
    """Tetrahedral mesh (mm) of the volume inside a closed surface.

    ``edge`` is the target edge length on the surface (mm); ``interior`` the target
    edge deep inside (default ``edge``: a uniform mesh), reached at depth ``ramp``
    (mm, default ``1.5 * edge``) with a linear change in between.
    """
    interior = float(edge if interior is None else interior)
    ramp = float(1.5 * edge if ramp is None else ramp)
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    from .surface import check_orientation

    check_orientation(f)  # gmsh's own message for flipped faces is "overlapping facets"
    try:
        with gmsh_session("femur") as gmsh:
            _mesh_volume(gmsh, v, f, edge, interior, ramp, seed, optimize)
            tags, coords, _ = gmsh.model.mesh.getNodes()
            coords = coords.reshape(-1, 3)
            _, _, tet_nodes = gmsh.model.mesh.getElements(3)
            tri_nodes = []
            for dim, tag in gmsh.model.getEntities(2):
                types, _, en = gmsh.model.mesh.getElements(dim, tag)
                for t, n in zip(types, en):
                    if t == 2:
                        tri_nodes.append(np.asarray(n))
    except (GeometryError, MissingLibraryError):
        raise
    except Exception as err:
        raise GeometryError(f"gmsh could not mesh the surface at edge {edge:g} mm: {err}") from err
    return _tet_mesh_arrays(tags, coords, tet_nodes, tri_nodes)


def surface_volume(gmsh, v, f, seed) -> list[int]:
    """In an open session, single-threaded and seeded: the closed surface (v, f) split into
    patches gmsh can parametrise (no sharp features kept) and the volume they bound, in the geo
    kernel and not yet synchronised. Returns the surface tags."""
    gmsh.option.setNumber("Mesh.MaxNumThreads1D", 1)
    gmsh.option.setNumber("Mesh.MaxNumThreads2D", 1)
    gmsh.option.setNumber("Mesh.MaxNumThreads3D", 1)
    gmsh.option.setNumber("Mesh.RandomSeed", seed)
    s = gmsh.model.addDiscreteEntity(2)
    gmsh.model.mesh.addNodes(2, s, np.arange(1, len(v) + 1), v.ravel())
    gmsh.model.mesh.addElements(2, s, [2], [np.arange(1, len(f) + 1)], [(f + 1).ravel()])
    gmsh.model.mesh.classifySurfaces(math.pi, True, True, math.pi)
    gmsh.model.mesh.createGeometry()
    surfaces = [t for _, t in gmsh.model.getEntities(2)]
    gmsh.model.geo.addVolume([gmsh.model.geo.addSurfaceLoop(surfaces)])
    return surfaces


def _mesh_volume(gmsh, v, f, edge, interior, ramp, seed, optimize):
    """gmsh calls that remesh the surface and fill it with tets (inside an open session)."""
    surfaces = surface_volume(gmsh, v, f, seed)
    gmsh.model.geo.synchronize()
    if interior == edge:
        gmsh.option.setNumber("Mesh.MeshSizeMin", edge)
        gmsh.option.setNumber("Mesh.MeshSizeMax", edge)
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 1)
    else:  # size = edge on the surface, interior beyond depth ramp
        fd = gmsh.model.mesh.field.add("Distance")
        gmsh.model.mesh.field.setNumbers(fd, "SurfacesList", surfaces)
        gmsh.model.mesh.field.setNumber(fd, "Sampling", 20)
        ft = gmsh.model.mesh.field.add("Threshold")
        gmsh.model.mesh.field.setNumber(ft, "InField", fd)
        gmsh.model.mesh.field.setNumber(ft, "SizeMin", edge)
        gmsh.model.mesh.field.setNumber(ft, "SizeMax", interior)
        gmsh.model.mesh.field.setNumber(ft, "DistMin", 0.0)
        gmsh.model.mesh.field.setNumber(ft, "DistMax", ramp)
        gmsh.model.mesh.field.setAsBackgroundMesh(ft)
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.option.setNumber("Mesh.Algorithm3D", 1)
    gmsh.option.setNumber("Mesh.Optimize", 1 if optimize else 0)
    gmsh.option.setNumber("Mesh.OptimizeNetgen", 0)
    gmsh.model.mesh.generate(3)


def _tet_mesh_arrays(tags, coords, tet_nodes, tri_nodes) -> TetMesh:
    if not len(tet_nodes) or not len(tri_nodes):
        raise GeometryError("gmsh produced no tetrahedra; is the surface closed?")
    tets = np.asarray(tet_nodes[0], np.int64).reshape(-1, 4)
    tris = np.concatenate(tri_nodes).astype(np.int64).reshape(-1, 3)
    # compact numbering: only nodes used by tets, in gmsh tag order
    used = np.unique(tets)
    lookup = np.full(int(tags.max()) + 1, -1)
    pos = np.full(int(tags.max()) + 1, -1)
    pos[tags.astype(np.int64)] = np.arange(len(tags))
    lookup[used] = np.arange(len(used))
    nodes = coords[pos[used]]
    tets = lookup[tets]
    tris = lookup[tris]
    if np.any(tris < 0):
        raise GeometryError("gmsh surface triangles are not faces of the tetrahedra")
    # positive tet volumes, outward triangles
    a, b, c, d = (nodes[tets[:, k]] for k in range(4))
    neg = np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) < 0
    tets[neg] = tets[neg][:, [0, 2, 1, 3]]
    from .surface import signed_volume

    if signed_volume(nodes, tris) < 0:
        tris = tris[:, ::-1].copy()
    return TetMesh(nodes=nodes, tets=tets, triangles=tris)
