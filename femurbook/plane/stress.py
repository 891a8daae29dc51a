"""Plane stress: the continuum solution of a plane problem and the stress field it gives.

* :func:`solve_plane_stress` -- the problem's mesh solved with the package's own triangular
  membrane (a flat shell at z = 0, out-of-plane freedoms fixed), elasticity matrix
  :func:`femurbook.fe.membranes.plane_stress`;
* :class:`StressField` -- the stress tensor anywhere in the mesh (nodal averages,
  interpolated linearly), its principal stresses and directions;
* :func:`principal_stresses` -- s1 >= s2 and the direction of s1 of given tensors.

Units: mm, N, MPa; strains plain.
"""
from __future__ import annotations

import numpy as np

from ..fe.geometry import triangle_areas
from ..fe.material import E_BONE, NU_BONE
from ..fe.membranes import plane_stress
from ..fe.structure import Structure
from .problem import PlaneProblem


class StressField:
    """Plane stress tensor (sxx, syy, sxy), MPa, from element values: averaged to the nodes
    (area-weighted) and interpolated linearly inside the triangles.

    ``displacement``: the (n, 2) nodal displacements (mm) of the solve the stresses come
    from, when there is one (:func:`solve_plane_stress` gives it), else None.
    """

    def __init__(self, nodes, triangles, element_stress, displacement=None):
        import matplotlib.tri as mtri

        self.nodes = np.asarray(nodes, float)
        self.triangles = np.asarray(triangles, np.int64)
        self.element_stress = np.asarray(element_stress, float)
        self.displacement = None if displacement is None else np.asarray(displacement, float)
        area = triangle_areas(np.column_stack([self.nodes, np.zeros(len(self.nodes))]), self.triangles)
        n = len(self.nodes)
        w = np.zeros(n)
        acc = np.zeros((n, 3))
        for c in range(3):
            np.add.at(w, self.triangles[:, c], area)
            np.add.at(acc, self.triangles[:, c], area[:, None] * self.element_stress)
        self.nodal_stress = acc / w[:, None]
        self.tri = mtri.Triangulation(self.nodes[:, 0], self.nodes[:, 1], self.triangles)
        self._interp = [mtri.LinearTriInterpolator(self.tri, self.nodal_stress[:, c]) for c in range(3)]

    def __call__(self, points) -> np.ndarray:
        """(p, 3) stress at the points; NaN outside the mesh."""
        p = np.asarray(points, float).reshape(-1, 2)
        out = np.column_stack([np.ma.filled(f(p[:, 0], p[:, 1]).astype(float), np.nan) for f in self._interp])
        return out

    def principal(self, points):
        """Principal stresses s1 >= s2 (MPa) and the angle of s1's direction (rad) at the points."""
        return principal_stresses(self(points))


def principal_stresses(stress):
    """s1 >= s2 (MPa) and the angle (rad, in (-pi/2, pi/2]) of the s1 direction of (p, 3) tensors."""
    s = np.asarray(stress, float)
    sxx, syy, sxy = s[..., 0], s[..., 1], s[..., 2]
    c = 0.5 * (sxx + syy)
    r = np.hypot(0.5 * (sxx - syy), sxy)
    theta = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    return c + r, c - r, theta


def solve_plane_stress(problem: PlaneProblem, E: float = E_BONE, nu: float = NU_BONE, thickness: float = 1.0,
                       membrane: str = "opt") -> StressField:
    """Continuum plane-stress solution of the problem's mesh with the package's triangular
    membrane: flat shells at z = 0, out-of-plane freedoms (z, rx, ry) fixed everywhere.
    Returns the :class:`StressField` (MPa for a plate ``thickness`` mm thick)."""
    n = len(problem.nodes)
    s = Structure(np.column_stack([problem.nodes, np.zeros(n)]))
    s.add_shells(problem.triangles, thickness, E=E, nu=nu, membrane=membrane)
    s.fix(np.arange(n), "z rx ry")
    s.fix(problem.fixed, "all")
    loaded = np.flatnonzero(np.any(problem.load != 0, axis=1))
    s.add_load(loaded, np.column_stack([problem.load[loaded], np.zeros(len(loaded))]))
    r = s.solve()
    eps = r.shell_membrane_strain  # (k, 3, 3), global axes
    strain = np.column_stack([eps[:, 0, 0], eps[:, 1, 1], 2 * eps[:, 0, 1]])  # [e_xx, e_yy, g_xy]
    stress = strain @ plane_stress(E, nu)[0]  # D is symmetric
    return StressField(problem.nodes, problem.triangles, stress, displacement=r.displacement[:, :2])
