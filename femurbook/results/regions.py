"""The femur's named regions, one definition each: the head, the neck, the diaphysis, the
medullary canal, the calcar, the proximal femur and Ward's region.

Every region is a mask over points (bar midpoints or shell centroids, mm) in the femur frame
(origin at the head centre, z along the shaft pointing proximally, x medial), read from a
model's landmarks through one :class:`Frame` with one fallback per landmark. The summary
(:mod:`femurbook.results.summary`), the null models (:mod:`femurbook.results.anatomy`) and the
studies' calcar (:func:`femurbook.pipeline.study.calcar_thickness`) all use these.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..femur.landmarks import HEAD_RADIUS
from .measures import unit_vector

#: a shell belongs to the head's cortex within this many head radii of the head centre
HEAD_CORTEX = 1.1
#: the diaphysis: this span of the femur's length, measured from the proximal end (0) to the distal (1)
DIAPHYSIS = (0.35, 0.70)
#: the medullary canal: this span of the length, and its radius as a share of the shaft's outer radius
CANAL = (0.40, 0.65)
CANAL_RADIUS = 0.4
#: the calcar: shells medial of the shaft axis, this many head radii below the head centre
CALCAR = (1.5, 3.0)
#: the proximal femur: the top share of the length
PROXIMAL = 0.2
#: Ward's region is probed with spheres of this radius (mm), the paper's smallest BV/TV sphere
WARDS_PROBE = 5.0


def landmark(landmarks, key, default):
    """The landmark ``key`` (a float or an array, mm) of a model's landmarks, or ``default``."""
    v = landmarks.get(key, default) if landmarks is not None else default
    return np.asarray(v, float) if np.ndim(v) else float(v)


@dataclass(frozen=True)
class Frame:
    """The landmarks the regions need (mm), each with its fallback: head centre (origin) and
    radius (:data:`~femurbook.femur.landmarks.HEAD_RADIUS`), shaft axis (z) and a point on it
    (the nodes' mean), proximal and distal ends (the nodes' extent), neck centre and direction
    (None: no neck regions)."""

    head: np.ndarray
    head_radius: float
    axis: np.ndarray
    shaft_point: np.ndarray
    z_top: float
    z_bot: float
    neck_centre: np.ndarray | None
    neck_direction: np.ndarray | None

    @property
    def length(self) -> float:
        return self.z_top - self.z_bot

    def from_top(self, points) -> np.ndarray:
        """Share of the length from the proximal end (0) to the distal end (1) of each point."""
        return (self.z_top - np.asarray(points, float) @ self.axis) / self.length


def frame(nodes, landmarks) -> Frame:
    """The :class:`Frame` of a model from its ``nodes`` (n, 3) mm and ``landmarks`` (or None)."""
    nodes = np.asarray(nodes, float)
    axis = unit_vector(landmark(landmarks, "shaft_direction", np.array([0, 0, 1.0])))
    z = nodes @ axis
    has = (lambda k: landmarks is not None and k in landmarks)
    return Frame(head=landmark(landmarks, "head_centre", np.zeros(3)),
                 head_radius=landmark(landmarks, "head_radius", HEAD_RADIUS), axis=axis,
                 shaft_point=landmark(landmarks, "shaft_point",
                                      np.array([nodes[:, 0].mean(), nodes[:, 1].mean(), 0.0])),
                 z_top=landmark(landmarks, "proximal_end", z.max()), z_bot=landmark(landmarks, "distal_end", z.min()),
                 neck_centre=landmark(landmarks, "neck_centre", None) if has("neck_centre") else None,
                 neck_direction=(unit_vector(landmark(landmarks, "neck_direction", None))
                                 if has("neck_direction") else None))


def head(points, f: Frame) -> np.ndarray:
    """Inside the head sphere (bars by their midpoints)."""
    return np.linalg.norm(points - f.head, axis=1) < f.head_radius


def head_cortex(centroids, f: Frame) -> np.ndarray:
    """Shells of the head: within :data:`HEAD_CORTEX` head radii of its centre."""
    return np.linalg.norm(centroids - f.head, axis=1) < HEAD_CORTEX * f.head_radius


def neck_cortex(centroids, f: Frame) -> np.ndarray:
    """Shells of the neck: outside the head's, within 1.7 head radii of its centre, in the top 15 %
    of the length and, with a neck centre, within 0.9 head radii of it."""
    dist = np.linalg.norm(centroids - f.head, axis=1)
    out = (~head_cortex(centroids, f)) & (dist < 1.7 * f.head_radius) & (f.from_top(centroids) < 0.15)
    if f.neck_centre is not None:
        out &= np.linalg.norm(centroids - f.neck_centre, axis=1) < 0.9 * f.head_radius
    return out


def neck(points, f: Frame) -> np.ndarray | None:
    """The neck's trabecular bone outside the head: a cylinder on the neck axis, half a head
    radius either side of the neck centre, 0.8 head radii round. None without neck landmarks."""
    if f.neck_centre is None or f.neck_direction is None:
        return None
    rel = points - f.neck_centre
    nd = f.neck_direction
    return ((np.abs(rel @ nd) < 0.5 * f.head_radius) & (np.linalg.norm(np.cross(rel, nd), axis=1)
                                                        < 0.8 * f.head_radius) & ~head(points, f))


def diaphysis(centroids, f: Frame) -> np.ndarray:
    """Shells of the diaphysis: the span :data:`DIAPHYSIS` of the length."""
    frac = f.from_top(centroids)
    return (frac > DIAPHYSIS[0]) & (frac < DIAPHYSIS[1])


def proximal(points, f: Frame) -> np.ndarray:
    """The proximal femur: the top :data:`PROXIMAL` of the length."""
    return (points @ f.axis) > f.z_top - PROXIMAL * f.length


@dataclass(frozen=True)
class Canal:
    """The medullary canal: a cylinder on the shaft axis (``origin``, ``axis``) of ``radius`` (mm)
    between heights ``z0`` and ``z1`` (mm along the axis); ``outer_radius`` the shaft's (mm)."""

    origin: np.ndarray
    axis: np.ndarray
    radius: float
    z0: float
    z1: float
    outer_radius: float


def canal(nodes, shells, f: Frame) -> Canal:
    """The canal of the mid-diaphysis: the span :data:`CANAL` of the length, :data:`CANAL_RADIUS`
    of the shaft's outer radius there (the median distance of its surface nodes from the axis)."""
    nodes = np.asarray(nodes, float)
    z = nodes @ f.axis
    z0, z1 = f.z_top - CANAL[1] * f.length, f.z_top - CANAL[0] * f.length
    band = (z > z0) & (z < z1)
    surface = np.unique(np.asarray(shells, np.int64).ravel())
    sn = surface[band[surface]]
    rel = nodes[sn] - f.shaft_point
    radial = rel - np.outer(rel @ f.axis, f.axis)
    outer = float(np.median(np.linalg.norm(radial, axis=1))) if len(sn) else 12.0
    origin = f.shaft_point - (f.shaft_point @ f.axis) * f.axis
    return Canal(origin, f.axis, CANAL_RADIUS * outer, float(z0), float(z1), outer)


def calcar(centroids, f: Frame) -> np.ndarray:
    """Shells of the calcar femorale, the thick medial cortex of the proximal shaft under the neck:
    medial of the shaft axis, between :data:`CALCAR` head radii below the head centre, outside the
    head's cortex."""
    dz = centroids[:, 2] - f.head[2]
    r = f.head_radius
    return ((centroids[:, 0] > f.shaft_point[0]) & (dz < -CALCAR[0] * r) & (dz > -CALCAR[1] * r)
            & (np.linalg.norm(centroids - f.head, axis=1) > HEAD_CORTEX * r))


def proximal_box(landmarks) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) corners (mm) of a box holding the proximal femur: head, neck, trochanters
    and the top of the shaft (4.8 head radii below the head centre), what the pictures show."""
    lm = landmarks or {}
    R = float(lm.get("head_radius", HEAD_RADIUS))
    gt = np.asarray(lm.get("greater_trochanter_lateral", [-3.2 * R, 0, 0]), float)
    return (np.array([min(gt[0], -2.5 * R) - 8.0, -3.0 * R, -4.8 * R]),
            np.array([R + 8.0, 3.0 * R, R + 8.0]))


def near_box(nodes, bars, points, reach: float) -> np.ndarray:
    """Mask of the bars whose bounding box comes within ``reach`` (mm) of the box of ``points``."""
    lo, hi = points.min(axis=0) - reach, points.max(axis=0) + reach
    a, b = nodes[bars[:, 0]], nodes[bars[:, 1]]
    return np.all((np.maximum(a, b) >= lo) & (np.minimum(a, b) <= hi), axis=1)
