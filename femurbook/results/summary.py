"""The summary of a run: the paper's results measured on an adapted femur, side by side
with the paper's own numbers.

* :data:`PAPER_RESULTS` -- the paper's Results and Discussion in numbers;
* :func:`femur_summary` -- the JSON-ready summary of a run (``summary.json``);
* :func:`paper_table` -- the Markdown table of ours against the paper's (``results.md``);
* :func:`stable_numbers` -- floats rounded to the digits every machine agrees on.
"""
from __future__ import annotations

import numpy as np

from ..fe.geometry import triangle_areas
from ..method.mechanostat import effective_sections
from . import regions
from .anatomy import anatomy_null_models
from .measures import (
    bar_groups, bvtv_cylinder, bvtv_sphere, nodal_connectivity, region_thickness, shell_centroids,
    thickness_along_axis, unit_vector,
)


# ------------------------------------------------------------------ the femur, side by side with the paper
#: The paper's results (Phillips, Results and Discussion).
PAPER_RESULTS = {
    "iterations": 42,
    "effective_bars": 63682,
    "total_bars": 218717,
    "total_shells": 10410,
    "effective_fraction": 63682 / 218717,
    "trabecular_volume_mm3": 16508.0,
    "cortical_volume_mm3": 81506.0,
    "connectivity_base": {"mean": 21.30, "sd": 5.51},
    "connectivity_converged": {"mean": 9.96, "sd": 5.02},
    "bvtv": {"5": 0.802, "10": 0.534, "15": 0.290},
}


def femur_summary(nodes, bars, shells, landmarks, result, load_direction=None) -> dict:
    """The paper's results and the qualitative anatomy, measured on an adapted femur.

    Works in the femur frame (origin at the head centre, z along the shaft pointing
    proximally, x medial). ``result`` is an :class:`~femurbook.method.adaptation.AdaptationResult`.
    Returns a JSON-ready dict (numbers in mm, mm³, strain).
    """
    if load_direction is None:  # the joint contact force of the paper's Table 1
        from ..femur import TABLE1

        load_direction = TABLE1["joint_contact"]
    nodes = np.asarray(nodes, float)
    bars = np.asarray(bars, np.int64)
    shells = np.asarray(shells, np.int64)
    radius, thick = result.bar_radius, result.shell_thickness
    eff = result.effective
    area = np.pi * radius**2
    n = len(nodes)
    f = regions.frame(nodes, landmarks)
    head, axis, z_top, z_bot = f.head, f.axis, f.z_top, f.z_bot

    out = {
        "iterations": result.iterations,
        "converged": bool(result.converged),
        "effective_bars": result.effective_bars,
        "total_bars": result.total_bars,
        "effective_fraction": result.effective_bars / max(result.total_bars, 1),
        "total_shells": int(len(shells)),
        "nodes": int(n),
        "trabecular_volume_mm3": float(result.history["trabecular_volume_mm3"][-1]),
        "cortical_volume_mm3": float(result.history["cortical_volume_mm3"][-1]),
    }
    base = nodal_connectivity(bars, n)
    conv = nodal_connectivity(bars, n, active=eff, connected_only=True)
    conv_all = nodal_connectivity(bars, n, active=eff)
    out["connectivity_base"] = {"mean": base["mean"], "sd": base["sd"]}
    out["connectivity_converged"] = {"mean": conv["mean"], "sd": conv["sd"], "nodes": conv["nodes"]}
    out["connectivity_converged_all_nodes"] = {"mean": conv_all["mean"], "sd": conv_all["sd"],
                                               "nodes": conv_all["nodes"]}
    out["bvtv"] = {str(R): bvtv_sphere(nodes, bars, area, head, float(R), active=eff) for R in (5, 10, 15)}

    # cortex: thickness along the shaft, and over the head / neck
    areas = triangle_areas(nodes, shells)
    cen = shell_centroids(nodes, shells)
    prof = thickness_along_axis(nodes, shells, thick, areas, np.zeros(3), axis,
                                np.linspace(z_bot, z_top, 23))
    out["cortex"] = {
        "head_mm": region_thickness(thick, areas, regions.head_cortex(cen, f)),
        "neck_mm": region_thickness(thick, areas, regions.neck_cortex(cen, f)),
        "diaphysis_mm": region_thickness(thick, areas, regions.diaphysis(cen, f)),
        "profile_z_mm": [float(v) for v in prof["centres"]],
        "profile_thickness_mm": [None if not np.isfinite(v) else float(v) for v in prof["thickness"]],
    }
    out["cortex"]["diaphysis_over_head"] = out["cortex"]["diaphysis_mm"] / out["cortex"]["head_mm"]

    # medullary canal: bars in a cylinder on the shaft axis, mid-diaphysis, against the head
    c = regions.canal(nodes, shells, f)
    canal = bvtv_cylinder(nodes, bars, area, c.origin, c.axis, c.radius, c.z0, c.z1, active=eff)
    base_canal = bvtv_cylinder(nodes, bars, np.pi * result.bar_radius_at(0) ** 2, c.origin, c.axis, c.radius, c.z0,
                               c.z1, active=effective_sections(result.bar_sections[0]))
    out["medullary_canal"] = {"bvtv": canal, "bvtv_base": base_canal, "radius_mm": c.radius,
                              "z_range_mm": [c.z0, c.z1], "shaft_outer_radius_mm": c.outer_radius,
                              "head_bvtv_10": out["bvtv"]["10"]}

    # Ward's triangle: the lowest over the mean local BV/TV in Ward's region, the measure its null model checks
    null_models = anatomy_null_models(nodes, bars, shells, landmarks, result, load_direction)
    w = null_models["wards_triangle"]
    out["wards_triangle"] = None if w is None else {
        "minimum_bvtv": w["minimum_bvtv"], "mean_bvtv": w["mean_bvtv"], "ratio": w["observed"], "at_mm": w["at_mm"],
        "probe_radius_mm": w["probe_radius_mm"], "candidates": w["probes"]}

    # tensile and compressive groups in the head and neck
    mids = 0.5 * (nodes[bars[:, 0]] + nodes[bars[:, 1]])
    in_head = regions.head(mids, f)
    jcf = unit_vector(load_direction)
    gh = bar_groups(nodes, bars, area, result.bar_strain, active=eff, region=in_head, reference=jcf)
    gp = bar_groups(nodes, bars, area, result.bar_strain, active=eff, region=regions.proximal(mids, f) & ~in_head,
                    reference=axis)
    out["groups"] = {"head_vs_joint_force": gh, "proximal_vs_shaft_axis": gp}
    out["null_models"] = null_models
    return stable_numbers(out)


#: significant digits a summary keeps (see ``stable_numbers``)
SIGNIFICANT_DIGITS = 9


def stable_numbers(obj, digits: int = SIGNIFICANT_DIGITS):
    """``obj`` with every float rounded to ``digits`` significant digits (dicts, lists, arrays too).

    Sums, angles and means of identical sections still differ in their last bits between
    CPUs (SIMD widths change the order of additions; vectorised arccos is not correctly
    rounded). Nine digits are far more than any figure needs and far fewer than the
    sixteen that differ, so a summary reads the same on every machine.
    """
    if isinstance(obj, dict):
        return {k: stable_numbers(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(stable_numbers(v, digits) for v in obj)
    if isinstance(obj, np.ndarray) and obj.dtype.kind == "f":
        return np.array([float(f"{x:.{digits}g}") for x in obj.ravel()]).reshape(obj.shape)
    if isinstance(obj, (float, np.floating)):
        return float(f"{float(obj):.{digits}g}")
    return obj


def paper_table(summary: dict, paper: dict = PAPER_RESULTS) -> str:
    """Markdown table: our results next to the paper's."""
    def f(v, nd=0):
        return "–" if v is None else (f"{v:,.{nd}f}" if isinstance(v, (int, float)) else str(v))

    s, p = summary, paper
    rows = [
        ("iterations to convergence", f(s["iterations"]) + ("" if s["converged"] else " (not converged)"),
         f(p["iterations"])),
        ("bars in the base model", f(s["total_bars"]), f(p["total_bars"])),
        ("shells", f(s["total_shells"]), f(p["total_shells"])),
        ("effective bars at the end", f"{s['effective_bars']:,} ({s['effective_fraction']:.0%})",
         f"{p['effective_bars']:,} ({p['effective_fraction']:.0%})"),
        ("trabecular volume (mm³)", f(s["trabecular_volume_mm3"]), f(p["trabecular_volume_mm3"])),
        ("cortical volume (mm³)", f(s["cortical_volume_mm3"]), f(p["cortical_volume_mm3"])),
        ("nodal connectivity, base", f"{s['connectivity_base']['mean']:.2f} (SD {s['connectivity_base']['sd']:.2f})",
         f"{p['connectivity_base']['mean']:.2f} (SD {p['connectivity_base']['sd']:.2f})"),
        ("nodal connectivity, converged (nodes keeping a bar)",
         f"{s['connectivity_converged']['mean']:.2f} (SD {s['connectivity_converged']['sd']:.2f})",
         f"{p['connectivity_converged']['mean']:.2f} (SD {p['connectivity_converged']['sd']:.2f})"),
    ]
    for R in ("5", "10", "15"):
        rows.append((f"femoral-head BV/TV, sphere radius {R} mm", f"{s['bvtv'][R]:.3f}", f"{p['bvtv'][R]:.3f}"))
    lines = ["| quantity | femurbook | paper |", "| --- | ---: | ---: |"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines) + "\n"
