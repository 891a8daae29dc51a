"""A run's output folder: which files make it a run's folder, the checks before anything is
written, and the files written once the adaptation has converged.

:func:`prepare_folder` refuses a folder another run is writing to, one that cannot be written,
or one holding another run's results (unless resuming or forced); :func:`finish` measures the
adapted femur and writes ``summary.json``, ``history.csv``, ``results.md``, the figures, the
3D pictures and the converged model (``.npz``, ``.vtu``), each atomically
(:func:`femurbook.io.atomic_write`); :func:`load_run` reads a finished folder back.
Every JSON file of a run or a study goes through :func:`write_json` (one encoder, :func:`json_default`).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .. import io as _io
from ..errors import CheckpointError, FemurbookError
from ..femur.model import QUICK_EDGE  # target tet edge (mm) of ``--quick``
from ..io import atomic_write
from ..method.checkpoint import read_checkpoint
from ..method.record import AdaptationResult, history_csv
from ..results.figures import FIGURE5_STATES, slice_limits  # noqa: F401 (the book's names)
from ..results.figures import write_figures as figures

#: Files a run writes; a folder holding any of them is "another run's folder".
RUN_FILES = ("run.json", "summary.json", "history.csv", "checkpoint.npz", "converged.npz", "converged.vtu",
             "results.md", "fig4_mechanostat_zones.png", "fig5_coronal_slices.png",
             "fig6_tension_compression.png", "convergence.png", "cortical_thickness.png",
             "femur_3d.png", "adaptation.gif")


def json_default(o):
    """The JSON encoder's fallback for NumPy arrays and scalars (``json.dumps(..., default=json_default)``)."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def write_json(path, obj) -> None:
    """``obj`` as indented JSON at ``path``, atomically."""
    atomic_write(path, json.dumps(obj, indent=2, default=json_default))


def prepare_folder(out, resume: bool = False, force: bool = False, log=print, max_iter: int | None = None) -> Path:
    """Check the output folder without changing it: refuse a folder another run is writing to,
    one that cannot be written, or one holding another run's results (unless resuming or
    forced); with ``resume``, check its checkpoint can be read and holds no more iterations
    than ``max_iter``. Returns ``out``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FemurbookError(f"--out {out} exists and is not a folder")
    refuse_if_locked(out)
    _io.check_writable(out)
    present = [f for f in RUN_FILES if (out / f).exists()]
    checkpoint = out / "checkpoint.npz"
    if resume:
        if checkpoint.exists():
            try:
                done = int(read_checkpoint(checkpoint).history["iteration"][-1])
            except CheckpointError as err:
                raise CheckpointError(f"{err}. Nothing was changed; --force starts afresh in {out}/ (replacing "
                                      "that run), or --out chooses another folder") from None
            if max_iter is not None and done > max_iter:
                raise FemurbookError(f"the run in {out}/ has done {done} iterations already, more than --max-iter "
                                     f"{max_iter}; nothing was changed. Give --max-iter {done} or more to continue it")
        elif present:
            raise FemurbookError(
                f"{out}/ holds results ({', '.join(present[:3])}) but no checkpoint to resume from; nothing was "
                "changed. Use --force to replace them, or --out to choose another folder")
        else:
            log(f"no checkpoint in {out}/ to resume from: starting a fresh run")
    elif present and not force:
        raise FemurbookError(
            f"{out}/ already holds the results of a run ({', '.join(present[:3])}{', ...' if len(present) > 3 else ''}); "
            "nothing was changed. Use --resume to continue that run, --force to overwrite it, "
            "or --out to choose another folder"
        )
    return out


def refuse_if_locked(out) -> None:
    """Raise :class:`~femurbook.io.OutputError` if another run holds the lock of ``out``."""
    holder = _io.lock_holder(out)
    if holder is not None:
        raise _io.OutputError(f"another femurbook run (PID {holder}) is writing to {out}/; nothing was changed: "
                              "wait for it to finish, or choose another --out")


def remove_if_empty(created: list) -> None:
    """Remove the folders a run created (``created``, deepest first) if nothing was written into them."""
    for d in created:
        try:
            d.rmdir()
        except OSError:
            return


def write_vtu(path, nodes, bars, shells, result: AdaptationResult) -> None:
    """The converged model for ParaView: bars (lines) and shells (triangles) with their sizes and strains."""
    from ..femur.export import write_vtu as _write_vtu

    m, k = len(bars), len(shells)
    _write_vtu(path, nodes, bars, shells,
               {"radius_mm": result.bar_radius, "thickness_mm": np.zeros(m), "strain": result.bar_strain,
                "effective": result.effective.astype(np.int8)},
               {"radius_mm": np.zeros(k), "thickness_mm": result.shell_thickness, "strain": result.shell_strain,
                "effective": np.ones(k, np.int8)})


def finish(out, model, result, params, edge, quick, t0, t_build, t_adapt, make_figures, log,
           render_3d=True, extra=None, on_results=None, probe=None) -> dict:
    """Measure the adapted femur and write the run's files (each atomically); returns the summary.

    ``t0``: ``time.perf_counter()`` at the start of the run; ``t_build``, ``t_adapt``: seconds
    the model build and this session's adaptation took; ``extra``: more summary keys;
    ``on_results()`` is called once ``summary.json`` and ``results.md`` are written; ``probe``: the
    test render :func:`femurbook.results.opengl.start_probe` began (else it starts here).
    ``summary.json`` and ``results.md`` name only files the folder holds: the 3D picture and
    the animation, drawn last, are added to them as each is written.
    """
    from ..results.summary import PAPER_RESULTS, femur_summary, paper_table, stable_numbers

    log(result.message())
    summary = femur_summary(model.nodes, model.bars, model.shells, getattr(model, "landmarks", {}), result)
    summary.update(
        wall_time_s=time.perf_counter() - t0,
        build_time_s=t_build,
        adaptation_time_s=float(result.history["wall_time_s"][-1]),
        adaptation_time_this_session_s=t_adapt,
        mean_solve_time_s=float(np.mean(result.history["solve_time_s"])),
        edge_mm=edge if edge is not None else (QUICK_EDGE if quick else None),
        quick=quick,
        parameters=params.to_dict(),
        message=result.message(),
        paper=PAPER_RESULTS,
        landmarks={k: v for k, v in (getattr(model, "landmarks", {}) or {}).items()
                   if np.ndim(v) == 0 or np.size(v) <= 9},
        model_info=getattr(model, "info", {}),
        **(extra or {}),
    )
    t_out = time.perf_counter()
    draw_3d = make_figures and render_3d
    if draw_3d:
        from ..results import opengl, report

        probe = probe or opengl.start_probe()  # started by run_femur; else now, beside the files and figures below
    history_csv(result, out / "history.csv")
    result.save(out / "converged.npz", nodes=model.nodes, bars=model.bars, shells=model.shells)
    write_vtu(out / "converged.vtu", model.nodes, model.bars, model.shells, result)
    if make_figures:
        summary["figures"] = figures(out, model, result)
    if draw_3d:
        planned = report.planned(result, log=log, probe=probe)
        summary["render_3d"] = report.pending(planned)
    summary["time_split_s"] = time_split(result.history, t_build, getattr(model, "info", {}),
                                          time.perf_counter() - t_out)
    summary["wall_time_s"] = time.perf_counter() - t0
    summary = stable_numbers(summary)  # the same digits on every machine (see results.summary.stable_numbers)

    def write_results():
        atomic_write(out / "results.md", "# femurbook run against the paper\n\n" + result.message() + "\n\n"
                     + paper_table(summary) + "\n" + _render_md(summary))
        write_json(out / "summary.json", summary)

    write_results()
    if on_results is not None:
        on_results()
    if draw_3d and planned["files"]:  # the 3D picture and the animation, after the results

        def drawn(info):  # each file listed once it is written
            summary["render_3d"] = info
            write_results()

        t_3d = time.perf_counter()
        info = report.draw(out, model, result, planned, log=log, on_file=drawn)
        summary["render_3d"] = info
        summary["time_split_s"]["render_3d"] = stable_numbers(time.perf_counter() - t_3d)
        summary["wall_time_s"] = stable_numbers(time.perf_counter() - t0)
        write_results()
    split = summary["time_split_s"]
    log("time: " + ", ".join(f"{k} {v:.1f} s" for k, v in split.items() if k != "mesh") + (
        f" (mesh {split['mesh']:.1f} s of the build)" if "mesh" in split else ""))
    log(f"results written to {out}/ in {summary['wall_time_s']:.0f} s")
    return summary


def _render_md(summary) -> str:
    from ..results.report import results_md

    return ("\n" + results_md(summary["render_3d"])) if summary.get("render_3d") else ""


def time_split(history, t_build: float, model_info: dict, t_output: float) -> dict:
    """Where a run's wall time went, s: build (mesh part of it apart), assembly, factor,
    substitution (triangular solves, refinement), recovery (strains, reactions), update
    (mechanostat rule, convergence test, history), checkpoint, output (files, figures,
    results.md; the 3D picture and animation, drawn after results.md, are added as ``render_3d``).
    Iterations resumed from a checkpoint count with the times they took then."""
    split = {"build": float(t_build)}
    times = (model_info or {}).get("times", {})
    if not (model_info or {}).get("cached", True) and "tet_mesh" in times:
        split["mesh"] = float(times["tet_mesh"])
    for key in ("assembly", "factor", "substitution", "recovery", "update", "checkpoint"):
        col = history.get(f"{key}_time_s")
        split[key] = float(np.nansum(col)) if col is not None else float("nan")
    split["output"] = float(t_output)
    return split


def load_run(out="femurbook-results"):
    """(summary dict, AdaptationResult, geometry dict with nodes/bars/shells) of a finished run folder."""
    out = Path(out)
    summary = json.loads((out / "summary.json").read_text())
    result = AdaptationResult.load(out / "converged.npz")
    with np.load(out / "converged.npz") as z:
        geometry = {k: z[k] for k in ("nodes", "bars", "shells")}
    return summary, result, geometry
