"""The paper's base model of the femur (its Section 2.1) on a real femur shape.

``build_model`` goes from a femur surface (the LLP26 mean left femur by default,
or any closed surface file) to the meso-scale structure:

1. surface in mm, checked; landmarks and the femur frame (``landmarks``);
2. a gmsh tetrahedral mesh of the volume (``meshing``);
3. shells = the surface triangles (initial thickness 0.1 mm);
   bars = every mesh node joined to its 16 nearest neighbours (initial radius 0.1 mm);
4. the loads of the paper's Table 1 in the femur frame and fixed distal condyles (``loads``).

The default femurs (the LLP26 mean left femur at the edges in
``shipped.SHIPPED_EDGES``: the paper-scale 4.2 mm, the quick 9 mm and the 7 and
12 mm meshes of the book) are shipped with the package and loaded, identical on
every machine (see ``femurbook.femur.shipped``); any other model is built once per set
of inputs and cached (``femurbook.femur.cache``). ``FemurModel.to_vtu`` and ``to_inp``
write it for ParaView and CalculiX (``femurbook.femur.export``).

Before anything discrete happens (gmsh's meshing, the choice of load nodes), the
surface coordinates are rounded to a grid of 2^-10 mm (about 1 µm) and the
landmarks to 1e-6: differences in the last bits of the arithmetic, which differ
between CPUs and BLAS kernels, then no longer reach the mesh.
"""
from __future__ import annotations
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import cache as _cache
from . import export as _export
from . import landmarks as _lm
from . import meshing
from . import shape_model
from . import surface as _surface
from .loads import FIX_DISTANCE, apply_loads, check_loads, fixed_nodes
from ..errors import FemurbookError, GeometryError, ParameterError
from ..fe.material import E_BONE, NU_BONE
from ..hashing import named_arrays_sha256
from ..io import atomic_write, clean_stale_temporaries
from ..method import mechanostat
from ..method.network import knn_bars

#: bump when anything changes that alters the built model (invalidates the cache)
MODEL_VERSION = 2

#: paper-scale default: target tet edge on the surface (mm); the interior is finer
PAPER_EDGE = 4.2
#: the quick model's surface edge (mm): a coarse femur for quick runs, the book and the tests
QUICK_EDGE = 9.0
#: grid (mm) the surface is rounded to before meshing: a power of two, so rounding is exact
GRID = 2.0 ** -10
INTERIOR_RATIO = 0.57
RAMP_RATIO = 1.43
#: coarsest edge accepted, mm (coarser meshes no longer describe a femur)
MAX_EDGE = 20.0
#: divisions per quartic element side when tessellating the shape model (about 2 mm)
DIVISIONS = 12

K_NEIGHBOURS = 16
INITIAL_RADIUS = 0.1      # mm
INITIAL_THICKNESS = 0.1   # mm
E, NU = E_BONE, NU_BONE   # MPa; the paper's bone (femurbook.fe.material)


# --------------------------------------------------------------------------- the model


@dataclass
class FemurModel:
    """The base structural model as plain arrays (mm, N, MPa), femur frame.

    nodes (n, 3); bars (m, 2), the trabecular network's node pairs (the paper's bars; a
    structure built with ``trabeculae="beams"`` makes them beams), with bar_radius (m,);
    shells (k, 3) with shell_thickness (k,);
    fixed (node ids, all DOFs); load_nodes (p,) with load_forces (p, 3) N;
    landmarks (dict, femur frame, mm and degrees); tets (t, 4) of the volume mesh;
    load_groups {name: node ids} (Table 1 loads); info (dict of mesh figures).
    """

    nodes: np.ndarray
    bars: np.ndarray
    shells: np.ndarray
    bar_radius: np.ndarray
    shell_thickness: np.ndarray
    fixed: np.ndarray
    load_nodes: np.ndarray
    load_forces: np.ndarray
    landmarks: dict
    tets: np.ndarray
    load_groups: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    E: float = E
    nu: float = NU

    # ---------------------------------------------------------------- derived
    @property
    def bar_area(self) -> np.ndarray:
        """Area of every bar (mm²) from its radius."""
        return mechanostat.bar_area(self.bar_radius)

    @property
    def surface_nodes(self) -> np.ndarray:
        return np.unique(self.shells)

    def total_load(self) -> np.ndarray:
        """Sum of applied forces (3,), N."""
        return self.load_forces.sum(axis=0)

    def structure(self, membrane: str = "opt", shells: bool = True, trabeculae: str = "bars"):
        """The ready ``Structure``: bars, shells (unless ``shells=False``), supports, loads.

        ``trabeculae="beams"`` makes the trabecular network of Euler–Bernoulli beams of the
        same radii instead of bars (:mod:`femurbook.fe.beams`; the paper's future work).
        """
        from ..fe.structure import Structure

        if trabeculae not in ("bars", "beams"):
            raise FemurbookError(f"trabeculae must be 'bars' or 'beams', got {trabeculae!r}")
        s = Structure(self.nodes)
        if trabeculae == "beams":
            s.add_beams(self.bars, radius=self.bar_radius, E=self.E, nu=self.nu)
        else:
            s.add_bars(self.bars, self.bar_area, E=self.E)
        if shells:
            s.add_shells(self.shells, self.shell_thickness, E=self.E, nu=self.nu, membrane=membrane)
        s.fix(self.fixed, "all")
        s.add_load(self.load_nodes, self.load_forces)
        return s

    # ---------------------------------------------------------------- save/load
    def save(self, path):
        """Write the model to a ``.npz`` file."""
        arrays = {k: getattr(self, k) for k in ("nodes", "bars", "shells", "bar_radius", "shell_thickness",
                                               "fixed", "load_nodes", "load_forces", "tets")}
        for k, v in self.landmarks.items():
            arrays["lm__" + k] = np.asarray(v)
        for k, v in self.load_groups.items():
            arrays["lg__" + k] = np.asarray(v)
        arrays["info"] = np.array(json.dumps(self.info))
        arrays["material"] = np.array([self.E, self.nu])
        arrays["content_sha256"] = np.array(content_hash(arrays))
        return atomic_write(path, arrays)

    @classmethod
    def load(cls, path, verify: bool = True, require_hash: bool = False):
        """Read a model written by ``save``; ``verify``: check its content hash (files written
        before the hash was stored have none and are read unchecked unless ``require_hash``)."""
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except FileNotFoundError:
            raise FemurbookError(f"no femur model file {path}") from None
        except Exception as err:  # zip, zlib, format errors of a truncated or foreign file
            raise DamagedFileError(f"femur model {path} is damaged or not a femurbook model "
                                   f"({type(err).__name__}: {err})") from err
        stored = arrays.pop("content_sha256", None)
        if require_hash and stored is None:
            raise DamagedFileError(f"femur model {path} has no content hash")
        if verify and stored is not None and str(stored) != content_hash(arrays):
            raise DamagedFileError(f"femur model {path} is damaged: its content does not match its hash")
        z = arrays
        try:
            lm = {k[4:]: (z[k].item() if z[k].ndim == 0 else z[k]) for k in z if k.startswith("lm__")}
            lg = {k[4:]: z[k] for k in z if k.startswith("lg__")}
            mat = z["material"]
            return cls(nodes=z["nodes"], bars=z["bars"], shells=z["shells"], bar_radius=z["bar_radius"],
                       shell_thickness=z["shell_thickness"], fixed=z["fixed"], load_nodes=z["load_nodes"],
                       load_forces=z["load_forces"], tets=z["tets"], landmarks=lm, load_groups=lg,
                       info=json.loads(str(z["info"])), E=float(mat[0]), nu=float(mat[1]))
        except (KeyError, ValueError, IndexError) as err:
            raise DamagedFileError(f"femur model {path} is incomplete or not a femurbook model ({err})") from err

    # ---------------------------------------------------------------- exports
    def to_vtu(self, path, point_data=None, cell_data=None):
        """Write bars (lines) and shells (triangles) to a ``.vtu`` file for ParaView: sizes,
        fixed nodes, applied forces, and any ``cell_data`` {name: (bar values, shell values)}."""
        bar_data = {"radius": self.bar_radius, "thickness": np.zeros(len(self.bars))}
        shell_data = {"radius": np.zeros(len(self.shells)), "thickness": self.shell_thickness}
        for k, (vb, vs) in (cell_data or {}).items():
            bar_data[k], shell_data[k] = np.asarray(vb, float), np.asarray(vs, float)
        pd = {"fixed": np.isin(np.arange(len(self.nodes)), self.fixed).astype(np.int8)}
        f = np.zeros((len(self.nodes), 3))
        np.add.at(f, self.load_nodes, self.load_forces)
        pd["force"] = f
        pd.update(point_data or {})
        return _export.write_vtu(path, self.nodes, self.bars, self.shells, bar_data, shell_data, pd)

    def to_inp(self, path, params=None, shells: bool = True, shell_element: str = "S3"):
        """Write an Abaqus-format deck (CalculiX reads it): T3D2 bars grouped by radius
        section, S3 shells by thickness section (the sections of ``params``, default the
        paper's 256), removed bars at the near-zero radius, fixed distal nodes, the loads,
        one static step."""
        return _export.write_inp(self, path, params, shells, shell_element)


class DamagedFileError(FemurbookError):
    """A model file that cannot be trusted: truncated, altered, or not a femurbook model."""


def content_hash(arrays: dict) -> str:
    """SHA-256 of named arrays (names, dtypes, shapes and bytes, in name order)."""
    return named_arrays_sha256(sorted(arrays.items()))


# --------------------------------------------------------------------------- building blocks


def check_inputs(edge, surface_path, units, side, modes):
    """All cheap checks of ``build_model``'s arguments; returns (edge, modes)."""
    if edge is None:
        edge = PAPER_EDGE
    if isinstance(edge, bool) or not isinstance(edge, (int, float, np.integer, np.floating)) or not np.isfinite(edge) or edge <= 0:
        raise ParameterError(f"edge must be a positive length in mm, got {edge!r}")
    if edge > MAX_EDGE:
        raise ParameterError(f"edge {edge:g} mm is too coarse to describe a femur; use at most {MAX_EDGE:g} mm")
    if units not in _surface.UNITS:
        raise GeometryError(f"units must be one of {sorted(_surface.UNITS)}, got {units!r}")
    if side not in ("left", "right"):
        raise GeometryError(f"side must be 'left' or 'right', got {side!r}")
    if surface_path is not None:
        if modes:
            raise ParameterError("shape modes apply to the LLP26 femur only, not to an imported surface")
        if not Path(surface_path).is_file():
            raise GeometryError(f"no surface file {surface_path}")
    return float(edge), shape_model.check_modes(modes)


def quantize(x, grid=GRID):
    """Coordinates rounded to a multiple of ``grid`` mm (exact for a power-of-two grid).

    Two machines whose arithmetic differs in the last bits (about 1e-13 mm here) give
    the same rounded value unless a coordinate lies within that distance of a grid
    mid-point: odds of about 1e-10 per coordinate.
    """
    return np.round(np.asarray(x, float) / grid) * grid


def _round_landmarks(lm):
    """Landmark values rounded to 1e-6 (mm, degrees, direction cosines), for the same reason."""
    out = {}
    for k, v in lm.items():
        a = np.asarray(v)
        out[k] = (float(np.round(v, 6)) if a.ndim == 0 else np.round(a, 6)) if a.dtype.kind == "f" else v
    return out


def femur_surface(surface_path=None, units="mm", side="left", modes=None, divisions=DIVISIONS):
    """(vertices, faces, landmarks): the checked surface moved into the femur frame,
    its coordinates on the ``GRID`` and the landmarks rounded (see ``quantize``)."""
    if surface_path is None:
        v, f = _surface.tessellate(divisions=divisions, modes=modes)
        v = quantize(v)
        _surface.check_surface(v, f)
    else:
        v, f = _surface.read_surface(surface_path, units=units, side=side)
    lm = _round_landmarks(_lm.femur_frame(v, f))
    if surface_path is not None:  # an imported femur must measure like an adult femur
        try:
            _lm.check_ranges(lm)
        except GeometryError as err:
            other = "right" if side == "left" else "left"
            raise GeometryError(f"{surface_path}: {err}; is it a {other} femur (side={other!r}), "
                                f"and are the units {units!r}?") from None
    return quantize(_lm.to_frame(v, lm)), f, lm


def model_spec(edge, surface_path, units, side, modes) -> dict:
    """Everything of the package and the inputs that changes the built model (the cache
    adds the source code, data and gmsh versions: ``cache.cache_key``)."""
    return {"version": MODEL_VERSION, "edge": edge, "interior": INTERIOR_RATIO, "ramp": RAMP_RATIO,
            "divisions": DIVISIONS,
            "surface": _cache.file_hash(surface_path) if surface_path else "LLP26-left-mean",
            "units": units, "side": side, "modes": {str(k): v for k, v in modes.items()},
            "k": K_NEIGHBOURS, "fix": FIX_DISTANCE}


def build_model(edge=None, surface=None, units="mm", side="left", modes=None, cache=True, verbose=False,
                regenerate=False):
    """The paper's base model on a femur: a ``FemurModel``.

    The LLP26 mean left femur at a shipped edge (4.2, 9, 7 or 12 mm) is loaded from
    the package data, the same on every machine; ``regenerate=True`` builds it afresh
    with gmsh instead (a gmsh release other than the one in the manifest may give a
    slightly different mesh). Everything else is built and cached.

    edge : target tet edge on the surface, mm (None: paper scale, 4.2 mm; the
        interior is meshed at 0.57 x edge, reached 1.43 x edge below the surface)
    surface : path of a closed femur surface (STL, OBJ, PLY, VTK...) or None for the
        LLP26 mean left femur;  units, side : of that file (a right femur is mirrored)
    modes : {mode number: b in SD} shape variant of the LLP26 femur (|b| <= 3)
    cache : reuse / store the built model in ``cache.cache_dir()``
    """
    import time

    from . import shipped

    times = {}
    t0 = time.perf_counter()
    edge, modes = check_inputs(edge, surface, units, side, modes)
    name = shipped.shipped_name(edge)
    if not regenerate and surface is None and not modes and side == "left" and name is not None:
        return shipped.load_shipped(name)
    key = _cache.cache_key(model_spec(edge, surface, units, side, modes))
    path = _cache.cache_dir() / f"femur-{key}.npz"
    if cache and path.is_file():
        try:
            model = FemurModel.load(path, require_hash=True)
            stored = model.info.pop("cache_key", None)
            if stored != key:  # a sound model, of other inputs (another edge, surface, ...)
                held = model.info.get("edge")
                what = (f"edge {held:g} mm, not {edge:g} mm" if isinstance(held, (int, float)) and held != edge
                        else "another surface, shape or release")
                raise DamagedFileError(f"cached model {path} holds a model of other inputs than its name stands for "
                                       f"({what})")
            model.info["cached"] = True
            return model
        except FemurbookError as err:  # a damaged entry is rebuilt, and replaced atomically
            print(f"femurbook: {err}; rebuilding the cached model", file=sys.stderr)
    v, f, lm = femur_surface(surface, units, side, modes)
    times["surface_and_landmarks"] = time.perf_counter() - t0
    volume = _surface.signed_volume(v, f)
    interior = INTERIOR_RATIO * edge
    meshing.check_size(volume, interior, edge=edge)
    t = time.perf_counter()
    mesh = meshing.tet_mesh(v, f, edge, interior=interior, ramp=RAMP_RATIO * edge)
    times["tet_mesh"] = time.perf_counter() - t
    t = time.perf_counter()
    bars = knn_bars(mesh.nodes, K_NEIGHBOURS)
    times["bars"] = time.perf_counter() - t
    t = time.perf_counter()
    shells = mesh.triangles
    snodes = np.unique(shells)
    groups = apply_loads(mesh.nodes, snodes, lm)
    target = groups.pop("_jcf_target")
    load_forces = np.zeros((len(mesh.nodes), 3))
    for ids, force in groups.values():
        np.add.at(load_forces, ids, force)
    load_nodes = np.flatnonzero(np.any(load_forces != 0, axis=1))
    fixed = fixed_nodes(mesh.nodes)
    # landmarks in the frame, plus where the loads sit
    land = {k: val for k, val in lm.items() if k not in ("origin", "rotation")}
    land["input_origin"] = lm["origin"]
    land["input_rotation"] = lm["rotation"]
    land["jcf_point"] = np.round(target, 6)
    L = mesh.edge_lengths()
    info = {"edge": edge, "interior_edge": interior, "nodes": int(len(mesh.nodes)), "tets": int(len(mesh.tets)),
            "surface_triangles": int(len(shells)), "surface_nodes": int(len(snodes)), "bars": int(len(bars)),
            "edge_mean": float(L.mean()), "edge_sd": float(L.std()), "volume": float(volume),
            "fixed_nodes": int(len(fixed)), "fix_distance": FIX_DISTANCE, "source": str(surface or "LLP26 mean left femur"),
            "modes": {str(k): b for k, b in modes.items()}, "side": side, "units": units}
    times["loads"] = time.perf_counter() - t
    info["times"] = times
    model = FemurModel(nodes=mesh.nodes, bars=bars, shells=shells,
                       bar_radius=np.full(len(bars), INITIAL_RADIUS),
                       shell_thickness=np.full(len(shells), INITIAL_THICKNESS),
                       fixed=fixed, load_nodes=load_nodes, load_forces=load_forces[load_nodes],
                       landmarks=land, tets=mesh.tets,
                       load_groups={k: ids for k, (ids, _) in groups.items()}, info=info)
    check_loads(model)
    if cache:
        try:
            clean_stale_temporaries(path.parent)  # left by a build killed while saving
            model.info["cache_key"] = key  # the entry says which inputs it holds (checked when read)
            model.save(path)
        except (OSError, FemurbookError):
            pass  # a read-only or full cache is not an error: the model is built, only not kept
        model.info.pop("cache_key", None)
    model.info["cached"] = False
    return model
