"""Load cases beyond the paper's single stance: activities, distributed joint contact, free supports.

A :class:`LoadCase` is a named set of forces (N) in the femur frame of ``landmarks``
(origin at the head centre, x medial, y anterior, z proximal, a left femur), one force
per anatomical *site*: ``hip_contact`` (the joint contact force on the femoral head),
``abductors`` (greater trochanter tip), ``tensor_fasciae_latae_proximal`` /
``tensor_fasciae_latae_distal`` and ``iliotibial_band`` (lateral greater trochanter),
``vastus_lateralis`` and ``vastus_medialis`` (proximal shaft, lateral and posteromedial).

Activities (:func:`activity`, names in :data:`ACTIVITIES`) and their sources:

``stance``
    one-legged stance, the paper's Table 1 (N), unchanged: the default.
``walking``, ``stairs``
    level walking and stair climbing at the peak of the hip contact force, Heller et al.
    (2005, J Biomech 38:1155-1163) simplified load profiles (%BW): hip contact, abductors,
    tensor fasciae latae (proximal and distal parts) and vastus lateralis, plus vastus
    medialis for stairs. Their hip contact resultants (237.7 and 251.1 %BW) are those of
    the average patient of Bergmann et al. (2001, J Biomech 34:859-871): 238 and 251 %BW.
    Heller's frame is Bergmann's femur frame (x medial, y anterior, z superior, origin at
    the head centre), which is ours: the components are taken over unchanged. The walking
    set matches an independent transcription, the stair-climbing vasti a second one; the
    stair-climbing abductor and tensor fasciae latae forces are unverified
    (:mod:`femurbook.femur.load_sources` says what was checked against what).
``sit_to_stand``
    rising from a chair at the force peak: the mean hip contact force of the OrthoLoad
    HIP III patients (Bergmann et al. 2016, PLoS ONE 11:e0155612), %BW, given for a
    right femur with x lateral, y anterior, z superior. For our left femur with x medial
    the lateral component changes sign and the others stay: (x, y, z)_ours =
    (-x, y, z)_source (:func:`from_orthoload`). No simplified muscle set is published with
    it, so the case is the hip contact force alone. The OrthoLoad numbers are the means of
    the per-patient data shipped in ``femurbook/data/orthoload-hip3.json`` (not checked
    against the paper's own tables); their frame and signs are checked.

%BW values become N with a body weight; the default :data:`BODY_WEIGHT` is the one at
which the paper's stance hip contact force (2,500 N) equals the OrthoLoad mean one-legged
stance peak (259.9 %BW, the mean force vector of the ten patients), 962 N, so every activity is scaled to the paper's patient.

Placement on the model's surface nodes (:func:`site_nodes`) is deterministic: every choice
is a stable sort on the score rounded to :data:`TIE_MM` with the node number as the
tie-break. On the shipped femurs every deciding score lies far from its boundary (the
margins are measured by ``tests/test_roundoff_ties.py``), so no choice flips on a last-bit
difference.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import FemurbookError, ParameterError
from ..fe.geometry import triangle_areas
from .load_sources import (  # noqa: F401  (the published numbers, their frames and source check)
    ACTIVITIES, BERGMANN_2001_RESULTANT, BODY_WEIGHT, HELLER_2005, ORTHOLOAD_2016, SOURCE_CHECK, SOURCES, TABLE1,
    TABLE1_SITES, VERDICTS, from_orthoload)

#: where each site's force goes (see :func:`site_nodes`)
SITES = ("hip_contact", "abductors", "iliotibial_band", "tensor_fasciae_latae_proximal",
         "tensor_fasciae_latae_distal", "vastus_lateralis", "vastus_medialis")

#: scores (mm) closer than this count as tied; the lower node number then wins
TIE_MM = 1e-6
#: nodes of the paper's point joint contact
POINT_CONTACT_NODES = 7
#: body weights (N) accepted for the %BW activities: a person's, 10 to 500 kg
BODY_WEIGHT_RANGE = (100.0, 5000.0)
#: largest force (N) accepted at one site of a load case: 100 times the paper's patient, beyond
#: any force a femur carries
MAX_SITE_FORCE = 1e5
#: half-angle (degrees) of the cone around the force direction that bounds the
#: distributed contact (the loaded cap of the head)
CONTACT_HALF_ANGLE = 60.0


@dataclass(frozen=True)
class LoadCase:
    """A named set of forces (N, femur frame) by anatomical site.

    ``forces`` {site: (3,) N}; ``source`` the reference; ``cycles`` loading cycles per day
    (used only by the daily-stimulus combination, :func:`combine_strains`).
    """

    name: str
    forces: dict
    source: str = ""
    cycles: float | None = None
    percent_bw: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        for site, f in self.forces.items():
            if site not in SITES:
                raise ParameterError(f"load case {self.name!r}: unknown site {site!r}; sites are {', '.join(SITES)}")
            try:
                ok = np.shape(f) == (3,) and bool(np.all(np.isfinite(np.asarray(f, float))))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ParameterError(f"load case {self.name!r}: the force at {site} must be 3 finite numbers (N)")
            size = float(np.linalg.norm(np.asarray(f, float)))
            if size > MAX_SITE_FORCE:
                raise ParameterError(f"load case {self.name!r}: a force of {size:.3g} N at {site} is beyond any force "
                                     f"a femur carries (at most {MAX_SITE_FORCE:.0e} N): are the units N?")
        if "hip_contact" not in self.forces:
            raise ParameterError(f"load case {self.name!r} has no hip contact force")
        if self.cycles is not None and not (np.isfinite(self.cycles) and self.cycles > 0):
            raise ParameterError(f"load case {self.name!r}: cycles per day must be positive, got {self.cycles!r}")

    @property
    def hip_contact(self) -> np.ndarray:
        return np.asarray(self.forces["hip_contact"], float)

    def total(self) -> np.ndarray:
        """Sum of the case's forces (3,), N."""
        return np.sum([np.asarray(f, float) for f in self.forces.values()], axis=0)

    def to_dict(self) -> dict:
        return {"name": self.name, "source": self.source, "cycles": self.cycles,
                "forces_N": {k: [float(v) for v in f] for k, f in self.forces.items()},
                "percent_bw": {k: [float(v) for v in f] for k, f in self.percent_bw.items()},
                "total_N": [float(v) for v in self.total()]}


def activity(name: str, body_weight: float = BODY_WEIGHT, cycles: float | None = None) -> LoadCase:
    """The load case of a named activity (:data:`ACTIVITIES`); %BW values times ``body_weight`` (N)."""
    if name not in ACTIVITIES:
        raise ParameterError(f"unknown activity {name!r}; choose from {', '.join(ACTIVITIES)}")
    check_body_weight(body_weight)
    if name == "stance":
        return LoadCase(name, _table1_by_site(), SOURCES[name], cycles)
    if name in HELLER_2005:
        pct = {k: np.array(v, float) for k, v in HELLER_2005[name].items()}
    else:
        pct = {"hip_contact": from_orthoload(ORTHOLOAD_2016[name])}
    forces = {k: v * (body_weight / 100.0) for k, v in pct.items()}
    return LoadCase(name, forces, SOURCES[name], cycles, percent_bw=pct)


def check_body_weight(body_weight) -> float:
    """``body_weight`` (N) as a float, refused unless it is a person's weight (:data:`BODY_WEIGHT_RANGE`)."""
    lo, hi = BODY_WEIGHT_RANGE
    if isinstance(body_weight, (bool, np.bool_)) or not isinstance(body_weight, (int, float, np.integer, np.floating)):
        raise ParameterError(f"body weight must be a force in N, got {body_weight!r}")
    bw = float(body_weight)
    if not (np.isfinite(bw) and bw > 0):
        raise ParameterError(f"body weight must be a positive force in N, got {body_weight!r}")
    if not lo <= bw <= hi:
        hint = f" (in kg? {bw:g} kg is {bw * 9.81:.0f} N)" if lo / 9.81 <= bw < lo else ""
        raise ParameterError(f"body weight {bw:g} N is not a person's weight{hint}: give it in N, between {lo:g} and "
                             f"{hi:g} N (the paper's patient: {BODY_WEIGHT:.0f} N)")
    return bw


def is_paper_stance(case: LoadCase) -> bool:
    """True for the paper's Table 1 load case (whatever its name or cycles)."""
    paper = _table1_by_site()
    return set(case.forces) == set(paper) and all(np.array_equal(case.forces[k], paper[k]) for k in paper)


def _table1_by_site() -> dict:
    """The paper's Table 1 forces (N) by site, fresh arrays."""
    return {TABLE1_SITES[group]: np.array(f) for group, f in TABLE1.items()}


def parse_activities(text: str, body_weight: float = BODY_WEIGHT, cycles: dict | None = None) -> list[LoadCase]:
    """Load cases from a comma-separated list such as ``"stance,walking,stairs"``."""
    names = [t.strip() for t in str(text).split(",") if t.strip()]
    if not names:
        raise ParameterError(f"no activity named; choose from {', '.join(ACTIVITIES)}")
    if len(set(names)) != len(names):
        raise ParameterError(f"an activity is named twice in {text!r}")
    cycles = cycles or {}
    extra = set(cycles) - set(names)
    if extra:
        raise ParameterError(f"cycles given for {', '.join(sorted(extra))}, which is not among the loads")
    return [activity(n, body_weight, cycles.get(n)) for n in names]


def describe() -> str:
    """One line per activity: name, hip contact in N (default body weight) and source."""
    lines = []
    for n in ACTIVITIES:
        c = activity(n)
        f = c.hip_contact
        lines.append(f"{n:13s} hip contact {np.linalg.norm(f):6.0f} N  ({SOURCES[n]})")
    return "\n".join(lines)


# --------------------------------------------------------------------------- placement
def _pick(ids, score, count=1):
    """``count`` ids with the smallest score; ties (within TIE_MM) go to the lower id."""
    ids = np.asarray(ids)
    order = np.lexsort((ids, np.round(np.asarray(score, float) / TIE_MM)))
    return ids[order[:count]]


def _shell_node_areas(nodes, shells, n):
    """A third of the area of every shell triangle at each of its nodes (mm²)."""
    a = triangle_areas(nodes, shells)
    return np.bincount(shells.ravel(), weights=np.repeat(a / 3.0, 3), minlength=n)


def head_contact(model, force, contact: str = "point", half_angle: float = CONTACT_HALF_ANGLE):
    """(node ids, forces (p, 3) N) of the hip contact ``force`` on the femoral head.

    ``"point"``: the paper's load, ``force``/7 on each of the 7 surface nodes nearest to where
    the line of action through the head centre enters the head (as ``femurbook.femur.loads``
    places Table 1). ``"distributed"``: every head surface node within ``half_angle`` of the
    pole (the point of the head facing the force, direction -force) carries a share of the
    force proportional to its area times cos(angle from the pole) -- the cosine pressure
    law of Brinckmann, Frobin & Hierholzer (1981, J Biomech 14:149-156) -- as a traction
    parallel to the resultant, so the shares sum to ``force`` exactly.
    """
    f = np.asarray(force, float)
    u = f / np.linalg.norm(f)
    lm = model.landmarks
    snodes = np.unique(model.shells)
    p = model.nodes[snodes] - np.asarray(lm.get("head_centre", np.zeros(3)), float)
    r = float(lm["head_radius"])
    dist = np.linalg.norm(p, axis=1)
    cosang = -(p @ u) / np.maximum(dist, 1e-12)
    if contact == "point":
        cone = (cosang > np.cos(np.radians(15))) & (dist < 1.3 * r)
        depth = np.median(dist[cone]) if cone.any() else r
        target = -depth * u
        ids = _pick(snodes, np.linalg.norm(p - target, axis=1), POINT_CONTACT_NODES)
        return ids, np.tile(f / POINT_CONTACT_NODES, (len(ids), 1))
    if contact != "distributed":
        raise ParameterError(f"contact must be 'point' or 'distributed', got {contact!r}")
    if not 0.0 < half_angle < 90.0:
        raise ParameterError(f"the contact half-angle must lie between 0 and 90 degrees, got {half_angle!r}")
    cap = (dist < 1.3 * r) & (cosang > np.cos(np.radians(half_angle)))
    if cap.sum() < 3:
        raise FemurbookError("fewer than 3 head surface nodes face the hip contact force: check the landmarks")
    ids = snodes[cap]
    w = _shell_node_areas(model.nodes, model.shells, len(model.nodes))[ids] * cosang[cap]
    share = w / w.sum()
    return ids, np.outer(share, f)


def site_nodes(model, site: str) -> np.ndarray:
    """Surface node(s) a muscle force at ``site`` is applied to.

    abductors: the greater trochanter tip (the paper's node); iliotibial band and tensor
    fasciae latae: the most lateral greater trochanter node (the paper's iliotibial node);
    vastus lateralis / medialis: the most lateral / most posteromedial surface node of the
    proximal shaft, 40-50 mm below the greater trochanter's lateral point (the vasti arise
    from the intertrochanteric line and the linea aspera below it).
    """
    groups = getattr(model, "load_groups", {}) or {}
    if site == "abductors":
        return np.asarray(groups["abductors"])
    if site in ("iliotibial_band", "tensor_fasciae_latae_proximal", "tensor_fasciae_latae_distal"):
        return np.asarray(groups["iliotibial_band"])
    if site in ("vastus_lateralis", "vastus_medialis"):
        lm = model.landmarks
        snodes = np.unique(model.shells)
        p = model.nodes[snodes]
        z0 = float(np.asarray(lm["greater_trochanter_lateral"])[2])
        band = (p[:, 2] < z0 - 40.0) & (p[:, 2] > z0 - 50.0)
        if not band.any():
            raise FemurbookError(f"no surface nodes on the proximal shaft for the {site.replace('_', ' ')}")
        sp = np.asarray(lm["shaft_point"], float)
        q = p[band] - sp
        score = q[:, 0] if site == "vastus_lateralis" else -(q[:, 0] - q[:, 1]) / np.sqrt(2.0)
        return _pick(snodes[band], score, 1)
    raise ParameterError(f"unknown site {site!r}; sites are {', '.join(SITES)}")


def place(model, case: LoadCase, contact: str = "point", half_angle: float = CONTACT_HALF_ANGLE):
    """(node ids (p,), forces (p, 3) N) of a load case on the model, summed per node."""
    n = len(model.nodes)
    F = np.zeros((n, 3))
    ids, f = head_contact(model, case.hip_contact, contact, half_angle)
    np.add.at(F, ids, f)
    for site, force in case.forces.items():
        if site == "hip_contact":
            continue
        nodes = site_nodes(model, site)
        np.add.at(F, nodes, np.tile(np.asarray(force, float) / len(nodes), (len(nodes), 1)))
    loaded = np.flatnonzero(np.any(F != 0, axis=1))
    return loaded, F[loaded]


# --------------------------------------------------------------------------- free supports
def knee_nodes(model) -> np.ndarray:
    """Surface nodes of the distal condyles (those the paper fixes that lie on the surface)."""
    return np.intersect1d(np.asarray(model.fixed), np.unique(model.shells))


def knee_load(model, load_ids, load_forces, nodes=None):
    """(node ids, forces (p, 3) N) at the condyles that put the load set in equilibrium.

    The knee joint force and moment that balance the given loads are spread over the
    condyle nodes as f_i = a + b x r_i (r_i from their centroid): a = -ΣF/p, and b solves
    J b = -M with J = Σ(|r|² I - r rᵀ) -- the rigid "distributing coupling" of finite element
    codes -- so Σf_i = -ΣF and Σ r_i x f_i = -M exactly (to round-off).
    """
    nodes = knee_nodes(model) if nodes is None else np.asarray(nodes)
    X = model.nodes[nodes]
    c = X.mean(axis=0)
    r = X - c
    F = np.asarray(load_forces, float)
    P = model.nodes[np.asarray(load_ids)]
    total = F.sum(axis=0)
    moment = np.cross(P - c, F).sum(axis=0)  # about the condyle centroid
    J = (r * r).sum() * np.eye(3) - r.T @ r
    a = -total / len(nodes)
    b = np.linalg.solve(J, -moment)
    return nodes, a + np.cross(b, r)


def supports_321(model) -> list[tuple[int, str]]:
    """A statically determinate 3-2-1 support: [(node, dofs), ...].

    The most distal medial condyle node is held in x, y and z; the most distal lateral one in
    y and z (no rotation about y or z); the most proximal node of the head in y (no rotation
    about the condylar axis). Six constraints, no redundancy: a load set in equilibrium
    leaves them without reaction.
    """
    knee = knee_nodes(model)
    X = model.nodes[knee]
    medial = X[:, 0] > X[:, 0].mean()
    a = _pick(knee[medial], X[medial, 2], 1)[0]
    b = _pick(knee[~medial], X[~medial, 2], 1)[0]
    top = _pick(np.arange(len(model.nodes)), -model.nodes[:, 2], 1)[0]
    return [(int(a), "x y z"), (int(b), "y z"), (int(top), "y")]


def structure(model, supports: str = "fixed", membrane: str = "opt", trabeculae: str = "bars"):
    """The model's ``Structure`` (trabeculae, shells) without loads, with ``supports``:
    ``"fixed"`` (the paper's distal condyles) or ``"free"`` (:func:`supports_321`).

    ``trabeculae``: ``"bars"`` (the paper) or ``"beams"`` (Euler–Bernoulli beams of the same
    radii, as ``FemurModel.structure(trabeculae="beams")``). The 3-2-1 support holds
    translations only, so with beams every node keeps its rotations, which the beams make stiff.
    """
    from ..fe.structure import Structure

    s = Structure(model.nodes)
    if trabeculae == "beams":
        s.add_beams(model.bars, radius=model.bar_radius, E=model.E, nu=model.nu)
    elif trabeculae == "bars":
        s.add_bars(model.bars, model.bar_area, E=model.E)
    else:
        raise ParameterError(f"trabeculae must be 'bars' or 'beams', got {trabeculae!r}")
    if len(model.shells):
        s.add_shells(model.shells, model.shell_thickness, E=model.E, nu=model.nu, membrane=membrane)
    if supports == "fixed":
        s.fix(model.fixed, "all")
    elif supports == "free":
        for node, dofs in supports_321(model):
            s.fix([node], dofs)
    else:
        raise ParameterError(f"supports must be 'fixed' or 'free', got {supports!r}")
    return s


def case_loads(model, cases, contact: str = "point", supports: str = "fixed",
               half_angle: float = CONTACT_HALF_ANGLE) -> np.ndarray:
    """Nodal loads (c, n, 6) (N) of every case; with free supports each case gets its knee load."""
    out = np.zeros((len(cases), len(model.nodes), 6))
    for k, case in enumerate(cases):
        ids, f = place(model, case, contact, half_angle)
        np.add.at(out[k, :, :3], ids, f)
        if supports == "free":
            kn, kf = knee_load(model, ids, f)
            np.add.at(out[k, :, :3], kn, kf)
    return out


# --------------------------------------------------------------------------- stimulus
# one stimulus from several load cases: the method's, re-exported for chapter 8
from ..method.stimulus import DAILY_EXPONENT, STIMULI, combine_strains  # noqa: E402,F401
