"""Automatic landmarks of a left femur surface and the femur frame built on them.

Frame (Bergmann et al. 2001, the source of the paper's loads):

* origin at the femoral head centre (least-squares sphere fit to the head);
* z along the shaft axis, a line fitted through centroids of diaphyseal cross-sections,
  pointing proximally;
* x perpendicular to z and parallel to the posterior condylar line, pointing medially;
* y = z x x, pointing anteriorly for a left femur.

Measures reported in that frame: head diameter, length (along z), neck-shaft angle
(3D angle between the neck axis and the distal shaft axis) and anteversion (angle of
the neck axis, projected on the x-y plane, in front of the posterior condylar line).
All lengths in mm, angles in degrees.
"""
from __future__ import annotations

import numpy as np

from ..errors import GeometryError
from ..fe.geometry import triangle_normals
from . import shape_model
from . import surface as _surface

#: adult ranges used as sanity checks (typical adult values widened to the spread of
#: the population around them)
ADULT_RANGES = {
    "neck_shaft_angle": (115.0, 140.0),
    "anteversion": (0.0, 25.0),
    "head_diameter": (38.0, 56.0),
    "length": (380.0, 520.0),
}
#: the femoral head radius (mm) assumed where a femur's landmarks give none: a typical adult
#: head, 46 mm across (the LLP26 mean femur's fitted sphere: 22.8 mm)
HEAD_RADIUS = 23.0


def fit_sphere(points):
    """Least-squares sphere through points (p, 3): (centre (3,), radius, rms residual)."""
    p = np.asarray(points, float)
    a = np.column_stack([2 * p, np.ones(len(p))])
    b = np.sum(p * p, axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    c = sol[:3]
    r = float(np.sqrt(sol[3] + c @ c))
    res = np.linalg.norm(p - c, axis=1) - r
    return c, r, float(np.sqrt(np.mean(res ** 2)))


def _unit(x):
    x = np.asarray(x, float)
    return x / np.linalg.norm(x)


def _perp(u, z):
    return _unit(u - (u @ z) * z)


def plane_section(v, f, point, normal):
    """Segments (s, 2, 3) where the plane through ``point`` with ``normal`` cuts the surface."""
    d = (v - point) @ normal
    df = d[f]
    sign = df > 0
    cut = sign.any(axis=1) & ~sign.all(axis=1)
    segs = []
    fc, dc = f[cut], df[cut]
    for a, b in ((0, 1), (1, 2), (2, 0)):
        crosses = (dc[:, a] > 0) != (dc[:, b] > 0)
        t = dc[:, a] / np.where(crosses, dc[:, a] - dc[:, b], 1.0)
        pts = v[fc[:, a]] + t[:, None] * (v[fc[:, b]] - v[fc[:, a]])
        segs.append(np.where(crosses[:, None], pts, np.nan))
    segs = np.stack(segs, axis=1)  # (c, 3 edges, 3); exactly two edges are crossed
    ok = ~np.isnan(segs[:, :, 0])
    two = segs[ok].reshape(-1, 2, 3)
    return two


def section_centroid(segs):
    """Length-weighted centroid of the perimeter of a cross-section."""
    mid = segs.mean(axis=1)
    w = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)
    return np.average(mid, axis=0, weights=w)


def shaft_axis(v, f, axis, start=0.25, stop=0.75, n=21, iterations=3):
    """Shaft axis through the centroids of cross-sections between fractions
    ``start``-``stop`` of the length: (point on axis (3,), unit direction (3,), centroids)."""
    z = _unit(axis)
    for _ in range(iterations):
        s = v @ z
        lo, hi = s.min(), s.max()
        levels = lo + (hi - lo) * np.linspace(start, stop, n)
        cs = np.array([section_centroid(plane_section(v, f, lev * z, z)) for lev in levels])
        mid = cs.mean(axis=0)
        _, _, vt = np.linalg.svd(cs - mid)
        z = vt[0] if vt[0] @ z > 0 else -vt[0]
    return mid, z, cs


def _head_fit(v, f, top, z):
    """Sphere fit to the femoral head near the most proximal point ``top``."""
    n = vertex_normals(v, f)
    sel = (np.linalg.norm(v - top, axis=1) < 30.0)
    c, r, _ = fit_sphere(v[sel])
    for _ in range(8):
        d = v - c
        dist = np.linalg.norm(d, axis=1)
        radial = np.einsum("ij,ij->i", d / np.maximum(dist, 1e-12)[:, None], n)
        sel = (np.abs(dist - r) < 0.08 * r) & (radial > 0.95)
        if sel.sum() < 20:
            raise GeometryError("could not find a spherical femoral head at the proximal end")
        c, r, rms = fit_sphere(v[sel])
    return c, r, rms, sel


def vertex_normals(v, f):
    fn = triangle_normals(v, f)
    vn = np.zeros_like(v)
    for k in range(3):
        np.add.at(vn, f[:, k], fn)
    return vn / np.maximum(np.linalg.norm(vn, axis=1), 1e-300)[:, None]


def femur_frame(vertices, faces):
    """Landmarks and femur frame of a closed left-femur surface (any position, mm).

    Returns a dict with ``origin`` (3,), ``rotation`` (3, 3) (rows: x, y, z axes in the
    input coordinates) and the landmarks and measures, all in the femur frame.
    """
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    # 1. long axis: principal direction of the surface
    c0 = v.mean(axis=0)
    _, _, vt = np.linalg.svd(v - c0, full_matrices=False)
    axis = vt[0]
    # 2. which end is proximal: the end whose tip region is best fitted by a sphere
    best = None
    for sign in (1.0, -1.0):
        zz = sign * axis
        top = v[np.argmax(v @ zz)]
        try:
            c, r, rms, _ = _head_fit(v, f, top, zz)
        except GeometryError:
            continue
        score = rms / r
        if 15.0 < r < 35.0 and (best is None or score < best[0]):
            best = (score, zz)
    if best is None:
        raise GeometryError("no femoral head found at either end of the surface: is it a femur?")
    zz = best[1]
    # 3. shaft axis through diaphyseal centroids, pointing proximally
    mid, z, centroids = shaft_axis(v, f, zz)
    top = v[np.argmax(v @ z)]
    head_c, head_r, head_rms, head_sel = _head_fit(v, f, top, z)
    # 4. medial direction: from the shaft axis towards the head, perpendicular to z
    x0 = _perp(head_c - mid, z)
    # 5. posterior condylar line: the two most posterior points of the condyles
    s = v @ z
    length = float(s.max() - s.min())
    distal = s < s.min() + 0.12 * length
    x = x0
    for _ in range(10):
        y = np.cross(z, x)
        pd = v[distal]
        centre = pd.mean(axis=0)
        med = (pd - centre) @ x > 0
        p_med = pd[med][np.argmin(pd[med] @ y)]
        p_lat = pd[~med][np.argmin(pd[~med] @ y)]
        x_new = _perp(p_med - p_lat, z)
        if np.allclose(x_new, x, atol=1e-12):
            break
        x = x_new
    y = np.cross(z, x)
    rot = np.vstack([x, y, z])

    def to_frame(p):
        return (np.asarray(p) - head_c) @ rot.T

    vf = to_frame(v)
    # 6. neck axis: from the head centre through the centres of neck cross-sections
    d0 = _unit(to_frame(mid))  # towards the middle of the shaft
    for _ in range(20):
        cs = []
        for k in (1.2, 1.35, 1.5):
            segs = plane_section(vf, f, k * head_r * d0, d0)
            segs = segs[np.linalg.norm(np.cross(segs.mean(axis=1), d0), axis=1) < 1.1 * head_r]
            if len(segs) < 6:
                raise GeometryError("could not find the femoral neck next to the head")
            cs.append(section_centroid(segs))
        neck_c = np.mean(cs, axis=0)
        d_new = _unit(neck_c)
        if np.allclose(d_new, d0, atol=1e-10):
            break
        d0 = d_new
    neck_dir = _unit(-neck_c)  # from the neck towards the head
    nsa = float(np.degrees(np.arccos(np.clip(neck_dir @ np.array([0, 0, -1.0]), -1, 1))))
    anteversion = float(np.degrees(np.arctan2(neck_dir[1], neck_dir[0])))
    zf = vf[:, 2]
    shaft_pt = to_frame(mid)  # a point of the shaft axis (which is parallel to z)
    tip, lat = greater_trochanter(vf, shaft_pt[0], length)
    gt_tip, gt_lat = vf[tip], vf[lat]
    lm = {
        "origin": head_c,
        "rotation": rot,
        "head_centre": np.zeros(3),
        "head_radius": head_r,
        "head_diameter": 2 * head_r,
        "head_fit_rms": head_rms,
        "shaft_point": shaft_pt,
        "shaft_direction": np.array([0.0, 0.0, 1.0]),
        "femoral_offset": float(np.hypot(shaft_pt[0], shaft_pt[1])),
        "neck_centre": neck_c,
        "neck_direction": neck_dir,
        "neck_shaft_angle": nsa,
        "anteversion": anteversion,
        "medial_condyle_posterior": to_frame(p_med),
        "lateral_condyle_posterior": to_frame(p_lat),
        "greater_trochanter_tip": gt_tip,
        "greater_trochanter_lateral": gt_lat,
        "proximal_end": float(zf.max()),
        "distal_end": float(zf.min()),
        "length": float(zf.max() - zf.min()),
        "shaft_centroids": to_frame(centroids),
    }
    return lm


#: the greater trochanter is searched within this fraction of the femur's length below the
#: head centre (the proximal quarter)
TROCHANTER_REGION = 0.25
#: the lateral point of the trochanter is searched within this distance (mm) below its tip
TROCHANTER_DEPTH = 40.0


def greater_trochanter(points, shaft_x: float, length: float):
    """Indices of the greater trochanter's superior tip and most lateral point among ``points``.

    ``points`` (p, 3) are surface points in the femur frame (mm); the trochanter is the
    surface lateral of the shaft axis (x < ``shaft_x``) in the proximal quarter of the
    femur (z > -0.25 ``length``). The tip is its most proximal point; the lateral point is
    its most lateral one within 40 mm below the tip. Ties go to the first point listed.
    The femur frame (``femur_frame``) and the model's abductor and iliotibial-band nodes
    (``loads.apply_loads``) both come from here.
    """
    p = np.asarray(points, float)
    ids = np.flatnonzero((p[:, 0] < shaft_x) & (p[:, 2] > -TROCHANTER_REGION * length))
    if not len(ids):
        raise GeometryError("no surface lateral of the shaft axis in the proximal femur: "
                            "the greater trochanter is missing")
    tip = ids[np.argmax(p[ids, 2])]
    near = ids[p[ids, 2] > p[tip, 2] - TROCHANTER_DEPTH]
    lateral = near[np.argmin(p[near, 0])]
    return int(tip), int(lateral)


def to_frame(points, frame):
    """Coordinates of points (input system) in the femur frame of ``femur_frame``."""
    return (np.asarray(points, float) - frame["origin"]) @ np.asarray(frame["rotation"]).T


def check_ranges(lm, ranges=ADULT_RANGES):
    """Raise GeometryError if a measure is outside the adult range; return the measures."""
    out = {}
    for k, (lo, hi) in ranges.items():
        val = float(lm[k])
        if not lo <= val <= hi:
            raise GeometryError(f"{k.replace('_', ' ')} is {val:.1f}, outside the adult range {lo:g}-{hi:g}")
        out[k] = val
    return out


def shape_variant(b1=0.0, b2=0.0, divisions=6):
    """A coarse femur of the first two shape modes (b in SD) in its own femur frame.

    Returns a dict: vertices (p, 3) mm, faces (f, 3) and the landmark measures
    (neck_shaft_angle, anteversion, head_diameter, length, femoral_offset) and points.
    Pure and quick: the sliders of chapter 4 call it.
    """
    modes = shape_model.check_modes({1: b1, 2: b2})
    v, f = _surface.tessellate(divisions=divisions, modes=modes)
    lm = femur_frame(v, f)
    out = {k: lm[k] for k in ("neck_shaft_angle", "anteversion", "head_diameter", "length", "femoral_offset",
                              "greater_trochanter_tip", "neck_centre", "medial_condyle_posterior",
                              "lateral_condyle_posterior", "shaft_point")}
    out["vertices"] = to_frame(v, lm)
    out["faces"] = f
    return out
