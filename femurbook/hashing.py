"""One recipe for the SHA-256 of named arrays: what identifies a model file, a femur model
and a run.

Each array enters the hash as ``NAME|DTYPE|SHAPE|`` followed by its bytes in C order, so
two arrays with the same bytes but another name, dtype or shape hash apart, and the order
of the pairs is the caller's (sort them for an order-free hash).

``canonical=True`` first writes integers and booleans as little-endian int64 and floats as
little-endian float64, so the same numbers hash alike whatever width or byte order a file
or a platform gave them; anything else (text, objects) enters as the ``repr`` of its list.
"""
from __future__ import annotations

import hashlib
from collections.abc import Iterable

import numpy as np


def _canonical(a: np.ndarray) -> np.ndarray | None:
    """``a`` as <i8 or <f8, or None when it holds no numbers."""
    if a.dtype.kind in "iub":
        return a.astype("<i8")
    if a.dtype.kind == "f":
        return a.astype("<f8")
    return None


def update(h, name: str, array, canonical: bool = False) -> None:
    """Feed one named array into the hash object ``h`` (``hashlib.sha256()``)."""
    a = np.asarray(array)
    if canonical:
        c = _canonical(a)
        if c is None:
            h.update(f"{name}|repr|{a.shape}|".encode() + repr(a.tolist()).encode())
            return
        a = c
    a = np.ascontiguousarray(a)
    h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
    h.update(a.tobytes())


def named_arrays_sha256(named: Iterable[tuple[str, object]], canonical: bool = False) -> str:
    """SHA-256 (64 hex digits) of ``(name, array)`` pairs, in the order given."""
    h = hashlib.sha256()
    for name, array in named:
        update(h, name, array, canonical)
    return h.hexdigest()
