"""The femur's anatomy in an adapted structure: where to look, and the null models.

* :func:`landmark` -- a model's landmark (head centre, shaft axis, neck, ...) or a default;
* :func:`neck_probes`, :func:`wards_probes` -- probe points in the neck (Ward's triangle);
* :func:`shuffled_volumes`, :func:`density_minimum_null`, :func:`bar_groups_null` -- the null
  models: the same bone dealt out at random over the same ground structure;
* :func:`anatomy_null_models` -- every anatomy check of the summary against its null model.

Femur frame, mm: origin at the head centre, z along the shaft (proximal), x medial.
"""
from __future__ import annotations

import numpy as np

from ..errors import FemurbookError, ParameterError
from ..fe.geometry import bar_vectors
from . import regions
from .measures import (
    as_points, bar_angles, bar_groups, groups_by_sign, inside_points, segment_length_in_sphere, unit_vector,
)
from .regions import HEAD_RADIUS, WARDS_PROBE, landmark  # noqa: F401 (landmark: public here)


def neck_probes(nodes, shells, landmarks, probe: float = WARDS_PROBE, spacing: float = 2.0) -> np.ndarray:
    """Probe centres (q, 3) of Ward's region: the neck, in the frontal plane through the head centre
    and the shaft axis (the probes of the summary's Ward's triangle and of its null model).

    The neck is the part of that plane beyond one head radius lateral of the neck centre
    (along the neck axis) and outside the head sphere; a probe is kept where it lies inside
    the bone and more than ``probe`` + 1 mm from the cortex (shell nodes). Needs the
    landmarks ``neck_centre`` and ``neck_direction``; mm throughout.
    """
    from scipy.spatial import cKDTree

    nodes = np.asarray(nodes, float)
    shells = np.asarray(shells, np.int64)
    if not landmarks or "neck_centre" not in landmarks or "neck_direction" not in landmarks:
        return np.zeros((0, 3))
    head = landmark(landmarks, "head_centre", np.zeros(3))
    head_r = landmark(landmarks, "head_radius", HEAD_RADIUS)
    nc, nd = landmark(landmarks, "neck_centre", None), unit_vector(landmark(landmarks, "neck_direction", None))
    axis = unit_vector(landmark(landmarks, "shaft_direction", np.array([0, 0, 1.0])))
    shaft_pt = landmark(landmarks, "shaft_point", head - [40.0, 0.0, 0.0])
    d = head - shaft_pt
    d = d - (d @ axis) * axis
    across = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0.0, 0.0])
    g = np.arange(-4.0 * head_r, 1.0 * head_r + spacing, spacing)
    U, Z = np.meshgrid(g, g)
    cand = head + U.reshape(-1, 1) * across + Z.reshape(-1, 1) * axis
    ok = ((cand - nc) @ nd > -head_r) & (np.linalg.norm(cand - head, axis=1) > head_r)
    surf = np.unique(shells.ravel())
    d_surf, _ = cKDTree(nodes[surf]).query(cand)
    d_any, _ = cKDTree(nodes).query(cand)
    ok &= (d_surf > probe + 1.0) & (d_any < 0.75 * probe)
    ok[ok] = inside_points(cand[ok], nodes, shells)
    return cand[ok]


def wards_probes(nodes, bars, shells, landmarks, active, probe: float = 4.0):
    """Probe centres of a looser Ward's measure and the mask of the bars that can reach them.

    Not the summary's measure (:func:`neck_probes` is): chapter 6 shows that this one, 4 mm
    spheres over a wider box, is met by most shuffled structures. A grid (2.5 mm) of the
    coronal plane through the head centre, from the head down three head radii and across to
    the shaft axis; kept where the point is inside the bone, more than ``probe`` + 1 mm from
    the cortex and outside the head sphere.
    Returns (points (q, 3), mask of ``active`` bars within ``probe`` of their box).
    """
    from scipy.spatial import cKDTree

    nodes = np.asarray(nodes, float)
    bars = np.asarray(bars, np.int64)
    shells = np.asarray(shells, np.int64)
    head = landmark(landmarks, "head_centre", np.zeros(3))
    head_r = landmark(landmarks, "head_radius", HEAD_RADIUS)
    shaft_pt = landmark(landmarks, "shaft_point", np.array([nodes[:, 0].mean(), nodes[:, 1].mean(), 0.0]))
    surf_nodes = np.unique(shells.ravel())
    xs = np.arange(min(shaft_pt[0], 0.0) - 5.0, max(shaft_pt[0], 0.0) + 5.0, 2.5)
    zs = np.arange(head[2] - 3.0 * head_r, head[2] + 0.2 * head_r, 2.5)
    gx, gz = np.meshgrid(xs, zs)
    cand = np.column_stack([gx.ravel(), np.full(gx.size, head[1]), gz.ravel()])
    d_surf, _ = cKDTree(nodes[surf_nodes]).query(cand)
    d_any, _ = cKDTree(nodes).query(cand)
    # inside the bone (near some node), away from the cortex, out of the head sphere
    ok = (d_surf > probe + 1.0) & (d_any < 0.75 * probe) & (np.linalg.norm(cand - head, axis=1) > head_r)
    ok[ok] = inside_points(cand[ok], nodes, shells)
    cand = cand[ok]
    if len(cand) == 0:
        return cand, np.zeros(len(bars), bool)
    return cand, np.asarray(active, bool) & regions.near_box(nodes, bars, cand, probe)


# ------------------------------------------------------------------ null models
# An anatomy check is only as good as the structure it rejects. Each null model keeps
# the bars' volumes (and strain signs) but deals them out at random over the bars of
# the same ground structure and region -- the same amount of bone, with the positions
# (Ward's triangle) or the orientations (the trabecular groups) shuffled. A measured
# structure passes a check when it beats every one of the shuffled ones by a margin.
def shuffled_volumes(volume, region=None, shuffles: int = 20, seed: int = 0) -> np.ndarray:
    """``shuffles`` seeded permutations of the bar volumes (mm³) within ``region``.

    Returns an array (shuffles, m): row k is ``volume`` with the entries inside the
    region mask permuted among themselves (outside unchanged). The total volume of
    every row equals the original's; deterministic for a given seed.
    """
    v = np.asarray(volume, dtype=float)
    if v.ndim != 1 or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise FemurbookError("bar volumes must be a 1D array of finite, non-negative numbers (mm³)")
    if isinstance(shuffles, bool) or not isinstance(shuffles, (int, np.integer)) or shuffles < 1:
        raise ParameterError(f"shuffles must be a whole number >= 1, got {shuffles!r}")
    sel = np.flatnonzero(np.ones(v.size, bool) if region is None else np.asarray(region, bool))
    rng = np.random.default_rng(seed)
    out = np.repeat(v[None, :], shuffles, axis=0)
    for k in range(shuffles):
        out[k, sel] = v[sel[rng.permutation(sel.size)]]
    return out


def _bar_lengths(nodes, bars):
    nodes = as_points(nodes, "nodes")
    bars = np.asarray(bars, dtype=np.int64).reshape(-1, 2)
    _, L = bar_vectors(nodes, bars)
    if np.any(L <= 0):
        raise FemurbookError("a bar joins a node to itself (zero length)")
    return L


def _lengths_in_spheres(nodes, bars, centres, radius: float):
    """Sparse (q, m) matrix: length (mm) of bar j inside the sphere of ``radius`` at centre i."""
    from scipy.sparse import csr_matrix
    from scipy.spatial import cKDTree

    nodes = as_points(nodes, "nodes")
    bars = np.asarray(bars, dtype=np.int64).reshape(-1, 2)
    a, b = nodes[bars[:, 0]], nodes[bars[:, 1]]
    mid, half = 0.5 * (a + b), 0.5 * bar_vectors(nodes, bars)[1]
    reach = radius + (half.max() if half.size else 0.0)
    rows, cols, vals = [], [], []
    tree = cKDTree(mid)
    for i, near in enumerate(tree.query_ball_point(np.asarray(centres, float), reach)):
        near = np.asarray(near, dtype=np.int64)
        if near.size:
            ln = segment_length_in_sphere(a[near], b[near], centres[i], radius)
            keep = ln > 0
            rows.append(np.full(keep.sum(), i)); cols.append(near[keep]); vals.append(ln[keep])
    cat = (lambda x, dt: np.concatenate(x) if x else np.zeros(0, dt))
    return csr_matrix((cat(vals, float), (cat(rows, np.int64), cat(cols, np.int64))),
                      shape=(len(centres), len(bars)))


def density_minimum_null(nodes, bars, area, candidates, radius: float, active=None, shuffles: int = 20,
                         seed: int = 0) -> dict:
    """Ward's-triangle measure (lowest / mean local BV/TV) against shuffled positions.

    The observed ratio is that of :func:`density_minimum`; each null structure deals
    the same bar volumes (effective bars only, removed ones count as empty) at random
    over the given bars. Returns ``observed``, ``null`` (the shuffled ratios),
    ``null_min``, ``null_mean``, and the observed ``minimum``, ``mean`` and ``at``.
    """
    c = as_points(candidates, "candidate points").reshape(-1, 3)
    L = _bar_lengths(nodes, bars)
    vol = np.asarray(area, float) * L
    if active is not None:
        vol = np.where(np.asarray(active, bool), vol, 0.0)
    inside = _lengths_in_spheres(nodes, bars, c, radius)
    sphere = 4.0 / 3.0 * np.pi * radius**3

    def ratio(v):
        bvtv = inside @ (v / L) / sphere
        return bvtv, (bvtv.min() / bvtv.mean() if bvtv.mean() > 0 else float("nan"))

    values, obs = ratio(vol)
    null = np.array([ratio(v)[1] for v in shuffled_volumes(vol, None, shuffles, seed)])
    i = int(np.argmin(values))
    return dict(observed=float(obs), null=null, null_min=float(null.min()), null_mean=float(null.mean()),
                at=c[i], minimum=float(values[i]), mean=float(values.mean()))


def bar_groups_null(nodes, bars, area, strain, active=None, region=None, reference=(0.0, 0.0, 1.0),
                    shuffles: int = 20, seed: int = 0) -> dict:
    """:func:`bar_groups` against shuffled orientations.

    Each null structure deals the (volume, strain sign) pairs of the region's effective
    bars at random over the region's bars: the same bone and the same tension/compression
    split, but in the directions of the ground structure at random. Returns the observed
    groups (``observed``) and, per sign, the shuffled mean angles (``null_angles_deg``:
    {"tension": (shuffles,), "compression": (shuffles,)}, degrees) and the shuffled split itself:
    ``null_bars`` and ``null_volume_mm3`` (mm³), the same per sign and per shuffle.
    """
    L = _bar_lengths(nodes, bars)
    m = len(L)
    keep = np.ones(m, bool) if region is None else np.asarray(region, bool).copy()
    vol = np.asarray(area, float) * L
    e = np.asarray(strain, float)
    if e.shape != (m,):
        raise FemurbookError(f"strain must have one value per bar ({m}), got shape {e.shape}")
    if active is not None:
        vol = np.where(np.asarray(active, bool), vol, 0.0)
    # only the region's bars take part: work on them alone
    sel = np.flatnonzero(keep)
    nodes = as_points(nodes, "nodes")
    sub = np.asarray(bars, dtype=np.int64).reshape(-1, 2)[sel]
    v_sel, e_sel, L_sel = vol[sel], e[sel], L[sel]
    # observed: the effective bars only (a removed bar has no volume, and is not counted either)
    act_sel = None if active is None else np.asarray(active, bool)[sel]
    observed = bar_groups(nodes, sub, v_sel / L_sel, e_sel, active=act_sel, reference=reference)
    # shuffle volume and sign together, over the region's bars (their geometry computed once:
    # each shuffle is bar_groups of the same bars, operation for operation)
    L_sub, ang = bar_angles(nodes, sub, reference)
    every = np.ones(len(sub), bool)
    rng = np.random.default_rng(seed)
    null = {"tension": [], "compression": []}
    split = {"tension": [], "compression": []}
    for _ in range(int(shuffles)):
        perm = rng.permutation(sel.size)
        g = groups_by_sign(ang, (v_sel[perm] / L_sel) * L_sub, e_sel[perm], every if act_sel is None else act_sel[perm])
        for name in null:
            null[name].append(g[name]["mean_angle_deg"])
            split[name].append((g[name]["bars"], g[name]["volume_mm3"]))
    return dict(observed=observed, null_angles_deg={k: np.array(v) for k, v in null.items()},
                null_bars={k: np.array([b for b, _ in v]) for k, v in split.items()},
                null_volume_mm3={k: np.array([w for _, w in v]) for k, v in split.items()})


#: Margins an anatomy check must beat its null model by (every one of the shuffles):
#: angles in degrees, the Ward's-triangle density ratio as a factor.
NULL_MARGINS = {"angle_deg": 10.0, "wards_ratio_factor": 0.9}


def anatomy_null_models(nodes, bars, shells, landmarks, result, load_direction=None,
                        shuffles: int = 20, seed: int = 0, margins: dict = NULL_MARGINS) -> dict:
    """Every anatomy check of :func:`femur_summary` against its null model.

    Checks (each a dict with ``observed``, ``null`` (the shuffled values), ``threshold``
    and ``passes``):

    * ``wards_triangle``: lowest / mean local BV/TV (5 mm probes, :func:`neck_probes`) in
      the neck; passes if below ``wards_ratio_factor`` × the lowest ratio of the
      shuffled-position structures;
    * ``principal_compressive``: compressive bars in the head, volume-weighted mean angle
      to the joint force; passes if ``angle_deg`` below the smallest shuffled angle;
    * ``head_tension_across``: tensile bars in the head cross the joint force: mean angle
      ``angle_deg`` above the largest shuffled angle;
    * ``neck_compression_along_shaft``: compressive bars of the neck (outside the head)
      against the shaft axis (the medial path into the calcar): below by ``angle_deg``;
    * ``principal_tensile``: tensile bars of the neck against the neck axis (the arch
      over the neck): below by ``angle_deg``.

    ``load_direction``: the joint contact force (default: the paper's Table 1).
    Shuffles are seeded: the same inputs give the same verdicts.
    """
    if load_direction is None:
        from ..femur import TABLE1

        load_direction = TABLE1["joint_contact"]
    nodes = np.asarray(nodes, float)
    bars = np.asarray(bars, np.int64)
    eff = result.effective
    area = np.pi * result.bar_radius ** 2
    strain = np.asarray(result.bar_strain, float)
    f = regions.frame(nodes, landmarks)
    axis = f.axis
    mids = 0.5 * (nodes[bars[:, 0]] + nodes[bars[:, 1]])
    in_head = regions.head(mids, f)
    jcf = unit_vector(load_direction)
    da, fa = margins["angle_deg"], margins["wards_ratio_factor"]
    out = {"shuffles": int(shuffles), "seed": int(seed), "margins": dict(margins)}

    probe = WARDS_PROBE
    cand = neck_probes(nodes, shells, landmarks, probe)
    if len(cand) >= 3:
        box = regions.near_box(nodes, bars, cand, probe)
        w = density_minimum_null(nodes, bars[box], area[box], cand, probe, active=eff[box], shuffles=shuffles,
                                 seed=seed)
        thr = fa * w["null_min"]
        out["wards_triangle"] = dict(observed=w["observed"], null=w["null"].tolist(), threshold=thr,
                                     passes=bool(w["observed"] < thr), kind="below", probes=int(len(cand)),
                                     probe_radius_mm=probe, at_mm=[float(v) for v in w["at"]],
                                     minimum_bvtv=w["minimum"], mean_bvtv=w["mean"])
    else:
        out["wards_triangle"] = None

    def angle_check(region, reference, sign, below):
        g = bar_groups_null(nodes, bars, area, strain, active=eff, region=region, reference=reference,
                            shuffles=shuffles, seed=seed)
        obs = g["observed"][sign]["mean_angle_deg"]
        null = g["null_angles_deg"][sign]
        thr = float(null.min() - da) if below else float(null.max() + da)
        ok = bool(np.isfinite(obs) and (obs < thr if below else obs > thr))
        return dict(observed=float(obs), null=null.tolist(), threshold=thr, passes=ok,
                    kind="below" if below else "above", bars=g["observed"][sign]["bars"])

    out["principal_compressive"] = angle_check(in_head, jcf, "compression", True)
    out["head_tension_across"] = angle_check(in_head, jcf, "tension", False)
    neck = regions.neck(mids, f)
    if neck is not None:
        out["neck_compression_along_shaft"] = angle_check(neck, axis, "compression", True)
        out["principal_tensile"] = angle_check(neck, f.neck_direction, "tension", True)
    else:
        out["neck_compression_along_shaft"] = out["principal_tensile"] = None
    return out
