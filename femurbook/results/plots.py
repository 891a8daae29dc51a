"""Figures of the paper and of a run: Figure 4 (zones), Figures 5 and 6 (coronal slices),
convergence history, cortical thickness map. Matplotlib only; every function takes an
optional ``ax`` and returns the figure, so chapters and the CLI share them.

Each figure is drawn for the web book's column, about 750 px (7.5 in at 100 dpi) wide: no wider
than :data:`COLUMN_WIDTH`, no text smaller than :data:`SMALLEST_FONT`, legends beside the data."""
from __future__ import annotations

import numpy as np

from ..method.mechanostat import PAPER, AdaptationParameters, Mechanostat, effective_bars


#: the widest figure (in) the book's column shows at its natural size
COLUMN_WIDTH = 8.0
#: the smallest font (pt) of any text in a figure
SMALLEST_FONT = 9


def _plt():
    import matplotlib.pyplot as plt

    return plt


# ------------------------------------------------------------------ Figure 4
ZONE_COLOURS = {"dead": "#7f7f7f", "resorption": "#d62728", "lazy": "#2ca02c", "apposition": "#1f77b4"}


def mechanostat_zones(mechanostat: Mechanostat = PAPER.mechanostat, ax=None, strain_range=(10e-6, 40000e-6),
                      show_rule: bool = True):
    """Figure 4: the zones of absolute strain (µε, log axis) and, above them, the factor
    A(i+1)/A(i) = |ε|/ε(target) the rule applies (1 in the lazy zone)."""
    plt = _plt()
    if ax is None:
        fig, ax = plt.subplots(figsize=(COLUMN_WIDTH, 3.8))
    fig = ax.figure
    m = mechanostat
    ue = 1e6
    lo, hi = strain_range
    edges = [lo, m.resorption_strain, m.lazy_zone[0], m.lazy_zone[1], hi]
    for name, a, b in zip(m.ZONES, edges[:-1], edges[1:]):
        ax.axvspan(a * ue, b * ue, color=ZONE_COLOURS[name], alpha=0.18, lw=0)
        ax.text(np.sqrt(a * b) * ue, 0.04, name if name != "dead" else "dead\nzone", ha="center", va="bottom",
                transform=ax.get_xaxis_transform(), fontsize=9, color=ZONE_COLOURS[name])
    for value, label, style in ((m.target_strain, "target", "-"), (m.yield_strain, "microdamage", ":"),
                                (m.fracture_strain, "fracture", ":")):
        if lo < value < hi:
            ax.axvline(value * ue, color="k", ls=style, lw=1)
            right = np.log(value / lo) / np.log(hi / lo) > 0.8   # near the right edge: the label goes left
            ax.text(value * ue, 0.6 if right else 0.97,       # a right-hand label below the rule's line
                    f"{label} \n{value * ue:,.0f} µε " if right else f" {label}\n {value * ue:,.0f} µε",
                    va="top", ha="right" if right else "left", multialignment="right" if right else "left",
                    fontsize=SMALLEST_FONT, transform=ax.get_xaxis_transform())
    ax.set_xscale("log")
    ax.set_xlim(lo * ue, hi * ue)
    ax.set_xlabel("absolute strain |ε| (µε)")
    if show_rule:
        e = np.geomspace(lo, hi, 600)
        ax.plot(e * ue, m.area_factor(e), color="k", lw=1.6, label="A(i+1)/A(i) before limits")
        ax.set_yscale("log")
        ax.set_ylabel("area factor A(i+1)/A(i)")
        ax.legend(loc="upper left", fontsize=SMALLEST_FONT, bbox_to_anchor=(0.0, 0.85))
    else:
        ax.set_yticks([])
    ax.set_title("The mechanostat zones (the project's reading of the paper's Figure 4)", fontsize=11)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------ Figures 5 and 6
def _plane_axes(normal):
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    if abs(n[1]) > 0.9:          # coronal: draw x to the right, z up
        e1 = np.array([1.0, 0, 0])
    else:
        e1 = np.cross([0, 0, 1.0], n) if abs(n[2]) < 0.9 else np.array([1.0, 0, 0])
    e1 = e1 - (e1 @ n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    if e2[2] < 0:
        e2 = -e2
    return n, e1, e2


def proximal_plane_normal(landmarks) -> np.ndarray:
    """Normal of the plane that holds the head centre and the shaft axis (femur frame).

    This is the frontal section anatomists cut through the proximal femur: it passes
    through the head, the neck and the middle of the shaft. The frame's y = 0 plane
    would miss the shaft axis by the head's anterior offset (about 8 mm for LLP26)
    and graze the shaft wall instead of cutting it across.
    """
    c = np.asarray(landmarks.get("head_centre", np.zeros(3)), float)
    p = np.asarray(landmarks.get("shaft_point", c - [40.0, 0.0, 0.0]), float)
    z = np.asarray(landmarks.get("shaft_direction", [0.0, 0.0, 1.0]), float)
    z = z / np.linalg.norm(z)
    d = c - p
    d = d - (d @ z) * z
    if np.linalg.norm(d) < 1e-9:
        return np.array([0.0, 1.0, 0.0])
    n = np.cross(z, d / np.linalg.norm(d))
    return n if n[1] >= 0 else -n


def _segments(ax, segs, widths, colours, zorder):
    """Line segments (k, 2, 2) with a width (pt) each and an RGB colour that follows from the
    width, drawn as one path per distinct width in the order the widths first appear: what a
    LineCollection draws, without one matplotlib Path per segment (a paper-scale slice holds
    ~10⁴; the widths come from the discrete sections, so there are few). The axes' limits
    are not updated (the caller sets them)."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path

    if not len(segs):
        return
    segs, colours = np.asarray(segs, float), np.asarray(colours, float)
    w, first, group = np.unique(np.asarray(widths, float), return_index=True, return_inverse=True)
    by_group = np.argsort(group.ravel(), kind="stable")
    parts = np.split(segs[by_group], np.cumsum(np.bincount(group.ravel(), minlength=len(w)))[:-1])
    for g in np.argsort(first):
        codes = np.tile([Path.MOVETO, Path.LINETO], len(parts[g]))
        patch = PathPatch(Path(parts[g].reshape(-1, 2), codes), fill=False, lw=w[g], edgecolor=colours[first[g]],
                          zorder=zorder, capstyle="butt")
        patch.set_in_layout(False)  # inside the axes, whose limits are set: tight_layout need not measure it
        ax.add_artist(patch)


def coronal_slice(nodes, bars, radius, shells=None, thickness=None, *, centre=(0.0, 0.0, 0.0),
                  normal=(0.0, 1.0, 0.0), width: float = 5.0, strain=None, show: str = "all",
                  params: AdaptationParameters = PAPER, ax=None, title=None, limits=None, linewidth: float = 3.0):
    """A slice ``width`` mm thick through ``centre`` (Figure 5; with ``strain`` and ``show``
    "tension"/"compression", Figure 6).

    Effective bars whose midpoint lies in the slab are drawn projected on the plane, line
    width and grey level scaled by area (darker = larger); the cortex is drawn as the
    edges of the shells in the slab, width by thickness, in grey. ``params``: the run's
    :class:`~femurbook.method.mechanostat.AdaptationParameters`; they decide which bars are
    effective (:func:`~femurbook.method.mechanostat.effective_bars`) and the largest radius and
    thickness the shading is scaled to.
    ``limits``: ((x0, x1), (y0, y1)) in plane coordinates (mm).
    """
    plt = _plt()
    if ax is None:
        fig, ax = plt.subplots(figsize=(5, 6))
    fig = ax.figure
    X = np.asarray(nodes, float)
    n, e1, e2 = _plane_axes(normal)
    c = np.asarray(centre, float)
    P = np.column_stack([(X - c) @ e1, (X - c) @ e2])
    dist = (X - c) @ n
    bars = np.asarray(bars)
    r = np.asarray(radius, float)
    mid = 0.5 * (dist[bars[:, 0]] + dist[bars[:, 1]])
    sel = (np.abs(mid) <= 0.5 * width) & effective_bars(r, params)
    max_radius, max_thickness = params.bar_radius.maximum, params.shell_thickness.maximum
    if strain is not None and show != "all":
        e = np.asarray(strain, float)
        sel &= (e > 0) if show == "tension" else (e < 0)
    if shells is not None and len(shells):
        sh = np.asarray(shells)
        t = np.asarray(thickness, float)
        cm = dist[sh].mean(axis=1)
        ss = np.abs(cm) <= 0.5 * width
        segs = np.concatenate([P[sh[ss]][:, [0, 1]], P[sh[ss]][:, [1, 2]], P[sh[ss]][:, [2, 0]]])
        lw = np.tile(0.3 + 2.5 * t[ss] / max_thickness, 3)
        _segments(ax, segs, lw, np.full((len(segs), 3), 0.55), zorder=1)
    if sel.any():
        a = (r[sel] / max_radius) ** 2
        order = np.argsort(a)            # large bars on top
        segs = P[bars[sel]][order]
        grey = np.clip(0.85 - 0.85 * np.sqrt(a[order]), 0, 0.85)
        colours = np.repeat(grey[:, None], 3, axis=1)
        if show == "tension":
            colours = np.column_stack([np.full_like(grey, 0.85), grey * 0.6, grey * 0.6])
        elif show == "compression":
            colours = np.column_stack([grey * 0.6, grey * 0.6, np.full_like(grey, 0.85)])
        _segments(ax, segs, 0.15 + linewidth * np.sqrt(a[order]), colours, zorder=2)
    if limits is None:
        inslab = np.abs(dist) <= 0.5 * width
        pts = P[inslab] if inslab.any() else P
        limits = ((pts[:, 0].min() - 2, pts[:, 0].max() + 2), (pts[:, 1].min() - 2, pts[:, 1].max() + 2))
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    if title:
        ax.set_title(title, fontsize=10)
    return fig


# ------------------------------------------------------------------ history
def convergence_history(history: dict, paper=None, axes=None, params: AdaptationParameters = PAPER):
    """Four panels over the iterations: effective bars, volumes, fraction unchanged, strains."""
    plt = _plt()
    if axes is None:
        fig, axes = plt.subplots(2, 2, figsize=(COLUMN_WIDTH, 6.5), sharex=True)
    axes = np.asarray(axes).ravel()
    fig = axes[0].figure
    it = np.asarray(history["iteration"])
    ax = axes[0]
    ax.plot(it, history["effective_bars"], "o-", ms=3)
    ax.set_ylabel("effective bars")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4))
    if paper and "effective_bars" in paper:
        ax.axhline(paper["effective_bars"], color="0.5", ls="--", lw=1, label="paper")
        ax.legend(fontsize=SMALLEST_FONT)
    ax = axes[1]
    ax.plot(it, history["trabecular_volume_mm3"], "o-", ms=3, label="trabecular ΣA·L")
    if np.any(np.asarray(history["cortical_volume_mm3"]) > 0):
        ax.plot(it, history["cortical_volume_mm3"], "s-", ms=3, label="cortical Σt·area")
    ax.set_ylabel("volume (mm³)")
    ax.set_yscale("log")
    ax.legend(fontsize=SMALLEST_FONT)
    ax = axes[2]
    ax.plot(it[1:], 1 - np.asarray(history["bars_unchanged"])[1:], "o-", ms=3, label="bars changing section")
    sh = 1 - np.asarray(history["shells_unchanged"])[1:]
    if np.any(sh > 0):
        ax.plot(it[1:], sh, "s-", ms=3, label="shells changing section")
    ax.plot(it[1:], np.asarray(history["effective_change"])[1:], "^-", ms=3, label="effective bar count change")
    ax.axhline(1 - params.unchanged_fraction, color="C0", ls=":", lw=1)  # the convergence thresholds
    ax.axhline(params.effective_change, color="C2", ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_ylabel("fraction")
    ax.set_xlabel("iteration")
    ax.legend(fontsize=SMALLEST_FONT, loc="lower left")   # the fractions fall from the top left
    ax = axes[3]
    ue = 1e6
    ax.fill_between(it, np.asarray(history["bar_strain_p05"]) * ue, np.asarray(history["bar_strain_p95"]) * ue,
                    alpha=0.25, label="bars 5–95 %")
    ax.plot(it, np.asarray(history["bar_strain_p50"]) * ue, "-", label="bars median")
    if np.any(np.isfinite(np.asarray(history["shell_strain_p50"], float))):
        ax.plot(it, np.asarray(history["shell_strain_p50"]) * ue, "--", label="shells median")
    ax.axhspan(*(ue * e for e in params.mechanostat.lazy_zone), color="#2ca02c", alpha=0.15, label="lazy zone")
    ax.set_yscale("log")
    ax.set_ylabel("|strain| (µε)")
    ax.set_xlabel("iteration")
    ax.legend(fontsize=SMALLEST_FONT)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------ cortex
def cortical_thickness_map(nodes, shells, thickness, views=("anterior", "posterior", "medial"), vmax=None,
                           fig=None):
    """Shells coloured by thickness (mm) on the femur surface, seen from the front, back and side.

    Femur frame: x medial, y anterior, z proximal. Each view projects the triangles on
    its plane and paints them back to front (no 3D engine needed).
    """
    from matplotlib.collections import PolyCollection

    plt = _plt()
    X = np.asarray(nodes, float)
    tri = X[np.asarray(shells)]
    t = np.asarray(thickness, float)
    # (horizontal axis, its sign, depth axis towards the viewer)
    setup = {"anterior": (0, -1.0, 1), "posterior": (0, 1.0, -1), "medial": (1, 1.0, 0), "lateral": (1, -1.0, -2)}
    if fig is None:
        fig, axes = plt.subplots(1, len(views), figsize=(min(2.2 * len(views) + 1.2, COLUMN_WIDTH), 7))
    else:
        axes = fig.subplots(1, len(views))
    axes = np.atleast_1d(axes)
    cmap = plt.get_cmap("viridis")
    norm = plt.Normalize(0, vmax if vmax is not None else max(float(t.max()), 1e-9))
    for ax, name in zip(axes, views):
        h, sign, depth = setup[name]
        dsign = -1.0 if depth < 0 else 1.0
        dax = abs(depth) if depth != -2 else 0
        d = dsign * tri[:, :, dax].mean(axis=1)
        order = np.argsort(d)                      # far first
        poly = np.stack([sign * tri[:, :, h], tri[:, :, 2]], axis=2)[order]
        ax.add_collection(PolyCollection(poly, facecolors=cmap(norm(t[order])), edgecolors="face", linewidths=0.2))
        ax.set_xlim(poly[:, :, 0].min() - 3, poly[:, :, 0].max() + 3)
        ax.set_ylim(poly[:, :, 1].min() - 3, poly[:, :, 1].max() + 3)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(name)
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=list(axes), shrink=0.6, label="cortical thickness (mm)")
    return fig


# --------------------------------------------------------------------------- studies
def study_scatter(rows, factors, outputs, labels=None):
    """Each output (rows of panels) against each factor (columns) of a study's table; None if nothing to plot.

    ``rows``: the table as dicts (``femurbook.pipeline.study.collect``); only finished runs are drawn.
    ``labels``: {column: (axis label with its unit, scale)}, a value drawn as value·scale (e.g. a
    strain in µε: 1e6); a column without one is labelled with its name.
    """
    labels = labels or {}
    ok = [r for r in rows if r.get("state") == "done"]
    factors = [f for f in factors if len({r[f] for r in ok}) > 1]
    if not ok or not factors or not outputs:
        return None
    plt = _plt()
    fig, axes = plt.subplots(len(outputs), len(factors), figsize=(min(2.6 * len(factors) + 1.2, COLUMN_WIDTH),
                                                                   1.9 * len(outputs) + 0.6),
                             squeeze=False, sharex="col")
    for j, f in enumerate(factors):
        x_label, x_scale = labels.get(f, (f, 1.0))
        x = np.array([float(r[f]) for r in ok]) * x_scale
        for i, o in enumerate(outputs):
            ax = axes[i, j]
            y_label, y_scale = labels.get(o, (o.replace("groups.head_vs_joint_force.", "head ").replace(".", " "), 1.0))
            y = np.array([float(r[o]) for r in ok]) * y_scale
            ax.plot(x, y, "o", ms=4, color="C0")
            # mean of y at each level: the main effect of the factor
            lv = np.unique(x)
            if len(lv) < len(x):
                ax.plot(lv, [np.nanmean(y[x == v]) for v in lv], "-", color="C1", lw=1)
            if i == len(outputs) - 1:
                ax.set_xlabel(x_label)
            if j == 0:
                ax.set_ylabel(y_label, fontsize=SMALLEST_FONT)
            ax.tick_params(labelsize=SMALLEST_FONT)
    fig.tight_layout()
    return fig


def sensitivity_ranking(src_rows, ax=None):
    """Horizontal bars of the standardised regression coefficients (one group per output); None if empty."""
    if not src_rows:
        return None
    plt = _plt()
    outputs = list(dict.fromkeys(r["output"] for r in src_rows))
    factors = list(dict.fromkeys(r["factor"] for r in src_rows))
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 0.36 * len(outputs) * len(factors) + 1.4))
    else:
        fig = ax.figure
    h = 0.8 / len(factors)
    for j, f in enumerate(factors):
        ys, vals = [], []
        for i, o in enumerate(outputs):
            v = [r["src"] for r in src_rows if r["output"] == o and r["factor"] == f]
            if v:
                ys.append(i + j * h)
                vals.append(v[0])
        ax.barh(ys, vals, height=h, label=f, color=f"C{j % 10}")
    ax.set_yticks(np.arange(len(outputs)) + 0.4 - h / 2)
    ax.set_yticklabels([o.replace("groups.head_vs_joint_force.", "head ") for o in outputs], fontsize=SMALLEST_FONT)
    ax.axvline(0, color="k", lw=0.6)
    ax.set_xlabel("standardised regression coefficient")
    ax.set_ylabel("study output")
    ax.invert_yaxis()
    ax.legend(fontsize=SMALLEST_FONT, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    return fig


def outline_xz(vertices, faces, ax=None, **kw):
    """Draw the coronal (x-z) silhouette of a surface (mm, femur frame) on a matplotlib axis."""
    from matplotlib.collections import PolyCollection

    ax = ax or _plt().gca()
    tri = vertices[faces][:, :, [0, 2]]
    ax.add_collection(PolyCollection(tri, facecolor=kw.pop("color", "0.8"), edgecolor="none", **kw))
    ax.set_aspect("equal")
    ax.autoscale_view()
    return ax
