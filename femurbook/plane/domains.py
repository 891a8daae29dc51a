"""Plane domains: regions made of discs and polygons, Culmann's crane and a coronal femur outline.

* :class:`Domain` -- the union of :class:`Disc` and :class:`Polygon` shapes, with a point
  test, a signed distance, its outline as one polygon, and a test that a bar stays inside
  (non-convex domains need it);
* :func:`crane_domain` -- a curved (Fairbairn) crane;
* :func:`femur_domain` -- a parametric coronal outline of the proximal femur.

Units: mm.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import GeometryError, ParameterError
from ..femur.landmarks import HEAD_RADIUS


@dataclass(frozen=True)
class Disc:
    centre: tuple
    radius: float

    def contains(self, p, tol=0.0):
        c = np.asarray(self.centre, float)
        return np.linalg.norm(p - c, axis=-1) <= self.radius + tol

    def distance(self, p):
        """Signed distance (negative inside), mm."""
        return np.linalg.norm(p - np.asarray(self.centre, float), axis=-1) - self.radius


@dataclass(frozen=True)
class Polygon:
    vertices: np.ndarray  # (v, 2), counter-clockwise

    def contains(self, p, tol=0.0):
        from matplotlib.path import Path

        shape = p.shape[:-1]
        q = p.reshape(-1, 2)
        inside = Path(self.vertices).contains_points(q)
        if tol > 0:  # points on the boundary within tol count as inside
            out = np.flatnonzero(~inside)
            for chunk in np.array_split(out, max(1, len(out) // 20000)):
                inside[chunk] = _distance_to_polyline(q[chunk], np.asarray(self.vertices, float)) <= tol
        return inside.reshape(shape)

    def distance(self, p):
        """Signed distance (negative inside), mm."""
        q = p.reshape(-1, 2)
        d = _distance_to_polyline(q, np.asarray(self.vertices, float))
        return np.where(self.contains(q), -d, d).reshape(p.shape[:-1])


def _distance_to_polyline(p, v):
    a, b = v, np.roll(v, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("pvk,vk->pv", p[:, None, :] - a[None], ab) / np.einsum("vk,vk->v", ab, ab), 0, 1)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None, :] - closest, axis=2).min(axis=1)


@dataclass
class Domain:
    """A plane region: the union of ``shapes`` (:class:`Disc` and :class:`Polygon`), mm."""

    shapes: list
    name: str = "domain"
    landmarks: dict = field(default_factory=dict)
    fillet: float = 0.0  # mm: concave corners of the union are rounded when meshed

    def contains(self, points, tol: float = 1e-6) -> np.ndarray:
        """True for points inside (or within ``tol`` mm of) the domain."""
        p = np.asarray(points, dtype=float)
        out = np.zeros(p.shape[:-1], bool)
        for s in self.shapes:
            out |= s.contains(p, tol)
        return out

    def distance(self, points, fillet: float = 0.0) -> np.ndarray:
        """Signed distance to the union of the shapes (negative inside), mm; with ``fillet``
        (mm) the union is smoothed (a polynomial smooth minimum), rounding concave corners."""
        p = np.asarray(points, dtype=float)
        d = None
        for s in self.shapes:
            ds = s.distance(p)
            if d is None:
                d = ds
            elif fillet > 0:
                h = np.maximum(fillet - np.abs(d - ds), 0.0) / fillet
                d = np.minimum(d, ds) - 0.25 * fillet * h * h
            else:
                d = np.minimum(d, ds)
        return d

    def outline(self, resolution: float, fillet: float = 0.0) -> np.ndarray:
        """The boundary of the union as one counter-clockwise polygon (v, 2), traced as the zero
        level of :meth:`distance` on a grid of ``resolution`` mm."""
        import contourpy

        if len(self.shapes) == 1 and isinstance(self.shapes[0], Polygon) and fillet == 0:
            return np.asarray(self.shapes[0].vertices, float)
        lo, hi = self.bounds()
        pad = 2 * resolution + fillet
        xs = np.arange(lo[0] - pad, hi[0] + pad, resolution)
        ys = np.arange(lo[1] - pad, hi[1] + pad, resolution)
        X, Y = np.meshgrid(xs, ys)
        D = self.distance(np.stack([X, Y], axis=-1), fillet)
        lines = contourpy.contour_generator(X, Y, D).lines(0.0)
        if not lines:
            raise GeometryError(f"the {self.name} domain has no boundary at this resolution")
        poly = max(lines, key=len)
        if len(lines) > 1 and sum(len(l) for l in lines) > 1.05 * len(poly):
            raise GeometryError(f"the {self.name} domain is not one connected region without holes")
        poly = poly[:-1] if np.allclose(poly[0], poly[-1]) else poly
        area2 = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
        return poly if area2 > 0 else poly[::-1]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners (2,) of the box holding every shape, mm."""
        pts = []
        for s in self.shapes:
            if isinstance(s, Disc):
                c = np.asarray(s.centre, float)
                pts += [c - s.radius, c + s.radius]
            else:
                pts += list(np.asarray(s.vertices, float))
        pts = np.array(pts)
        return pts.min(axis=0), pts.max(axis=0)

    def bars_inside(self, nodes, bars, samples: int = 24, tol: float | None = None) -> np.ndarray:
        """Mask of bars whose every sample point (``samples`` along the bar) lies in the domain.

        A bar between two nodes of a non-convex domain may cut across a notch (the
        crane's inner curve, the femur's trochanteric fossa); such bars are dropped.
        """
        x = np.asarray(nodes, float)
        b = np.asarray(bars, np.int64)
        if tol is None:
            tol = 1e-3 * np.ptp(x, axis=0).max()
        t = (np.arange(samples) + 0.5) / samples
        pts = x[b[:, 0], None, :] * (1 - t)[None, :, None] + x[b[:, 1], None, :] * t[None, :, None]
        return self.contains(pts, tol).all(axis=1)


def _arc_band(centre_line, width):
    """Polygon of a band of varying ``width`` around a centre line (p, 2)."""
    c = np.asarray(centre_line, float)
    tang = np.gradient(c, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    normal = np.column_stack([-tang[:, 1], tang[:, 0]])
    left = c + 0.5 * width[:, None] * normal
    right = c - 0.5 * width[:, None] * normal
    return np.vstack([right, left[::-1]])


def crane_domain(height: float = 60.0, radius: float = 50.0, sweep_deg: float = 150.0,
                 base_width: float = 40.0, tip_width: float = 16.0, segments: int = 48) -> Domain:
    """A curved (Fairbairn) crane: a vertical post ``height`` mm high, then a jib that curves
    over to the right along a circular arc of ``radius`` mm through ``sweep_deg`` degrees,
    tapering from ``base_width`` to ``tip_width``. Base on y = 0; landmarks "tip" (centre of
    the tip face) and "tip_normal"."""
    if not (height > 0 and radius > 0 and 0 < sweep_deg < 270 and tip_width > 0 and base_width > tip_width):
        raise ParameterError("crane_domain needs positive height and radius, 0 < sweep < 270° and "
                             "base_width > tip_width > 0")
    if radius <= 0.5 * base_width:
        raise ParameterError(f"the jib radius {radius} mm must exceed half the base width {base_width / 2} mm")
    post = np.column_stack([np.zeros(segments // 3), np.linspace(0.0, height, segments // 3, endpoint=False)])
    phi = np.radians(np.linspace(0.0, sweep_deg, segments))
    arc = np.column_stack([radius - radius * np.cos(phi), height + radius * np.sin(phi)])
    line = np.vstack([post, arc])
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])
    w = base_width + (tip_width - base_width) * s / s[-1]
    poly = _arc_band(line, w)
    tang = line[-1] - line[-2]
    tang /= np.linalg.norm(tang)
    return Domain([Polygon(poly)], "crane", {"tip": line[-1], "tip_normal": tang, "tip_width": tip_width,
                                             "base_width": base_width})


def femur_domain(shaft_length: float = 110.0, shaft_width: float = 30.0, neck_shaft_angle_deg: float = 127.0,
                 offset: float = 42.0, head_radius: float = HEAD_RADIUS, neck_width: float = 30.0,
                 fillet: float = 12.0) -> Domain:
    """A parametric coronal outline of a proximal femur (+x medial, +y superior, mm).

    Shaft centred on x = 0 from y = 0 up to the neck axis at y = ``shaft_length``; the neck
    axis leaves at ``neck_shaft_angle_deg`` to the shaft and carries a head of
    ``head_radius`` whose centre is ``offset`` mm medial of the shaft axis; the greater
    trochanter is a lateral lobe rising to about the head centre's height; the union is
    smoothed with a ``fillet`` (mm), so the neck blends into the shaft (the calcar).  Typical adult values:
    neck-shaft angle 125-130°, offset 40-45 mm, head diameter about 47 mm).
    """
    a = np.radians(180.0 - neck_shaft_angle_deg)  # neck axis from vertical
    u = np.array([np.sin(a), np.cos(a)])  # neck axis direction, medial-superior
    if u[0] <= 0.2:
        raise ParameterError(f"neck-shaft angle {neck_shaft_angle_deg}° leaves no medial offset")
    base = np.array([0.0, shaft_length])
    head = base + u * (offset / u[0])
    n = np.array([-u[1], u[0]])
    hw, sw = 0.5 * neck_width, 0.5 * shaft_width
    shaft_top = shaft_length + 0.6 * shaft_width
    shaft = Polygon(np.array([[-sw, 0.0], [sw, 0.0], [sw, shaft_top], [-sw, shaft_top]]))
    neck = Polygon(np.array([base - u * sw + n * hw, base - u * sw - n * hw, head - n * 0.8 * hw, head + n * 0.8 * hw]))
    # greater trochanter: a lobe over the lateral shaft, its top near the head centre's height
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    gt_c = np.array([-sw + 0.2 * shaft_width, shaft_length + 0.1 * (head[1] - shaft_length)])
    gt = Polygon(gt_c + np.column_stack([0.5 * shaft_width * np.cos(t), (head[1] - gt_c[1] + 6.0) * np.sin(t)]))
    shapes = [shaft, neck, gt, Disc(tuple(head), head_radius)]
    lm = {"head_centre": head, "head_radius": head_radius, "neck_axis": u,
          "trochanter_top": gt_c + np.array([0.0, head[1] - gt_c[1] + 6.0]),
          "trochanter_lateral": gt_c - np.array([0.5 * shaft_width, 0.0])}
    return Domain(shapes, "femur", lm, fillet=fillet)
