"""What a study may vary and collect: the factors (shape modes, mechanostat values, mesh,
neighbours, loads), their accepted ranges and paper defaults, and the outputs read from a
run's ``summary.json`` (plus the study's own :func:`calcar_thickness`).
"""
from __future__ import annotations

import numpy as np

from ...errors import FemurbookError
from ...fe.geometry import triangle_areas
from ..options import STUDY_CHOICES


class StudyError(FemurbookError):
    """A study file that cannot be run: unknown factor or output, bad range, inconsistent values."""


# --------------------------------------------------------------------------- factors
#: Numeric factors other than the shape modes: name -> (description, unit, lower bound, upper bound).
#: Bounds are the values the model accepts (open below when 0).
NUMERIC_FACTORS = {
    "target_strain": ("target strain of the mechanostat", "strain", 0.0, 0.02),
    "lazy_zone_low": ("low end of the lazy zone", "strain", 0.0, 0.02),
    "lazy_zone_high": ("high end of the lazy zone", "strain", 0.0, 0.02),
    "resorption_strain": ("top of the dead zone (minimum-size bars below it are removed)", "strain", 0.0, 0.02),
    "k": ("nearest neighbours each node is joined to by bars (paper: 16)", "", 3, 64),
    "edge": ("target tet edge of the mesh", "mm", 0.0, 20.0),
    "load_scale": ("factor on every Table 1 load (1: the paper's load case)", "", 0.0, 10.0),
    "stem_E": ("Young's modulus of the hip stem (with implant; default: the stem file's)", "MPa", 0.0, 1.0e6),
    "stem_length": ("body length of the hip stem (with implant; default: the stem file's)", "mm", 0.0, 300.0),
}
#: Whole-number factors.
INTEGER_FACTORS = ("k",)
#: Factors whose values are not numbers: the study's own, then every run option a study may vary
#: (:data:`femurbook.pipeline.options.STUDY_CHOICES`: contact, supports, stimulus, trabeculae).
CATEGORICAL_FACTORS = {
    "surface": "a closed femur surface file (STL, OBJ, PLY, VTK); \"\" for the LLP26 femur",
    "loads": "activities as load cases, e.g. \"stance,walking,stairs\" (femurbook.femur.loadcases); \"\" for the paper's",
    "cycles": "cycles per day of the activities for stimulus \"daily\", e.g. \"walking=6000,stairs=50\"; \"\" for none",
    "implant": "a hip stem file (TOML, as `femurbook run --implant`; \"default\" for the shipped one): the run is "
               "the quick femur with the stem beside the intact one; \"\" for the intact femur alone",
} | {o.name: " or ".join(f'"{c}"' for c in o.choices) + ": " + o.help for o in STUDY_CHOICES.values()}
CHOICES = {o.name: o.choices for o in STUDY_CHOICES.values()}
#: The value a factor has in a run that does not vary it (the paper's).
DEFAULTS = {"target_strain": 1250e-6, "lazy_zone_low": 1000e-6, "lazy_zone_high": 1500e-6,
            "resorption_strain": 250e-6, "k": 16, "edge": None, "load_scale": 1.0, "surface": "", "loads": "",
            "cycles": "", "implant": "", "stem_E": None, "stem_length": None} | {o.name: o.default for o in STUDY_CHOICES.values()}
#: Keys allowed in ``[base]`` besides the factors.
BASE_KEYS = {"quick": bool, "max_iter": int, "figures": bool, "units": str, "side": str, "preset": str}


def known_factors() -> list[str]:
    """Every factor name a study file may use (``mode_1`` ... ``mode_26`` for the LLP26 modes)."""
    from ...femur.shape_model import n_modes

    return [f"mode_{i}" for i in range(1, n_modes() + 1)] + list(NUMERIC_FACTORS) + list(CATEGORICAL_FACTORS)


def _is_mode(name: str) -> bool:
    return name.startswith("mode_") and name[5:].isdigit()


def _default(name: str):
    return 0.0 if _is_mode(name) else DEFAULTS[name]


# --------------------------------------------------------------------------- outputs
#: Outputs a study can collect: name -> description. Dotted names are keys of a run's
#: summary.json; the landmark names are measured on the femur before it is adapted.
OUTPUTS = {
    "iterations": "iterations to convergence",
    "converged": "1 if the run converged, 0 if it stopped at max_iter",
    "effective_bars": "bars above the near-zero radius at convergence",
    "total_bars": "bars in the model",
    "effective_fraction": "effective bars / total bars",
    "total_shells": "shells in the model",
    "nodes": "nodes in the model",
    "trabecular_volume_mm3": "volume of the effective bars, mm³",
    "cortical_volume_mm3": "volume of the cortical shells, mm³",
    "connectivity_base.mean": "mean bars per node, base model",
    "connectivity_converged.mean": "mean effective bars per connected node, converged",
    "connectivity_converged.sd": "SD of effective bars per connected node, converged",
    "bvtv.5": "femoral-head BV/TV within 5 mm of the head centre",
    "bvtv.10": "femoral-head BV/TV within 10 mm",
    "bvtv.15": "femoral-head BV/TV within 15 mm",
    "cortex.head_mm": "mean cortical thickness over the head, mm",
    "cortex.neck_mm": "mean cortical thickness over the neck, mm",
    "cortex.diaphysis_mm": "mean cortical thickness of the diaphysis, mm",
    "cortex.diaphysis_over_head": "diaphysis over head cortical thickness",
    "medullary_canal.bvtv": "BV/TV in the medullary canal",
    "wards_triangle.ratio": "Ward's triangle: minimum over mean BV/TV of the neck region",
    "groups.head_vs_joint_force.compression.volume_mm3": "volume of head bars in compression (the compressive group), mm³",
    "groups.head_vs_joint_force.tension.volume_mm3": "volume of head bars in tension, mm³",
    "groups.head_vs_joint_force.compression_fraction": "compressive share of the head's bar volume",
    "groups.head_vs_joint_force.compression.mean_angle_deg": "mean angle of compressive head bars to the joint force, degrees",
    "groups.proximal_vs_shaft_axis.compression_fraction": "compressive share of the proximal (non-head) bar volume",
    "calcar_mm": "mean cortical thickness of the calcar region (medial cortex below the neck), mm",
    "neck_shaft_angle": "neck-shaft angle, degrees",
    "anteversion": "anteversion angle, degrees",
    "femoral_offset": "femoral offset, mm",
    "length": "femur length, mm",
    "head_diameter": "femoral head diameter, mm",
}
#: outputs of a run with an implant: bone volume change per Gruen zone (and all zones), % of the intact femur's
OUTPUTS.update({f"gruen.{z}.{part}_change_pct": f"{part} bone volume in Gruen zone {z} with the stem, % change "
                "against the intact femur (implant runs)" for z in ("1", "2", "3", "4", "5", "6", "7", "all")
                for part in ("total", "trabecular", "cortical")})
LANDMARK_OUTPUTS = ("neck_shaft_angle", "anteversion", "femoral_offset", "length", "head_diameter")
DEFAULT_OUTPUTS = ("iterations", "effective_bars", "effective_fraction", "trabecular_volume_mm3",
                   "cortical_volume_mm3", "bvtv.10", "cortex.head_mm", "cortex.diaphysis_mm",
                   "groups.head_vs_joint_force.compression.volume_mm3", "calcar_mm", "neck_shaft_angle")


def axis_label(name: str) -> tuple[str, float]:
    """(axis label with its unit, scale) of a study column for a figure: a strain in µε (scale
    1e6), a length in mm, a volume in mm³, a shape mode in SD; a column without a unit by its name."""
    if _is_mode(name):
        return f"shape mode {name[5:]} (SD)", 1.0
    if name in NUMERIC_FACTORS:
        unit = NUMERIC_FACTORS[name][1]
        short = name.replace("_", " ")
        if unit == "strain":
            return f"{short} (µε)", 1e6
        return (f"{short} ({unit})" if unit else short), 1.0
    short = name.replace("groups.head_vs_joint_force.", "head ").replace("_mm3", "").replace("_mm", "")
    short = short.replace(".", " ").replace("_", " ")
    description = OUTPUTS.get(name, "")
    unit = description.rsplit(", ", 1)[1] if ", " in description else ""
    return (f"{short} ({unit})" if unit and len(unit) <= 8 else short), 1.0


def output_value(summary: dict, name: str) -> float:
    """The value of output ``name`` in a run's summary dict (NaN where the summary has none)."""
    if name in LANDMARK_OUTPUTS:
        v = (summary.get("landmarks") or {}).get(name)
    else:
        v = summary
        for part in name.split("."):
            v = v.get(part) if isinstance(v, dict) else None
    if v is None:
        return float("nan")
    return float(v)


def calcar_thickness(nodes, shells, thickness, landmarks) -> float:
    """Mean cortical thickness (mm, area-weighted) of the calcar region
    (:func:`femurbook.results.regions.calcar`: the thick medial cortex of the proximal shaft
    under the neck)."""
    from ...results import regions
    from ...results.measures import region_thickness, shell_centroids

    nodes, shells = np.asarray(nodes, float), np.asarray(shells, np.int64)
    mask = regions.calcar(shell_centroids(nodes, shells), regions.frame(nodes, landmarks))
    return float(region_thickness(np.asarray(thickness, float), triangle_areas(nodes, shells), mask))

