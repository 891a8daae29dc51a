"""Bars in the plane: ground structures, the plane bar structure and the mechanostat on it.

* :func:`ground_structure` -- every node joined to its k nearest neighbours
  (:func:`femurbook.method.network.knn_bars`) or all pairs within a radius, keeping only bars
  that lie inside the domain;
* :func:`bar_structure` -- the plane :class:`~femurbook.Structure` of those bars (with an
  optional stiff "cortex" along the outline);
* :func:`plane_parameters`, :func:`adapt_plane` -- the paper's loop
  (:func:`femurbook.method.adaptation.adapt`) in the plane;
* :func:`adapted_crane` -- the pure function behind chapter 3's widget.

Units: mm, N, MPa; strains plain (not microstrain).
"""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..fe.material import E_BONE
from ..fe.structure import Structure
from ..method.adaptation import adapt
from ..method.mechanostat import PAPER, Mechanostat, bar_area
from ..method.sections import SizeLimits
from ..method.network import knn_bars, radius_bars
from .domains import Domain
from .problem import PlaneProblem, crane_problem


def ground_structure(nodes, domain: Domain, k: int | None = 16, radius: float | None = None) -> np.ndarray:
    """Candidate bars inside the domain: each node to its ``k`` nearest neighbours, or (with
    ``radius``, mm; ``k=None``) every pair closer than ``radius``.  Bars leaving a non-convex
    domain are removed."""
    if (k is None) == (radius is None):
        raise ParameterError("give either k (nearest neighbours) or radius (all pairs within it), not both")
    bars = knn_bars(nodes, k) if radius is None else radius_bars(nodes, radius)
    return bars[domain.bars_inside(nodes, bars)]


def bar_structure(problem: PlaneProblem, bars, area=np.pi * 0.01, E: float = E_BONE,
                  cortex_E: float | None = None):
    """Plane :class:`~femurbook.Structure` of the problem's ``bars``; with ``cortex_E`` the
    mesh outline is added as extra "cortex" bars of modulus ``cortex_E`` (those already in
    ``bars`` are stiffened instead), standing for the cortical shell of the 3D model."""
    bars = np.asarray(bars, np.int64)
    Ev = np.full(len(bars), float(E))
    if cortex_E is not None:
        outline = np.sort(problem.boundary, axis=1)
        key = lambda a: a[:, 0] * len(problem.nodes) + a[:, 1]
        have = np.isin(key(np.sort(bars, axis=1)), key(outline))
        Ev[have] = cortex_E
        extra = outline[~np.isin(key(outline), key(np.sort(bars, axis=1)))]
        bars = np.vstack([bars, extra])
        Ev = np.concatenate([Ev, np.full(len(extra), float(cortex_E))])
    s = Structure(problem.nodes)
    s.add_bars(bars, area, E=Ev)
    s.fix(problem.fixed, "all")
    loaded = np.flatnonzero(np.any(problem.load != 0, axis=1))
    s.add_load(loaded, problem.load[loaded])
    return s


def knn_cantilever(nx: int = 13, ny: int = 7, load: float = -12.0) -> Structure:
    """A plane 24 × 12 mm cantilever: a kNN ground structure (16 neighbours, bars of radius 0.1 mm)
    on an ``nx`` × ``ny`` grid, fixed on the left edge, a point load ``load`` (N, along y) at
    mid-height of the right edge. The small standard problem of the adaptation tests and benchmarks."""
    x, y = np.meshgrid(np.linspace(0, 24, nx), np.linspace(0, 12, ny))
    pts = np.column_stack([x.ravel(), y.ravel()])
    s = Structure(pts)
    s.add_bars(knn_bars(pts, 16), area=np.pi * 0.01)
    s.fix(np.flatnonzero(pts[:, 0] == 0))
    s.add_load(np.flatnonzero((pts[:, 0] == 24) & (pts[:, 1] == 6)), [0.0, load])
    return s


def plane_parameters(min_radius: float = 0.05, **changes):
    """The paper's adaptation parameters with a smaller minimum radius for plane demos.

    Every bar that is not removed costs at least the minimum area; in a plane model with a
    modest load that floor is a visible share of the volume (about 7 % for the default crane
    at the paper's 0.1 mm), so the chapter uses ``min_radius`` mm with the near-zero radius
    kept at 1/100 of it -- which keeps the paper's regeneration threshold of 2.5 (250 µε at
    the minimum area) consistent.  Everything else is the paper's.
    """
    lim = SizeLimits(min_radius, PAPER.bar_radius.maximum, PAPER.bar_radius.sections, near_zero=min_radius / 100)
    return PAPER.replace(bar_radius=lim, initial_bar_radius=min_radius, **changes)


def adapt_plane(problem: PlaneProblem, bars, params=None, cortex_E: float | None = None):
    """Run the mechanostat loop (:func:`femurbook.method.adaptation.adapt`) on the problem's bars.

    Returns ``(structure, result, solution)``: the plane Structure sized as the last state,
    the :class:`~femurbook.method.adaptation.AdaptationResult` and the solve of that last state."""
    s = bar_structure(problem, bars, cortex_E=cortex_E)
    res = adapt(s, params or plane_parameters(), progress=False)
    return s, res, s.solve()


def adapted_crane(load_angle_deg: float = 0.0, target_strain: float = 1250e-6, load: float = 100.0,
                  size: float = 5.0, k: int = 16) -> dict:
    """The widget's pure function: adapt the default crane for a tip load turned by
    ``load_angle_deg`` (0 = straight down, positive towards +x) at ``target_strain``.

    The lazy zone keeps its width relative to the target (the paper's 1000-1500 µε around
    1250 µε, i.e. ±20 %).  Returns a dict: nodes, bars, radius (mm), area (mm²), force (N),
    effective (mask), iterations, converged, volume (mm³), effective_history, problem.
    """
    if not (np.isfinite(load_angle_deg) and -90.0 <= load_angle_deg <= 90.0):
        raise ParameterError(f"load angle must lie between -90° and 90°, got {load_angle_deg!r}")
    t = float(target_strain)
    if not (200e-6 < 0.8 * t and 1.2 * t < 0.02):
        raise ParameterError(f"target strain {target_strain!r} out of range (about 500 to 10,000 µε)")
    mech = Mechanostat(target_strain=t, lazy_zone=(0.8 * t, 1.2 * t))
    prob = crane_problem(size=size, load=load, load_angle_deg=load_angle_deg)
    bars = ground_structure(prob.nodes, prob.domain, k=k)
    s, res, sol = adapt_plane(prob, bars, plane_parameters(mechanostat=mech))
    r = res.bar_radius
    return {"nodes": prob.nodes, "bars": bars, "radius": r, "area": bar_area(r), "force": sol.bar_force,
            "strain": sol.bar_strain, "effective": res.effective, "iterations": res.iterations,
            "converged": res.converged, "volume": float(res.history["trabecular_volume_mm3"][-1]),
            "effective_history": np.asarray(res.history["effective_bars"]), "problem": prob}
