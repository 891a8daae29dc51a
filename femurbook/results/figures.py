"""The figures a run writes (``femurbook run``): the paper's Figures 4, 5 and 6, the convergence
history and the cortical thickness map, as PNG files.

* :data:`FIGURES` -- their file names in order, each with the function that draws it from the
  femur model and the run's ``AdaptationResult`` and its resolution (dpi);
* :func:`write_figures` -- all of them into a folder, off screen (Agg), each atomically;
* :func:`slice_limits` -- the part of the coronal plane Figures 5 and 6 show.

The drawing itself is :mod:`femurbook.results.plots`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import atomic_write
from . import plots, regions

#: The iterations Figure 5 shows (-1: the converged one), as in the paper.
FIGURE5_STATES = (0, 1, 5, -1)
#: PNG options: zlib level 1 writes these line drawings faster than the default 6 and, for the
#: slices, smaller (the pixels are the same).
PNG_OPTIONS = {"pil_kwargs": {"compress_level": 1}}


def slice_limits(landmarks):
    """Plane limits ((x0, x1), (z0, z1)) (mm) of the proximal femur in the coronal plane: the x and
    z sides of :func:`femurbook.results.regions.proximal_box`."""
    lo, hi = regions.proximal_box(landmarks)
    return ((float(lo[0]), float(hi[0])), (float(lo[2]), float(hi[2])))


def _plane(model):
    lm = getattr(model, "landmarks", {}) or {}
    return (np.asarray(lm.get("head_centre", np.zeros(3)), float), plots.proximal_plane_normal(lm),
            slice_limits(lm))


def zones_figure(model, result):
    """Figure 4: the mechanostat zones of the run's parameters."""
    return plots.mechanostat_zones(result.params.mechanostat)


def slices_figure(model, result):
    """Figure 5: the coronal slice at the iterations of :data:`FIGURE5_STATES` that the run has."""
    import matplotlib.pyplot as plt

    centre, normal, lim = _plane(model)
    states = [s for s in FIGURE5_STATES if s == -1 or s <= result.iterations]
    fig, axes = plt.subplots(1, len(states), figsize=(3.6 * len(states), 5.2))
    labels = {0: "original", 1: "1st iteration", 5: "5th iteration", -1: f"converged ({result.iterations})"}
    for ax, s in zip(np.atleast_1d(axes), states):
        plots.coronal_slice(model.nodes, model.bars, result.bar_radius_at(s), model.shells,
                            result.shell_thickness_at(s), centre=centre, normal=normal, ax=ax, title=labels[s],
                            limits=lim, params=result.params)
    fig.tight_layout()
    return fig


def tension_compression_figure(model, result):
    """Figure 6: the converged slice, bars in tension and bars in compression."""
    import matplotlib.pyplot as plt

    centre, normal, lim = _plane(model)
    fig, axes = plt.subplots(1, 2, figsize=(8, 5.2))
    for ax, show in zip(axes, ("tension", "compression")):
        plots.coronal_slice(model.nodes, model.bars, result.bar_radius, model.shells, result.shell_thickness,
                            centre=centre, normal=normal, strain=result.bar_strain, show=show, ax=ax,
                            title=f"converged: bars in {show}", limits=lim, params=result.params)
    fig.tight_layout()
    return fig


def convergence_figure(model, result):
    """The convergence history (effective bars, volumes, fraction changing, strains)."""
    return plots.convergence_history(result.history, params=result.params)


def thickness_figure(model, result):
    """The converged cortical thickness on the femur surface (None without shells)."""
    if not len(model.shells):
        return None
    return plots.cortical_thickness_map(model.nodes, model.shells, result.shell_thickness)


#: (file name, function drawing it, dpi) of every figure of a run, in the order they are written.
FIGURES = (
    ("fig4_mechanostat_zones.png", zones_figure, 120),
    ("fig5_coronal_slices.png", slices_figure, 130),
    ("fig6_tension_compression.png", tension_compression_figure, 130),
    ("convergence.png", convergence_figure, 110),
    ("cortical_thickness.png", thickness_figure, 110),
)


def write_figure(out, name: str, draw, dpi: float, model, result) -> bool:
    """Draw one figure (``draw(model, result)``) and write it as ``out/name``; False if it has nothing to show."""
    import matplotlib.pyplot as plt

    fig = draw(model, result)
    if fig is None:
        return False
    try:
        atomic_write(Path(out) / name, fig, dpi=dpi, **PNG_OPTIONS)
    finally:
        plt.close(fig)
    return True


def write_figures(out, model, result) -> list[str]:
    """Write the run's figures (:data:`FIGURES`) into the folder ``out`` off screen (Agg);
    returns their file names. A notebook's inline backend (off screen already) is left
    alone: switched away and back it would show no more figures. Any other backend is
    restored afterwards."""
    import matplotlib
    import matplotlib.pyplot as plt

    def all_figures():
        return [name for name, draw, dpi in FIGURES if write_figure(out, name, draw, dpi, model, result)]

    previous = matplotlib.get_backend()
    if "inline" in previous.lower():
        return all_figures()
    plt.switch_backend("Agg")
    try:
        return all_figures()
    finally:
        plt.switch_backend(previous)
