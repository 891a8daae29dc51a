"""The model cache: a femur other than the shipped ones is built once per set of inputs
and kept as a ``.npz`` file in ``cache_dir()`` (``FEMURBOOK_CACHE``, default
``~/.cache/femurbook``).

An entry's name is a hash (``cache_key``) of everything that changes the built model:
the inputs and settings ``build_model`` passes in, the source code of every module that
builds the model (``MODEL_SOURCES``), the version of the shape-model data and gmsh's.
Editing any of those modules therefore invalidates the cache. Each entry also holds its own key
(checked when it is read), so a file of other inputs under an entry's name is never taken for it.
Nothing here imports gmsh: a cached model is read on a machine where gmsh cannot load.
"""
from __future__ import annotations

import hashlib
import importlib.util
import json
import os
from pathlib import Path

#: the modules whose code builds the model (surface, frame, mesh, bars, loads, supports)
MODEL_SOURCES = (
    "femurbook.femur.shape_model",
    "femurbook.femur.surface",
    "femurbook.femur.surface_files",
    "femurbook.femur.landmarks",
    "femurbook.femur.meshing",
    "femurbook.femur.model",
    "femurbook.femur.loads",
    "femurbook.method.network",
    "femurbook.fe.geometry",
    "femurbook.hashing",
)


def cache_dir() -> Path:
    """Folder of the model cache: ``FEMURBOOK_CACHE`` or ``~/.cache/femurbook``."""
    d = os.environ.get("FEMURBOOK_CACHE")
    return Path(d) if d else Path.home() / ".cache" / "femurbook"


def file_hash(path) -> str:
    """SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def source_hash() -> str:
    """Hash of the source of the ``MODEL_SOURCES`` modules: editing them invalidates the cache."""
    h = hashlib.sha256()
    for name in MODEL_SOURCES:
        h.update(name.encode())
        h.update(Path(importlib.util.find_spec(name).origin).read_bytes())
    return h.hexdigest()[:16]


def cache_key(spec: dict) -> str:
    """Name of the cache entry of a model built from ``spec`` (inputs and settings, JSON-ready),
    the model's source code, the shape-model data and gmsh."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        data_version = version("musculoskeletal-models")
    except PackageNotFoundError:  # pragma: no cover
        data_version = "?"
    full = {**spec, "source": source_hash(), "data": data_version, "gmsh": gmsh_version()}
    return hashlib.sha256(json.dumps(full, sort_keys=True).encode()).hexdigest()[:16]


def gmsh_version() -> str:
    """gmsh's release, read from its package record without importing it: importing gmsh loads
    its library (and the OpenGL client libraries its wheel links), which a cached model does
    not need. "?" where neither the record nor the module can be read."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("gmsh")
    except PackageNotFoundError:  # gmsh installed without a package record (e.g. from source)
        from .meshing import _import_gmsh_single_threaded

        try:
            gmsh = _import_gmsh_single_threaded()
        except (ImportError, OSError):
            return "?"
        return gmsh.__version__


def cache_path(spec: dict) -> Path:
    """Path of the cache entry of a model built from ``spec``."""
    return cache_dir() / f"femur-{cache_key(spec)}.npz"
