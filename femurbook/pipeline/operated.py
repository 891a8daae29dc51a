"""``femurbook run --implant SPEC``: the quick femur after a hip replacement beside the intact one.

:func:`shielding_run` builds the operated femur of a stem description
(:mod:`femurbook.femur.stem_spec`) and the intact femur meshed as it is
(:func:`femurbook.femur.reference.build_intact_reference`), adapts both to convergence under
the same loads (the paper's Table 1) with the same parameters, and measures bone per Gruen
zone over the same regions: below the cut, outside the stem (:mod:`femurbook.results.shielding`).
:func:`run_operated` writes that into a results folder: ``operated.json`` (the table, the
stem, the runs), ``results.md``, ``gruen_zones.png`` (a bar chart per zone),
``coronal_slice.png`` (the intact and the operated femur side by side) and ``stem.toml``
(the description as read). The folder lists only the files written.
Units: mm, mm³, N, MPa; changes in %.
"""
from __future__ import annotations

import re
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import io as _io
from ..errors import FemurbookError
from ..io import atomic_write
from ..method.mechanostat import PAPER
from .output import RUN_FILES, refuse_if_locked, write_json

FORMAT = "femurbook-operated-1"
#: the files a shielding run writes, in order
OPERATED_FILES = ("operated.json", "results.md", "gruen_zones.png", "coronal_slice.png", "stem.toml")
PARTS = ("trabecular", "cortical", "total")


def zone_table(intact: dict, operated: dict) -> dict:
    """{zone: {part: {"intact", "operated", "change_pct"}}} (mm³, %) of two zone-volume dicts
    (:func:`femurbook.results.shielding.zone_volumes`); the change is None where the intact zone is empty."""
    from ..results.shielding import ZONES

    out = {}
    for z in ZONES:
        out[z] = {}
        for p in PARTS:
            a, b = intact[z][p], operated[z][p]
            out[z][p] = {"intact": a, "operated": b, "change_pct": 100.0 * (b - a) / a if a > 0 else None}
    return out


def table_totals(table: dict) -> dict:
    """{part: {"intact", "operated", "change_pct"}}: the zones summed."""
    out = {}
    for p in PARTS:
        a = sum(row[p]["intact"] for row in table.values())
        b = sum(row[p]["operated"] for row in table.values())
        out[p] = {"intact": a, "operated": b, "change_pct": 100.0 * (b - a) / a if a > 0 else None}
    return out


def shielding_run(spec, params=PAPER, progress: bool = False, log=print, intact=None) -> dict:
    """Adapt the operated femur of ``spec`` (:class:`~femurbook.femur.stem_spec.StemSpec`) and the
    intact one meshed as it is, to convergence with ``params``; returns {"table", "totals",
    "operated", "intact", "models", "results", "times_s"} (models and results: the
    :class:`~femurbook.femur.implant.OperatedModel` / intact ``FemurModel`` and their
    ``AdaptationResult``). ``intact``: the (model, result) of an earlier run's intact femur, to be
    used again: it serves every stem of the same shape and mesh sizes, whatever its material."""
    from ..femur.implant import build_operated_model
    from ..femur.reference import build_intact_reference
    from ..method.adaptation import adapt
    from ..results import shielding as sh

    times = {}
    t = time.perf_counter()
    log(f"building the operated femur ({spec.name})")
    m = build_operated_model(spec.stem, spec.osteotomy, edge=spec.edge, stem_edge=spec.stem_edge)
    if intact is None:
        q = build_intact_reference(m.stem, edge=spec.edge, stem_edge=spec.stem_edge)  # the stem as meshed
    else:
        q, ri = intact
        if q.info.get("reference_for_stem") != repr(replace(m.stem, E=q_stem_E(q), nu=q_stem_nu(q))):
            raise FemurbookError("the intact femur given was meshed for a stem of another shape or size; "
                                 "leave intact out to mesh one for this stem")
    times["build"] = time.perf_counter() - t
    t = time.perf_counter()
    log("adapting the operated femur")
    ro = adapt(m.structure(), params, progress=progress, desc="operated")
    if intact is None:
        log("adapting the intact femur")
        ri = adapt(q.structure(), params, progress=progress, desc="intact")
    times["adapt"] = time.perf_counter() - t
    operated = sh.operated_zone_volumes(m, ro.bar_radius, ro.shell_thickness)
    intact = sh.element_zone_volumes(q.nodes, q.bars, ri.bar_radius, q.shells, ri.shell_thickness,
                                     m.stem.placement(m.landmarks), m.stem.length,
                                     plane=m.osteotomy.plane(m.landmarks),
                                     exclude=lambda p: m.stem.contains(p, m.landmarks))
    table = zone_table(intact, operated)

    def run_info(model, res):
        return {"iterations": res.iterations, "converged": bool(res.converged), "nodes": int(len(model.nodes)),
                "bars": int(len(model.bars)), "shells": int(len(model.shells))}

    info = run_info(m, ro)
    info["stem_segments"] = m.stem.segments

    return {"table": table, "totals": table_totals(table), "operated": info, "intact": run_info(q, ri),
            "models": {"operated": m, "intact": q}, "results": {"operated": ro, "intact": ri}, "times_s": times}


def q_stem_E(q) -> float:
    """The modulus (MPa) of the stem the intact femur ``q`` was meshed for (from its info)."""
    return float(re.search(r"\bE=([^,)]+)", q.info.get("reference_for_stem", "E=nan")).group(1))


def q_stem_nu(q) -> float:
    """Poisson's ratio of the stem the intact femur ``q`` was meshed for (from its info)."""
    return float(re.search(r"\bnu=([^,)]+)", q.info.get("reference_for_stem", "nu=nan")).group(1))


# --------------------------------------------------------------------------- figures
def zones_figure(table: dict):
    """Bars per Gruen zone: the % change of trabecular, cortical and total bone volume."""
    import matplotlib.pyplot as plt

    zones = sorted(table)
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    w = 0.27
    for k, (p, colour) in enumerate(zip(PARTS, ("0.65", "0.35", "tab:red"))):
        v = [np.nan if table[z][p]["change_pct"] is None else table[z][p]["change_pct"] for z in zones]
        ax.bar(np.arange(len(zones)) + (k - 1) * w, v, w, label=p, color=colour)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(np.arange(len(zones)), [f"zone {z}" for z in zones])
    ax.set_ylabel("bone volume, operated vs intact (%)")
    ax.legend(fontsize=9, frameon=False, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    return fig


def slice_figure(models: dict, results: dict, params=PAPER, width: float = 5.0):
    """The coronal slice (the plane of the head centre and the shaft axis, ``width`` mm thick) of
    the intact femur beside the operated one, the stem's edges in the slab in blue."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from ..femur.landmarks import HEAD_RADIUS
    from ..results.plots import _plane_axes, coronal_slice, proximal_plane_normal

    m = models["operated"]
    lm = m.landmarks
    centre = np.asarray(lm.get("head_centre", np.zeros(3)), float)
    normal = proximal_plane_normal(lm)
    R = float(lm.get("head_radius", HEAD_RADIUS))
    gt = np.asarray(lm.get("greater_trochanter_lateral", [-3.2 * R, 0, 0]), float)
    tip = np.asarray(lm["stem_tip"], float)
    _, e1, e2 = _plane_axes(normal)
    limits = ((min(gt[0], -2.5 * R) - 8.0, R + 8.0), (float((tip - centre) @ e2) - 30.0, R + 8.0))
    fig, axes = plt.subplots(1, 2, figsize=(7.6, 6.4), sharey=True)
    for ax, key, title in zip(axes, ("intact", "operated"), ("intact", "with the stem")):
        model, res = models[key], results[key]
        coronal_slice(model.nodes, model.bars, res.bar_radius, model.shells, res.shell_thickness, centre=centre,
                      normal=normal, width=width, params=params, ax=ax, title=f"{title} ({res.iterations} iterations)",
                      limits=limits)
    X = m.nodes - centre
    edges = np.concatenate([m.stem_tets[:, [a, b]] for a, b in ((0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3))])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    d = X @ normal
    sel = np.abs(0.5 * (d[edges[:, 0]] + d[edges[:, 1]])) <= 0.5 * width
    P = np.column_stack([X @ e1, X @ e2])
    axes[1].add_collection(LineCollection(P[edges[sel]], colors="tab:blue", linewidths=0.3, alpha=0.6, zorder=0))
    fig.tight_layout()
    return fig


def _write_png(path, draw) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig = draw()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130, pil_kwargs={"compress_level": 1})
    plt.close(fig)
    atomic_write(path, buf.getvalue())


# --------------------------------------------------------------------------- the results folder
def _fmt(v, pct=False):
    if v is None:
        return "–"
    return f"{v:+.0f} %" if pct else f"{v:.0f}"


def results_md(summary: dict) -> str:
    """The results page: the stem, the runs, the per-zone table and the totals, the files."""
    st = summary["stem"]
    lines = ["# The femur with a hip stem beside the intact femur", "",
             f"Stem: {st['name']} ({st['file']}); material {st['material']['name'] or 'not named'}, "
             f"E = {st['material']['E']:g} MPa, ν = {st['material']['nu']:g}"
             + (f" (source: {st['material']['source']})" if st['material']['source'] else "") + "; "
             f"body {st['stem']['length']:g} mm long.", "",
             f"Both femurs meshed alike (edge {st['mesh']['edge']:g} mm, {st['mesh']['stem_edge']:g} mm near the stem) "
             f"and adapted under the same loads (the paper's Table 1). Intact: {summary['intact']['iterations']} "
             f"iterations ({'converged' if summary['intact']['converged'] else 'NOT converged'}); operated: "
             f"{summary['operated']['iterations']} iterations "
             f"({'converged' if summary['operated']['converged'] else 'NOT converged'}).", "",
             "Bone volume per Gruen zone (mm³), counted where both femurs have bone: below the cut, outside the stem.",
             "", "| zone | trabecular, intact | trabecular, operated | change | cortical, intact | cortical, operated "
             "| change | total, change |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    rows = list(summary["zones"].items()) + [("all", summary["totals"])]
    for z, row in rows:
        tb, ct, tot = row["trabecular"], row["cortical"], row["total"]
        lines.append(f"| {z} | {_fmt(tb['intact'])} | {_fmt(tb['operated'])} | {_fmt(tb['change_pct'], True)} | "
                     f"{_fmt(ct['intact'])} | {_fmt(ct['operated'])} | {_fmt(ct['change_pct'], True)} | "
                     f"{_fmt(tot['change_pct'], True)} |")
    lines += ["", "Files: " + ", ".join(summary["files"]) + ".", ""]
    return "\n".join(lines)


def _check_folder(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise FemurbookError(f"--out {out} exists and is not a folder")
    refuse_if_locked(out)
    _io.check_writable(out)
    present = [f for f in OPERATED_FILES + RUN_FILES if (out / f).exists()]
    if present and not force:
        raise FemurbookError(f"{out}/ already holds results ({', '.join(present[:3])}); nothing was changed. "
                             "Use --force to overwrite them, or --out to choose another folder")


def write_folder(out, spec, run: dict, params=PAPER, make_figures: bool = True) -> dict:
    """Write the results of :func:`shielding_run` ``run`` of ``spec`` into ``out`` (created if need be;
    the shielding files of an earlier run there removed first): returns the summary it wrote."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name in OPERATED_FILES:  # with --force: no file of an earlier run is left to be taken for this one's
        (out / name).unlink(missing_ok=True)
    files = []
    source = Path(spec.path)
    if source.is_file():
        atomic_write(out / "stem.toml", source.read_bytes())
        files.append("stem.toml")
    if make_figures:
        _write_png(out / "gruen_zones.png", lambda: zones_figure(run["table"]))
        files.append("gruen_zones.png")
        _write_png(out / "coronal_slice.png", lambda: slice_figure(run["models"], run["results"], params))
        files.append("coronal_slice.png")
    summary = {"format": FORMAT, "stem": spec.to_dict(), "operated": run["operated"], "intact": run["intact"],
               "zones": {str(z): row for z, row in run["table"].items()}, "totals": run["totals"],
               "tip_depth_mm": _tip_depth(), "times_s": {k: round(v, 1) for k, v in run["times_s"].items()}}
    summary["files"] = ["operated.json", "results.md"] + files
    write_json(out / "operated.json", summary)
    atomic_write(out / "results.md", results_md(summary))
    return summary


def run_operated(spec=None, out="femurbook-implant", force: bool = False, params=PAPER, progress: bool = True,
                 make_figures: bool = True, log=print) -> dict:
    """The shielding run of the stem file ``spec`` (a path; None: the shipped default; or a
    :class:`~femurbook.femur.stem_spec.StemSpec`) into the folder ``out``; returns the summary
    (also ``operated.json``). The folder is checked before the long work and written only after it."""
    from ..femur.stem_spec import StemSpec, read_stem_spec

    t0 = time.perf_counter()
    spec = spec if isinstance(spec, StemSpec) else read_stem_spec(spec)
    out = Path(out)
    _check_folder(out, force)
    run = shielding_run(spec, params=params, progress=progress, log=log)
    summary = write_folder(out, spec, run, params=params, make_figures=make_figures)
    summary["times_s"]["wall"] = round(time.perf_counter() - t0, 1)
    write_json(out / "operated.json", summary)
    atomic_write(out / "results.md", results_md(summary))
    log(f"results written to {out}/ in {summary['times_s']['wall']:.0f} s")
    return summary


def _tip_depth() -> float:
    from ..results.shielding import TIP_DEPTH

    return TIP_DEPTH


#: ``femurbook run`` options a shielding run does not take (it is the quick femur, the paper's
#: loads and supports, bars, the paper's parameters)
_NOT_WITH_IMPLANT = ("edge", "resume", "loads", "contact", "supports", "stimulus", "cycles", "body_weight",
                     "trabeculae", "surface", "side", "units", "preset", "max_iter")


def run_from_arguments(args) -> int:
    """``femurbook run --implant SPEC`` from the parsed command line."""
    given = [name for name in _NOT_WITH_IMPLANT if getattr(args, name, None) not in (None, False)]
    if given:
        flag = "--" + given[0].replace("_", "-")
        raise FemurbookError(f"--implant runs the quick femur under the paper's loads and parameters; {flag} does not "
                             f"apply to it: leave {flag} out (the stem file sets the mesh)")
    spec = None if args.implant.strip() in ("default", "") else args.implant
    run_operated(spec, out=args.out, force=args.force, progress=not args.no_progress,
                 make_figures=not args.no_figures)
    return 0
