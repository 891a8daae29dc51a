"""The two-node bar (truss) element, in 2D or 3D.

Single-element functions mirror the derivation in chapter 1 (``bar_stiffness``,
``bar_axial``); the vectorised kernels below them act on all bars at once.
"""
from __future__ import annotations

import numpy as np
from .geometry import bar_vectors


def bar_stiffness(xa, xb, E: float, A: float) -> np.ndarray:
    """Global stiffness matrix of one bar, (2d, 2d), N/mm.

    ``xa``, ``xb`` are the end coordinates (mm), ``E`` in MPa, ``A`` in mm².
    k = (E·A/L) [[n nᵀ, −n nᵀ], [−n nᵀ, n nᵀ]] with n the unit vector a → b.
    """
    xa, xb = np.asarray(xa, float), np.asarray(xb, float)
    d = xb - xa
    L = np.linalg.norm(d)
    n = d / L
    nn = np.outer(n, n)
    return E * A / L * np.block([[nn, -nn], [-nn, nn]])


def bar_axial(xa, xb, ua, ub, E: float, A: float) -> tuple[float, float]:
    """Axial strain (extension positive) and axial force (N) of one bar from its end displacements (mm)."""
    xa, xb = np.asarray(xa, float), np.asarray(xb, float)
    d = xb - xa
    L = np.linalg.norm(d)
    strain = float(d @ (np.asarray(ub, float) - np.asarray(ua, float)) / L**2)
    return strain, E * A * strain


def bar_geometry(nodes: np.ndarray, conn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths (m,) in mm and unit direction vectors (m, d) of all bars."""
    d, L = bar_vectors(nodes, conn)
    return L, d / L[:, None]


def bar_unit_matrices(length: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Stiffness of every bar per unit E·A, shape (m, 2d, 2d), 1/mm.

    Multiply by E·A (N) to get each bar's global stiffness matrix.
    """
    nn = direction[:, :, None] * direction[:, None, :] / length[:, None, None]
    d = direction.shape[1]
    out = np.empty((len(nn), 2 * d, 2 * d))
    out[:, :d, :d] = out[:, d:, d:] = nn
    out[:, :d, d:] = out[:, d:, :d] = -nn
    return out


def bar_strains(length: np.ndarray, direction: np.ndarray, u_a: np.ndarray, u_b: np.ndarray) -> np.ndarray:
    """Axial strain of every bar, (m,): ε = n·(u_b − u_a)/L (small displacements)."""
    return np.einsum("ij,ij->i", direction, u_b - u_a) / length
