"""One run: the paper's full femur optimisation, start to finish, as ``femurbook run`` does it.

:func:`run_femur` checks its arguments, builds (or loads) the femur model, adapts it to
convergence with checkpoints and writes the results into one folder
(:mod:`femurbook.pipeline.output`); ``femurbook run``, chapter 6 and every run of a study
(:mod:`femurbook.pipeline.study`) call it. Chapter 6 reads a finished folder back with
:func:`load_run`.

A run's options are recorded in its ``run.json`` (:data:`RUN_OPTIONS`), and a resumed run
takes them from there: the interrupted run goes on as it was started, never as another.

Nothing a user had is lost: every argument is checked and the model built (or loaded)
before the output folder is touched; a ``--force`` run removes the old results only
once its own first checkpoint is written; a lock keeps a second run out of the folder;
every file is written atomically (:mod:`femurbook.io`).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .. import io as _io
from ..errors import CheckpointError, FemurbookError
from ..femur.model import QUICK_EDGE  # target tet edge (mm) of ``--quick``
from ..method.adaptation import adapt
from ..method.checkpoint import read_checkpoint
from ..method.mechanostat import PAPER, AdaptationParameters
from .options import RECORDED
from .own_femur import resolve_surface
from .output import (RUN_FILES, finish, load_run, prepare_folder, refuse_if_locked, remove_if_empty, slice_limits,
                     write_json)

__all__ = ["run_femur", "build_femur", "check_arguments", "load_setup", "prepare_folder", "load_run", "slice_limits",
           "RunInterrupted", "RUN_FILES", "RUN_OPTIONS", "run_options", "resumed_options", "QUICK_EDGE"]


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C during a run; ``iteration`` is the last checkpointed one (None: none yet);
    ``results``: the results of that iteration were written (the 3D files were being drawn)."""

    def __init__(self, out, iteration, results: bool = False):
        super().__init__(out, iteration)
        self.out, self.iteration, self.results = Path(out), iteration, results

    def __str__(self) -> str:
        if self.iteration is None:
            return f"interrupted before the first iteration in {self.out}/ was saved"
        return f"interrupted after iteration {self.iteration} in {self.out}/"


#: the options of a run that ``run.json`` records, with their defaults
#: (:data:`femurbook.pipeline.options.RECORDED`); ``--resume`` continues a run with them (an option
#: given again must agree; ``max_iter`` may be raised)
RUN_OPTIONS = RECORDED


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _whole(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def check_arguments(out, edge=None, max_iter=None, resume: bool = False, force: bool = False,
                    quick: bool = False) -> Path:
    """The cheap checks of a run's arguments, named as the command-line flags; returns ``out`` as a Path."""
    if out is None or not str(out).strip():
        raise FemurbookError("--out must name a folder, got an empty name")
    if edge is not None and (isinstance(edge, (bool, np.bool_)) or not isinstance(edge, (int, float, np.number))
                             or not np.isfinite(edge) or edge <= 0):
        raise FemurbookError(f"--edge must be a positive length in mm, got {edge!r}")
    if quick and edge is not None and edge != QUICK_EDGE:
        raise FemurbookError(f"--quick is the coarse mesh (edge {QUICK_EDGE:g} mm) and --edge {edge:g} asks for "
                             "another: give one of them")
    if max_iter is not None and not (_whole(max_iter) and max_iter >= 1):
        raise FemurbookError(f"--max-iter must be a whole number of iterations, at least 1; got {max_iter!r}")
    if resume and force:
        raise FemurbookError("--resume continues the run in --out and --force replaces it: give one of them")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FemurbookError(f"--out {out} exists and is not a folder")
    return out


def _loads_option(loads):
    """``loads`` as run.json records it: None, the activity names, or the load cases as dicts."""
    from ..femur.loadcases import LoadCase

    if loads is None:
        return None
    if isinstance(loads, str):
        return [t.strip() for t in loads.split(",") if t.strip()]
    if isinstance(loads, (list, tuple)) and loads and all(isinstance(c, LoadCase) for c in loads):
        return [{k: v for k, v in c.to_dict().items() if k != "total_N"} for c in loads]
    raise FemurbookError(f"loads must be activity names such as 'stance,walking' or a list of LoadCase, got {loads!r}")


def _loads_argument(option):
    """The ``loads`` argument run.json's record stands for (the inverse of :func:`_loads_option`)."""
    from ..femur.loadcases import LoadCase

    if option is None or all(isinstance(n, str) for n in option):
        return None if option is None else ",".join(option)
    return [LoadCase(d["name"], {k: np.array(v, float) for k, v in d["forces_N"].items()}, d.get("source", ""),
                     d.get("cycles"), percent_bw={k: np.array(v, float) for k, v in d.get("percent_bw", {}).items()})
            for d in option]


def _run_record(out) -> dict:
    """The ``run.json`` of the run in ``out`` ({} when it has none or it cannot be read)."""
    try:
        info = json.loads((Path(out) / "run.json").read_text())
    except (OSError, ValueError):
        return {}
    return info if isinstance(info, dict) else {}


def run_options(out) -> dict | None:
    """The options the run in ``out`` was started with (from its ``run.json``), or None."""
    options = _run_record(out).get("options")
    if not isinstance(options, dict) or set(options) != set(RUN_OPTIONS):
        return None
    return options


def _describe(name: str, value) -> str:
    """An option's value as the command line says it."""
    if value is None or value is False:
        return f"no {_flag(name)}"
    if value is True:
        return _flag(name)
    if name == "loads":
        return (f"--loads {','.join(value)}" if all(isinstance(v, str) for v in value)
                else f"loads {', '.join(str(v.get('name')) for v in value)} (given as load cases)")
    if name == "cycles":
        return "--cycles " + ",".join(f"{k}={v:g}" for k, v in value.items())
    return f"{_flag(name)} {value:g}" if isinstance(value, (int, float)) else f"{_flag(name)} {value}"


def resumed_options(out, given: dict) -> dict:
    """The options a ``--resume`` of the run in ``out`` runs with: those its ``run.json`` records,
    with ``max_iter`` as given (if given). Any other option given (not None) must agree with
    them, else :class:`~femurbook.errors.CheckpointError` (as for a checkpoint of another model).
    Without such a ``run.json``: the options given."""
    saved = run_options(out)
    if saved is None:
        return dict(given)
    for name, value in given.items():
        if name == "max_iter" or value is None:
            continue
        want = _loads_option(value) if name == "loads" else value
        if want != saved[name]:  # the folder holds a run of other options: as a checkpoint of another model
            raise CheckpointError(
                f"--resume continues the run in {out}/ with its own options, and it was started with "
                f"{_describe(name, saved[name])}, not {_describe(name, want)}; nothing was changed. Drop "
                f"{_flag(name)} to continue that run, use --force to start a new one there (replacing it), or "
                "--out another folder")
    options = {k: (_loads_argument(v) if k == "loads" else v) for k, v in saved.items()}
    if given.get("max_iter") is not None:
        options["max_iter"] = given["max_iter"]
    return options


def build_femur(edge=None, quick: bool = False, **surface):
    """The femur model of :func:`femurbook.femur.build_model` at ``edge`` (or the quick mesh);
    ``surface``: the ``surface``, ``units`` and ``side`` of a femur of the user's own."""
    from ..femur import model as femur

    return femur.build_model(edge=QUICK_EDGE if quick and edge is None else edge, **surface)


def load_setup(loads, contact: str, supports: str, stimulus: str, body_weight=None, cycles=None):
    """(load cases, cycles per day of each or None, beyond the paper?, body weight N) of a run's
    load options, checked.

    ``loads``: None (the paper's stance), a list of ``LoadCase`` or a string such as
    ``"stance,walking"``; ``body_weight`` N for the activities given in %BW (None: the paper's
    patient; refused where no activity uses it); ``cycles`` {activity: cycles per day} for
    ``stimulus="daily"`` (refused otherwise). "Beyond the paper" is anything but the paper's
    stance on its 7 contact nodes with fixed condyles.
    """
    from ..femur import loadcases as _lc

    if contact not in ("point", "distributed"):
        raise FemurbookError(f"contact must be 'point' or 'distributed', got {contact!r}")
    if supports not in ("fixed", "free"):
        raise FemurbookError(f"supports must be 'fixed' or 'free', got {supports!r}")
    if stimulus not in _lc.STIMULI:
        raise FemurbookError(f"stimulus must be one of {', '.join(_lc.STIMULI)}, got {stimulus!r}")
    if cycles is not None and stimulus != "daily":
        raise FemurbookError("--cycles is used only by --stimulus daily")
    bw = _lc.BODY_WEIGHT if body_weight is None else _lc.check_body_weight(body_weight)
    if isinstance(loads, str) or (cycles is not None and loads is None):
        cases = _lc.parse_activities("stance" if loads is None else loads, bw, cycles)
    elif cycles is not None:
        raise FemurbookError("--cycles goes with activity names (--loads); load cases carry their own cycles")
    else:
        _loads_option(loads)  # a list of LoadCase, or refused
        cases = list(loads) if loads else None
    if body_weight is not None and not any(c.percent_bw for c in cases or ()):
        scaled = ", ".join(a for a in _lc.ACTIVITIES if a != "stance")
        raise FemurbookError(
            f"--body-weight scales the activities given in %BW ({scaled}), and none is among the loads: the paper's "
            "stance is in N (its Table 1) and does not change with it. Name such an activity in --loads, or drop "
            "--body-weight")
    paper_loads = (cases is None or (len(cases) == 1 and _lc.is_paper_stance(cases[0])))
    beyond = not (paper_loads and contact == "point" and supports == "fixed")
    cases = cases or [_lc.activity("stance")]
    cycles = [c.cycles for c in cases] if stimulus == "daily" else None
    if cycles is not None and any(c is None for c in cycles):
        raise FemurbookError("the daily stimulus needs cycles per day for every load case (--cycles)")
    return cases, cycles, beyond, bw


def run_femur(out="femurbook-results", edge=None, quick: bool = False, max_iter=None, resume: bool = False,
              force: bool = False, progress: bool = True, params: AdaptationParameters = PAPER, model=None,
              make_figures: bool = True, log=print, render_3d: bool = True, loads=None, contact: str | None = None,
              supports: str | None = None, stimulus: str | None = None, body_weight=None,
              trabeculae: str | None = None, cycles: dict | None = None, surface=None, side=None,
              units=None, preset=None) -> dict:
    """Build the femur, adapt it to convergence, measure it and write everything to ``out``.

    ``model``: an already built model (anything with the attributes of
    ``femurbook.femur.build_model``'s result); otherwise one is built at ``edge``
    (``quick``: the coarse preview mesh; not with ``edge``). ``render_3d``: also the 3D picture
    and the animation (:mod:`femurbook.results.report`; skipped with a one-line note where there
    is no OpenGL). Returns the summary dict (also in summary.json).

    Beyond the paper (``femurbook.femur.loadcases``): ``loads`` a list of ``LoadCase`` or a string
    such as ``"stance,walking,stairs"`` (default: the paper's stance), ``contact`` "point"
    (the paper's 7 nodes, default) or "distributed", ``supports`` "fixed" (the paper's condyles,
    default) or "free" (knee load and a 3-2-1 support), ``stimulus`` "max" (default) or "daily"
    (needs each case's cycles: ``cycles`` {activity: cycles per day}), ``body_weight`` N for the
    %BW activities (refused where none is among the loads). The defaults are the paper's run.
    ``trabeculae``: "bars" (the paper, default) or "beams" (Euler–Bernoulli beams, stimulus their
    largest surface strain: :mod:`femurbook.fe.beams`).

    ``surface``: a closed femur surface file of the user's own (STL, OBJ, PLY, VTK) instead of the
    LLP26 mean femur, ``side`` "left" or "right" (mirrored), ``units`` of the file ("mm", "cm", "m",
    "in"); its checks are reported in one line before the folder is touched, and run.json records
    the file's SHA-256, so that ``resume`` continues the same femur
    (:mod:`femurbook.pipeline.own_femur`).
    ``preset``: a named parameter set from the literature instead of ``params``, e.g.
    "phillips2015" (:mod:`femurbook.method.presets`); recorded in run.json and summary.json.

    ``run.json`` records these options (:data:`RUN_OPTIONS`); ``resume=True`` continues the run in
    ``out`` with them (its surface and preset too): an option left at None is taken from there, one given must agree, and
    ``max_iter`` (the total number of iterations) may be raised.
    """
    from ..femur import loadcases as _lc

    # 1. everything that can be refused is refused before the folder is touched
    out = check_arguments(out, edge, max_iter, resume, force, quick)
    given = dict(edge=edge, quick=True if quick else None, max_iter=max_iter, loads=loads, cycles=cycles,
                 body_weight=body_weight, contact=contact, supports=supports, stimulus=stimulus, trabeculae=trabeculae)
    refuse_if_locked(out)  # before its run.json is read: another run may be writing it
    opts = resumed_options(out, given) if resume else given
    opts = {k: RUN_OPTIONS[k] if opts.get(k) is None else opts[k] for k in RUN_OPTIONS}
    edge, quick, max_iter, trabeculae = opts["edge"], opts["quick"], opts["max_iter"], opts["trabeculae"]
    contact, supports, stimulus = opts["contact"], opts["supports"], opts["stimulus"]
    if trabeculae not in ("bars", "beams"):
        raise FemurbookError(f"--trabeculae must be 'bars' or 'beams', got {trabeculae!r}")
    cases, cycles, beyond, bw = load_setup(opts["loads"], contact, supports, stimulus, opts["body_weight"],
                                           opts["cycles"])
    if resume and preset is None:
        preset = _run_record(out).get("preset")  # a resumed run keeps its preset, as its other options
    if preset is not None:
        from ..method import presets

        if params is not PAPER:
            raise FemurbookError("give either parameters or --preset, not both")
        params = presets.parameters(preset)
    if max_iter is not None:
        params = params.replace(max_iterations=max_iter)
    own = resolve_surface(out, surface, side, units, resume, log) if model is None else None
    prepare_folder(out, resume=resume, force=force, log=log, max_iter=params.max_iterations)
    probe = None
    if make_figures and render_3d:
        from ..results import opengl

        # the test render of the 3D output (a second of one core) overlaps the build and the
        # first iteration's pattern, which leave the second core idle, not the output
        probe = opengl.start_probe()
    t0 = time.perf_counter()
    if model is None:
        log(f"building the femur model ({'quick, ' if quick else ''}edge {edge or ('%g mm' % QUICK_EDGE if quick else 'default')}) ...")
        model = build_femur(edge, quick, **own.build_args()) if own else build_femur(edge, quick)
    t_build = time.perf_counter() - t0
    s = _lc.structure(model, supports, trabeculae=trabeculae) if beyond else (
        model.structure() if trabeculae == "bars" else model.structure(trabeculae=trabeculae))
    case_loads = _lc.case_loads(model, cases, contact, supports) if beyond else None
    log(f"model: {len(model.nodes):,} nodes, {len(model.bars):,} {trabeculae}, {len(model.shells):,} shells "
        f"(built in {t_build:.1f} s)")
    run_info = {"femurbook_run": 1, "edge": edge, "quick": quick, "parameters": params.to_dict(),
                "nodes": len(model.nodes), "bars": len(model.bars), "shells": len(model.shells)}
    if beyond:
        run_info["loads"] = {"cases": [c.name for c in cases], "contact": contact, "supports": supports,
                             "stimulus": stimulus}
    if trabeculae != "bars":
        run_info["trabeculae"] = trabeculae
    if own:
        run_info["surface"] = own.record()
    if preset is not None:
        run_info["preset"] = preset
    run_info["options"] = {k: (_loads_option(v) if k == "loads" else v) for k, v in opts.items()}

    # 2. the folder, locked for this run
    created = [d for d in (out, *out.parents) if not d.exists()]  # folders this run makes, deepest first
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise _io._explain(err, out, "create the folder") from err
    lock = _io.FolderLock(out)
    try:
        lock.acquire()
    except FemurbookError:
        remove_if_empty(created)
        raise
    checkpoint = out / "checkpoint.npz"
    state = {"checkpoint": None, "results": False, "before": _identity(checkpoint)}
    try:
        present = [f for f in RUN_FILES if (out / f).exists()]
        if present and not (resume or force):  # another run finished in the meantime
            raise FemurbookError(f"{out}/ now holds the results of another run; nothing was changed")
        removed = _io.clean_stale_temporaries(out)
        if removed:
            log(f"removed {len(removed)} temporary file(s) left by an interrupted run: {', '.join(removed)}")
        old_files = [f for f in present if f != "checkpoint.npz"] if force else []

        def on_checkpoint(i):
            if state["checkpoint"] is None:  # this run's first checkpoint: now the old results can go
                for f in old_files:
                    try:
                        (out / f).unlink()
                    except FileNotFoundError:
                        pass
                write_json(out / "run.json", run_info)
            state["checkpoint"] = i

        # 3. the adaptation, checkpointed every iteration, then the results
        t1 = time.perf_counter()
        result = adapt(s, params, model.bar_radius, model.shell_thickness, checkpoint=checkpoint,
                       resume=resume, progress=progress, desc="femur adaptation", cases=case_loads,
                       stimulus=stimulus, cycles=cycles, on_checkpoint=on_checkpoint)
        t_adapt = time.perf_counter() - t1
        if state["checkpoint"] is None:  # resumed a finished run: nothing new was checkpointed
            on_checkpoint(result.iterations)
            if not result.converged:
                log(f"the run in {out}/ had stopped at its maximum of {params.max_iterations} iterations; "
                    f"--max-iter above {params.max_iterations} continues it")
        dof = int(s.n_dof)
        s.release()  # the factor and the pattern are not needed for the output: their memory goes first
        summary = finish(out, model, result, params, edge, quick, t0, t_build, t_adapt, make_figures, log,
                         render_3d, dict(load_cases=[c.to_dict() for c in cases], contact=contact,
                                         supports=supports, stimulus=stimulus, body_weight_N=float(bw),
                                         trabeculae=trabeculae, dof=dof,
                                         **({"surface": own.record()} if own else {}),
                                         **({"preset": preset} if preset is not None else {})),
                         on_results=lambda: state.update(results=True), probe=probe)
    except CheckpointError as err:
        raise CheckpointError(f"{err}. Nothing was changed; --force starts afresh in {out}/ (replacing that "
                              "run), or --out chooses another folder") from None
    except KeyboardInterrupt:
        last = state["checkpoint"]
        if last is None and _identity(checkpoint) not in (None, state["before"]):
            # stopped between this run's first checkpoint and its record: finish the record
            try:
                last = int(read_checkpoint(checkpoint).history["iteration"][-1])
                on_checkpoint(last)
            except FemurbookError:
                last = None
        elif last is None and resume and checkpoint.exists():
            try:
                last = int(read_checkpoint(checkpoint).history["iteration"][-1])
            except FemurbookError:
                pass
        raise RunInterrupted(out, last, state["results"]) from None
    finally:
        lock.release()
        remove_if_empty(created)
    return summary


def _identity(path: Path):
    """What tells one version of a file from another (an atomic replace gives a new inode), or None."""
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_ino, st.st_dev, st.st_mtime_ns, st.st_size)


def book_run(quick=None, results=None, shared=None) -> Path:
    """The folder of the finished run that chapter 6 of the book reads (running it if needed).

    ``quick``: the quick model (default: ``FEMURBOOK_QUICK=1`` in the environment). ``shared``:
    one run in ``_build/runs/`` beside the chapters, shared by the book's test run and its web
    build (default: ``FEMURBOOK_CI=1``, or ``quick``); a run of another model or other parameters
    found there is replaced. Otherwise ``results`` (default ``FEMURBOOK_RESULTS`` or
    ``femurbook-results``) is read back when it holds a finished run, and run into (resuming an
    interrupted run) when it does not.
    """
    import os

    quick = os.environ.get("FEMURBOOK_QUICK") == "1" if quick is None else bool(quick)
    shared = (os.environ.get("FEMURBOOK_CI") == "1" or quick) if shared is None else bool(shared)
    if shared:  # quietly: the book's pages show the run's results, not its log
        out = Path("_build", "runs", "quick" if quick else "default")
        quiet = dict(progress=False, log=lambda *args: None)
        try:
            run_femur(out, quick=quick, resume=True, **quiet)
        except CheckpointError:  # the folder holds a run of another model or other parameters
            run_femur(out, quick=quick, force=True, **quiet)
        return out
    out = Path(results if results is not None else os.environ.get("FEMURBOOK_RESULTS", "femurbook-results"))
    if not ((out / "summary.json").exists() and (out / "converged.npz").exists()):
        run_femur(out, quick=quick, resume=True)
    return out
