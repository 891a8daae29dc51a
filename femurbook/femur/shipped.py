"""The femurs every reader gets: base models shipped with the package.

A tetrahedral mesh is a discrete object: gmsh turns a last-bit difference in its
input surface (a different BLAS kernel, another SIMD code path) or another gmsh
release into a different mesh, hence a different model and a different converged
femur. So that every student, on every machine, works on the same femur, the
models the book and ``femurbook run`` use are generated once and shipped as
package data (``femurbook/data/``), each with a content hash of every array that
goes into the structure (:func:`model_hash`). :func:`femurbook.femur.build_model`
loads them for the default inputs; ``regenerate=True`` (or any other edge,
surface or shape mode) runs the generator, which stays the way to rebuild them
(:func:`write_shipped`) and to mesh anything else.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import FemurbookError
from ..hashing import named_arrays_sha256

DATA = Path(__file__).resolve().parents[1] / "data"
MANIFEST = DATA / "models.json"

#: name -> target surface edge (mm) of the shipped LLP26 mean left femur models
SHIPPED_EDGES = {"paper": 4.2, "quick": 9.0, "medium": 7.0, "coarse": 12.0}

#: arrays of a FemurModel that define the structure, in hashing order
_ARRAYS = ("nodes", "tets", "shells", "bars", "bar_radius", "shell_thickness", "fixed", "load_nodes", "load_forces")


def model_hash(model) -> str:
    """SHA-256 (hex, 16 digits) of everything that defines a femur model: nodes, tets,
    shells, bars, sizes, supports, loads, load groups, landmarks and material, each array
    canonical (int64, float64), so the hash does not depend on how a file stored them."""
    named = [(name, getattr(model, name)) for name in _ARRAYS]
    for group in ("load_groups", "landmarks"):
        d = getattr(model, group)
        named += [(f"{group}/{k}", d[k]) for k in sorted(d)]
    named.append(("material", np.array([model.E, model.nu])))
    return named_arrays_sha256(named, canonical=True)[:16]


def manifest() -> dict:
    """The shipped models' manifest: {name: {edge, file, hash, counts, generated_with}}."""
    try:
        return json.loads(MANIFEST.read_text())
    except (OSError, ValueError) as err:
        raise FemurbookError(f"the package's model manifest {MANIFEST} is missing or damaged ({err}); "
                             "reinstall femurbook") from err


def shipped_name(edge) -> str | None:
    """Name of the shipped model with this surface edge (mm), or None."""
    for name, e in SHIPPED_EDGES.items():
        if edge == e:
            return name
    return None


def load_shipped(name: str):
    """The shipped model ``name`` (a ``FemurModel``), its content hash verified."""
    from .model import FemurModel

    entry = manifest().get(name)
    if entry is None:
        raise FemurbookError(f"no shipped femur model {name!r}; shipped: {', '.join(SHIPPED_EDGES)}")
    path = DATA / entry["file"]
    if not path.is_file():
        raise FemurbookError(f"the shipped femur model {path} is missing; reinstall femurbook")
    model = FemurModel.load(path)
    got = model_hash(model)
    if got != entry["hash"]:
        raise FemurbookError(f"the shipped femur model {path} is damaged (content hash {got}, "
                             f"expected {entry['hash']}); reinstall femurbook")
    model.info.update(cached=True, shipped=name, model_hash=got)
    return model


def write_shipped(names=None, folder=DATA, verbose=True) -> dict:
    """Regenerate shipped models with the generator (gmsh) and write them with their manifest.

    A maintainer's tool: the result depends on the gmsh release (recorded in the manifest).
    """
    from importlib.metadata import version

    from . import model as femur
    from .meshing import load_gmsh

    gmsh = load_gmsh()

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / MANIFEST.name
    data = json.loads(path.read_text()) if path.is_file() else {}
    for name in names or SHIPPED_EDGES:
        edge = SHIPPED_EDGES[name]
        model = femur.build_model(edge=edge, cache=False, regenerate=True)
        model.info.pop("times", None)
        model.info.pop("cached", None)
        file = f"femur-{name}.npz"
        model.save(folder / file)
        data[name] = {"edge": edge, "file": file, "hash": model_hash(model),
                      "nodes": len(model.nodes), "tets": len(model.tets), "bars": len(model.bars),
                      "shells": len(model.shells), "fixed_nodes": len(model.fixed),
                      "generated_with": {"gmsh": gmsh.__version__, "numpy": np.__version__,
                                         "musculoskeletal-models": version("musculoskeletal-models"),
                                         "model_version": femur.MODEL_VERSION}}
        if verbose:
            print(f"{name}: edge {edge:g} mm, {len(model.nodes):,} nodes, {len(model.bars):,} bars, "
                  f"hash {data[name]['hash']}")
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    return data
