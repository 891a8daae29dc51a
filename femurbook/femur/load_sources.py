"""The published loads behind chapter 8's activities, their frames, and where each number was checked.

Frames. Ours is the femur frame of ``femurbook.femur.landmarks`` (Bergmann et al. 2001's): origin at
the head centre, x medial, y anterior, z superior, a *left* femur. Heller et al. (2005) give their
loads in that same frame of Bergmann et al. (2001), so their components are taken over unchanged.
OrthoLoad's HIP JOINT III data (Bergmann et al. 2016) are given for a *right* femur (subjects with a
left implant are mirrored to the right), x lateral, y anterior, z superior, as the force acting on the
implant head (OrthoLoad's own description of its coordinate systems; RWTHmediTEC/HipJointForceModel's
``src/validateLEM.m`` says the same, "presented for the right side for all subjects. Left sides were
mirrored", and all 29 per-patient forces shipped here, left and right implants alike, have a positive,
lateral x). Mirroring a right femur to a left one keeps every anatomical component (lateral stays lateral); our x points medially, so
(x, y, z)_ours = (-x, y, z)_OrthoLoad (:func:`from_orthoload`). In both frames the peak hip contact
force pushes the head laterally, posteriorly and distally, as Bergmann, Graichen & Rohlmann (1993,
J Biomech 26:969-990) describe it ("from medial to lateral", "from ventral to dorsal").

Source check (%BW; each number compared with the source named, the verdict in :data:`SOURCE_CHECK`):

* Phillips, Table 1 (N): joint contact (-520, 0, -2445), abductors (428, 0, 1175), iliotibial band
  (0, 0, -625): as printed in the paper. Verified.
* Heller et al. 2005 (J Biomech 38:1155-1163), level walking: hip contact (-54.0, -32.8, -229.2),
  abductors (58.0, 4.3, 86.5), tensor fasciae latae proximal (7.2, 11.6, 13.2) and distal
  (-0.5, -0.7, -19.0), vastus lateralis (-0.9, 18.5, -92.9): all fifteen numbers equal an independent
  transcription of Heller's walking profile (``FemForce::WalkingFromFemulLenght`` in
  src/FemForce.cxx of the open-source SAMforFEM, S. Bonaretti, University of Bern), including the
  positive (anterior) y of the vastus lateralis; the hip contact resultant, 237.7 %BW, is the
  238 %BW of Bergmann et al. 2001's average patient walking at about 4 km/h (their abstract). Not
  compared with Heller's printed table itself, which was not available: **one secondary source**
  (for the vastus lateralis a second one, GIBBON's, below).
* Heller et al. 2005, stair climbing: hip contact (-59.3, -60.6, -236.3): its resultant, 251.1 %BW,
  is Bergmann et al. 2001's 251 %BW upstairs (abstract); the components themselves are unverified.
  Vastus lateralis (-2.2, 22.4, -135.1) and vastus medialis (-8.8, 39.6, -267.1): **one secondary
  source** -- GIBBON's femur-load demonstration (``docs/DEMO_febio_0062_femur_load_01.m`` of
  gibbonCode/GIBBON, commit 0a948dc) carries them in newtons, (-19.206, -195.552, -1179.423) and
  (-76.824, -345.708, -2331.783) N, which are exactly 8.73 N per %BW (a body weight of 873 N, not
  stated there) times our numbers, every digit, with the y component of the opposite sign. Its walking
  vastus lateralis, (-7.857, -161.505, -811.017) N, is 8.73 N times our walking one, again with
  y reversed; since our walking y (+18.5, anterior) equals the SAMforFEM transcription, the reversal is
  taken as that demonstration's own y convention, and our signs are kept. Abductors (70.1, 28.8, 84.9),
  tensor fasciae latae proximal (10.5, 3.0, 12.8) and distal (-0.5, -0.8, -16.8): **unverified** -- no
  transcription of Heller's stair-climbing table was found; GIBBON's one abductor force,
  (564.831, -132.696, 704.511) N = (64.7, -15.2, 80.7) %BW at 873 N, is neither Heller's walking nor
  his stair-climbing abductor set and confirms neither. Whether the two "tensor fasciae latae" rows
  are Heller's tensor fasciae latae or an ilio-tibial tract listed beside it for stairs is not verified
  either; both would go to the same node here (:func:`femurbook.femur.loadcases.site_nodes`), so only
  the label would change.
* Bergmann et al. 2016 (PLoS ONE 11:e0155612), OrthoLoad HIP III means at the force peak, right
  femur: one-legged stance (73.6, -15.0, -248.8), level walking (67.7, -23.6, -235.8), sit-to-stand
  (86.1, -23.4, -194.5): **verified against a stored copy of the data** -- they are the means over
  patients of the per-patient files ``data/OrthoLoad/Forces/H*_{OLS,LW,SU}.xml`` of
  RWTHmediTEC/HipJointForceModel (commit 1116cef; each a patient's mean over the peak-force phase,
  extracted from OrthoLoad's HIP III data collection by that repository's
  ``createOrthoLoadForceData.m``), shipped here as ``femurbook/data/orthoload-hip3.json``. The data's
  means (:data:`ORTHOLOAD_HIP3`) differ from the values in use by at most 0.04 %BW (the rounding to
  0.1), so the activities keep them. Ten patients walk and stand; nine stand up (H1 has no stand-up
  file). The spread over patients (sample SD, %BW) is large: stance (19.5, 13.9, 27.3), walking
  (14.3, 14.5, 19.0), sit-to-stand (37.8, 15.8, 59.3); resultants 260.7 +- 28.7, 247.1 +- 20.3 and
  215.0 +- 68.5 %BW. Not checked against the paper's own tables, which were not read. The default
  :data:`BODY_WEIGHT` rests on the stance row and is unchanged.

The Bergmann et al. 2016 frame is not exactly ours. That repository's ``createFemurCS_TFM_Bergmann2016.m``
defines it (for a right femur, RAS): origin at the head centre, z from P2 (where the femoral mid-line
passes the intercondylar notch) to P1 (the point of the neck axis closest to the shaft axis),
y = z x (posterior condylar line, medial to lateral), x = y x z (lateral). Ours takes z along the
diaphyseal shaft axis. :func:`bergmann2016_conversion` builds their frame on a femur's own surface
(P2: the centroid of the cross-section at the height of the roof of the intercondylar notch) and
returns the whole conversion, our mirror followed by a rotation (determinant -1). On the LLP26 mean
femur that rotation is 3.7 degrees about an axis within 12 degrees of x: their z leans forward against
ours, because the distal femur lies behind the diaphyseal axis (the femoral bow). Applied to the data
it turns each mean hip force by about 3.7 degrees and makes its posterior component larger by 13 to
16 %BW (stance y from -15.0 to -31.4, walking from -23.6 to -39.1, sit-to-stand from -23.4 to -36.5
%BW), about one SD of that component over patients; x and z change by at most 1.6 %BW. The
activities use the plain mirror (:func:`from_orthoload`), unchanged: P2 is a landmark found here only
approximately, and the shift is within the spread over patients. ``bergmann2016_conversion`` is there
for a study of that choice.
"""
from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from .loads import TABLE1

#: the site of each force of the paper's Table 1 (:data:`femurbook.femur.loads.TABLE1`, the one
#: definition, keyed by the base model's load groups): its joint contact force is the hip contact
TABLE1_SITES = MappingProxyType({"joint_contact": "hip_contact", "abductors": "abductors",
                                 "iliotibial_band": "iliotibial_band"})

#: OrthoLoad HIP III means at the force peak (Bergmann et al. 2016), %BW, right femur,
#: x lateral, y anterior, z superior (the source's frame), rounded to 0.1 %BW: the means of the
#: per-patient data (:data:`ORTHOLOAD_HIP3`, verified against the stored copy of the data).
ORTHOLOAD_2016 = {
    "stance": (73.6, -15.0, -248.8),
    "walking": (67.7, -23.6, -235.8),
    "sit_to_stand": (86.1, -23.4, -194.5),
}

#: Heller et al. (2005) simplified load profiles at the hip contact peak, %BW, Bergmann's
#: femur frame (x medial, y anterior, z superior, left femur) = ours. Walking: checked against an
#: independent transcription; stairs: only the hip contact resultant checked (see the module text).
HELLER_2005 = {
    "walking": {
        "hip_contact": (-54.0, -32.8, -229.2),
        "abductors": (58.0, 4.3, 86.5),
        "tensor_fasciae_latae_proximal": (7.2, 11.6, 13.2),
        "tensor_fasciae_latae_distal": (-0.5, -0.7, -19.0),
        "vastus_lateralis": (-0.9, 18.5, -92.9),
    },
    "stairs": {
        "hip_contact": (-59.3, -60.6, -236.3),
        "abductors": (70.1, 28.8, 84.9),
        "tensor_fasciae_latae_proximal": (10.5, 3.0, 12.8),
        "tensor_fasciae_latae_distal": (-0.5, -0.8, -16.8),
        "vastus_lateralis": (-2.2, 22.4, -135.1),
        "vastus_medialis": (-8.8, 39.6, -267.1),
    },
}

#: published resultants (%BW) the hip contact forces are checked against: Bergmann et al. 2001, abstract
BERGMANN_2001_RESULTANT = {"walking": 238.0, "stairs": 251.0}

#: OrthoLoad HIP III per-patient data (Bergmann et al. 2016), from ``femurbook/data/orthoload-hip3.json``
#: (the files of RWTHmediTEC/HipJointForceModel, EUPL-1.2): {activity: {"n", "patients",
#: "mean", "sd" (sample SD over patients) (3,) %BW, right femur, x lateral, y anterior, z superior;
#: "resultant_mean", "resultant_sd" %BW; "body_weight_N" of each patient}}. Recomputed from the data
#: by ``tests/test_load_sources.py``.
ORTHOLOAD_HIP3 = {
    "stance": {"n": 10, "mean": (73.620, -14.974, -248.792), "sd": (19.543, 13.865, 27.329),
               "resultant_mean": 260.749, "resultant_sd": 28.689},
    "walking": {"n": 10, "mean": (67.704, -23.621, -235.817), "sd": (14.306, 14.496, 19.001),
                "resultant_mean": 247.141, "resultant_sd": 20.298},
    "sit_to_stand": {"n": 9, "mean": (86.066, -23.441, -194.473), "sd": (37.750, 15.769, 59.261),
                     "resultant_mean": 214.975, "resultant_sd": 68.508},
}
#: the shipped per-patient file and where it comes from
ORTHOLOAD_HIP3_FILE = "orthoload-hip3.json"
ORTHOLOAD_HIP3_SOURCE = ("RWTHmediTEC/HipJointForceModel, commit 1116cefe55e88788f00e6d3243f0ba862ce2f57e, "
                         "data/OrthoLoad/Forces/H*_{LW,OLS,SU}.xml (EUPL-1.2)")

#: GIBBON's femur-load demonstration (gibbonCode/GIBBON docs/DEMO_febio_0062_femur_load_01.m, commit
#: 0a948dc), N, its own frame; 8.73 N per %BW times Heller's vasti with y reversed (see the module text)
GIBBON_DEMO_N = {
    ("walking", "vastus_lateralis"): (-7.857, -161.505, -811.017),
    ("stairs", "vastus_lateralis"): (-19.206, -195.552, -1179.423),
    ("stairs", "vastus_medialis"): (-76.824, -345.708, -2331.783),
    ("walking and stairs", "abductors"): (564.831, -132.696, 704.511),
}

#: the words of a source check, strongest first
VERDICTS = ("verified", "verified against a stored copy of the data", "one secondary source",
            "resultant verified", "unverified")

_T1 = "Phillips, Table 1"
_SAM = "SAMforFEM src/FemForce.cxx transcription of Heller et al. 2005 (walking)"
_GIB = "GIBBON DEMO_febio_0062_femur_load_01.m: magnitudes x 8.73 N/%BW every digit, y of opposite sign"
_B01 = "Bergmann et al. 2001, abstract (resultant only)"
#: {(activity, site): (verdict, what it was checked against)}; verdicts in :data:`VERDICTS`:
#: "verified" (against the primary source itself), "verified against a stored copy of the data",
#: "one secondary source" (an independent transcription), "resultant verified" (magnitude only),
#: "unverified"
SOURCE_CHECK = {
    **{("stance", site): ("verified", _T1) for site in TABLE1_SITES.values()},
    **{("walking", site): ("one secondary source", _SAM) for site in HELLER_2005["walking"]},
    ("walking", "vastus_lateralis"): ("one secondary source", _SAM + "; and " + _GIB),
    ("stairs", "hip_contact"): ("resultant verified", _B01),
    **{("stairs", site): ("unverified", "no transcription found; GIBBON's abductor force is neither Heller set")
       for site in HELLER_2005["stairs"] if site != "hip_contact"},
    **{("stairs", site): ("one secondary source", _GIB) for site in ("vastus_lateralis", "vastus_medialis")},
    **{(f"orthoload_{name}", "hip_contact"): ("verified against a stored copy of the data",
                                              f"mean of the per-patient files, {ORTHOLOAD_HIP3_SOURCE}; "
                                              "Bergmann et al. 2016 tables not read") for name in ORTHOLOAD_2016},
}


def orthoload_patients() -> dict:
    """The shipped OrthoLoad HIP III per-patient data: {activity: (patients (n,) str, body weight (n,) N,
    hip contact (n, 3) %BW, right femur, x lateral, y anterior, z superior)}."""
    import json
    from importlib.resources import files

    doc = json.loads(files("femurbook").joinpath("data", ORTHOLOAD_HIP3_FILE).read_text(encoding="utf-8"))
    out = {}
    for name in ORTHOLOAD_2016:
        rows = [r for r in doc["patients"] if r["activity"] == name]
        out[name] = (np.array([r["patient"] for r in rows]), np.array([r["body_weight_N"] for r in rows]),
                     np.array([r["hip_contact_percent_bw"] for r in rows], float))
    return out


def orthoload_statistics() -> dict:
    """Mean and spread over patients of the shipped data, in the shape of :data:`ORTHOLOAD_HIP3`."""
    out = {}
    for name, (ids, _, f) in orthoload_patients().items():
        r = np.linalg.norm(f, axis=1)
        out[name] = {"n": len(ids), "mean": f.mean(axis=0), "sd": f.std(axis=0, ddof=1),
                     "resultant_mean": float(r.mean()), "resultant_sd": float(r.std(ddof=1))}
    return out


def from_orthoload(force_pct) -> np.ndarray:
    """An OrthoLoad force (right femur: x lateral, y anterior, z superior) in our left-femur
    frame (x medial, y anterior, z superior): the x component changes sign."""
    f = np.asarray(force_pct, float)
    return np.array([-f[0], f[1], f[2]])


#: the mirror of a right femur onto a left one, in our frame (x -> -x): determinant -1
MIRROR = np.diag([-1.0, 1.0, 1.0])


def bergmann2016_conversion(vertices, faces, frame) -> np.ndarray:
    """(3, 3) matrix C taking a force in the Bergmann et al. 2016 frame of the mirrored (right) femur
    to our frame of the left femur: ``f_ours = C @ f_2016``; C = Q @ MIRROR with Q a rotation.

    ``vertices``, ``faces``: the left femur's surface in our frame (mm); ``frame``: its landmarks
    (``landmarks.femur_frame``, in our frame). The 2016 frame follows createFemurCS_TFM_Bergmann2016.m
    of RWTHmediTEC/HipJointForceModel; P1 is the point of the neck axis closest to the shaft axis,
    P2 the centroid of the cross-section at the height of the roof of the intercondylar notch (the
    most proximal distally facing surface between the condyles).
    """
    from ..fe.geometry import triangle_normals
    from . import landmarks as _lm

    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    z = np.array([0.0, 0.0, 1.0])
    sp, nd = np.asarray(frame["shaft_point"], float), np.asarray(frame["neck_direction"], float)
    # P1: closest points of the neck axis (t nd) and the shaft axis (sp + s z)
    t, _ = np.linalg.solve(np.array([[nd @ nd, -nd @ z], [nd @ z, -1.0]]), np.array([sp @ nd, sp @ z]))
    p1 = t * nd
    # P2: the mid-line (a cross-section's centroid) at the height of the notch roof
    mc, lc = (np.asarray(frame[k], float) for k in ("medial_condyle_posterior", "lateral_condyle_posterior"))
    n = triangle_normals(v, f)
    n = n / np.linalg.norm(n, axis=1)[:, None]
    c = v[f].mean(axis=1)
    width = abs(mc[0] - lc[0])
    distal = float(frame["distal_end"])
    notch = ((np.abs(c[:, 0] - 0.5 * (mc[0] + lc[0])) < 0.2 * width) & (c[:, 2] < distal + 0.12 * frame["length"])
             & (n[:, 2] < -0.5))
    height = c[notch, 2].max()
    p2 = _lm.section_centroid(_lm.plane_section(v, f, np.array([0.0, 0.0, height]), z))
    # the 2016 axes of the mirrored femur (RAS), in mirrored coordinates
    zz = MIRROR @ (p1 - p2)
    zz /= np.linalg.norm(zz)
    yy = np.cross(zz, MIRROR @ (lc - mc))
    yy /= np.linalg.norm(yy)
    xx = np.cross(yy, zz)
    rot = np.vstack([xx, yy, zz])  # rows: their axes
    return MIRROR @ rot.T


#: body weight (N) at which the paper's stance hip contact equals the OrthoLoad stance peak
BODY_WEIGHT = math.hypot(*TABLE1["joint_contact"]) / math.hypot(*ORTHOLOAD_2016["stance"]) * 100.0  # exact on any CPU

ACTIVITIES = ("stance", "walking", "stairs", "sit_to_stand")
SOURCES = {
    "stance": "Phillips, Table 1 (one-legged stance)",
    "walking": "Heller et al. 2005, level walking (hip contact of Bergmann et al. 2001)",
    "stairs": "Heller et al. 2005, stair climbing (hip contact of Bergmann et al. 2001; vasti from one secondary "
              "source; abductor and tensor fasciae latae forces unverified)",
    "sit_to_stand": "Bergmann et al. 2016, OrthoLoad HIP III mean of 9 patients, stand up (hip contact only; "
                    "verified against a stored copy of the per-patient data)",
}
