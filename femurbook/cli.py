"""``femurbook run``: the paper's full femur optimisation, start to finish, in one command.

    femurbook run                      # default (paper-scale) mesh, paper's parameters
    femurbook run --quick              # coarse mesh, a one-minute preview
    femurbook run --resume             # continue an interrupted run in the same folder
    femurbook run --trabeculae beams   # trabeculae as beams (axial + bending) instead of bars
    femurbook run --implant stem.toml  # the femur with a hip stem beside the intact one
    femurbook study FILE --out DIR     # many runs on Dask, one table
    femurbook book                     # the web book
    femurbook notebooks OUT/           # the chapters as notebooks for JupyterLab, VS Code, Colab

The command line only: the flags, the checks that are about them, and dispatch to
:func:`femurbook.pipeline.run.run_femur` (the run; chapter 6 calls it too),
:func:`femurbook.pipeline.study.run_study`, :mod:`femurbook.pipeline.book` and
:mod:`femurbook.pipeline.notebooks`. An error
a user can cause is printed as one line (exit status 2); Ctrl-C says how to continue (130).
"""
from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from .errors import FemurbookError
from .femur.model import QUICK_EDGE
from .method.mechanostat import PAPER

#: Names that live in the pipeline modules: importing one of them from here fails with an
#: ImportError saying which module holds it (not a bare "cannot import name").
_MOVED = {name: "femurbook.pipeline.run" for name in (
    "run_femur", "build_femur", "check_arguments", "prepare_folder", "load_run", "slice_limits", "RunInterrupted",
    "RUN_FILES")} | {name: "femurbook.pipeline.output" for name in ("figures", "write_vtu", "time_split")}


def __getattr__(name):
    if name in _MOVED:
        raise ImportError(f"femurbook.cli.{name} moved: use `from {_MOVED[name]} import {name}`")
    raise AttributeError(f"module 'femurbook.cli' has no attribute {name!r}")


def _parser():
    p = argparse.ArgumentParser(prog="femurbook", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="optimise the femur with the paper's parameters and write the results")
    r.add_argument("--edge", type=float, default=None, help="target tet edge length in mm (default: paper scale)")
    r.add_argument("--quick", action="store_true", help=f"coarse mesh (edge {QUICK_EDGE:g} mm): a quick preview")
    r.add_argument("--max-iter", type=int, default=None, help=f"maximum iterations in all (default {PAPER.max_iterations}; with --resume: the run's own)")
    r.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint, with the options it was started with")
    r.add_argument("--out", default="femurbook-results", help="output folder (default femurbook-results/)")
    r.add_argument("--force", action="store_true", help="overwrite another run's results in --out")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures (and the 3D ones)")
    r.add_argument("--no-3d", action="store_true", help="skip the 3D picture and the animation")
    r.add_argument("--loads", default=None, metavar="LIST",
                   help="activities as load cases, e.g. stance,walking,stairs (default: the paper's stance); "
                        "'help' lists them")
    r.add_argument("--contact", choices=("point", "distributed"), default=None,
                   help="hip contact on the paper's 7 nodes (default) or spread over the head")
    r.add_argument("--supports", choices=("fixed", "free"), default=None,
                   help="fixed distal condyles (default) or a knee load with a 3-2-1 support")
    r.add_argument("--stimulus", choices=("max", "daily"), default=None,
                   help="combine the cases' strains: largest |strain| (default) or daily-stimulus mean")
    r.add_argument("--cycles", default=None, metavar="LIST",
                   help="cycles per day for --stimulus daily, e.g. walking=6000,stairs=50")
    r.add_argument("--body-weight", type=float, default=None, metavar="N",
                   help="body weight in N for the activities given in %%BW (default: the paper's patient)")
    r.add_argument("--trabeculae", choices=("bars", "beams"), default=None,
                   help="trabecular elements: bars (the paper, default) or beams (axial + bending stimulus)")
    r.add_argument("--surface", default=None, metavar="FILE",
                   help="your own closed femur surface (STL, OBJ, PLY, VTK) instead of the LLP26 mean femur")
    r.add_argument("--side", choices=("left", "right"), default=None, help="side of the --surface femur (default left)")
    r.add_argument("--units", choices=("mm", "cm", "m", "in"), default=None,
                   help="units of the --surface file (default mm)")
    r.add_argument("--preset", choices=("phillips2015",), default=None,
                   help="adaptation settings of Phillips, Villette & Modenese 2015 instead of the paper's")
    r.add_argument("--implant", default=None, metavar="SPEC",
                   help="a hip stem (TOML file; 'default' for the shipped one): the operated quick femur beside "
                        "the intact one, bone per Gruen zone")
    st = sub.add_parser("study", help="run a study file (many femurs, many parameters) on Dask and tabulate it")
    st.add_argument("file", help="the study file (TOML)")
    st.add_argument("--out", default=None, help="study folder (default: <file name>-study/); a restart skips finished runs")
    st.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler, tcp://HOST:PORT "
                                                      "(default: a local cluster)")
    st.add_argument("--workers", type=int, default=None, help="local workers (default: one per core)")
    from .pipeline import book

    book.add_arguments(sub.add_parser("book", help="execute every chapter and build the web book into book/_build/html"))
    from .pipeline import course

    course.add_arguments(sub.add_parser("course", help="the course kit: `course build OUT/` writes the instructor "
                                                       "and student editions, `course grade` grades submissions"))

    from .pipeline import notebooks

    notebooks.add_arguments(sub.add_parser(
        "notebooks", help="write the chapters as .ipynb notebooks that JupyterLab, Notebook 7, VS Code and Colab render"))
    return p


def _parse_cycles(text):
    """{'walking': 6000.0, ...} from 'walking=6000,stairs=50'."""
    out = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise FemurbookError(f"--cycles wants name=number pairs, got {item!r}") from None
        if not sep:
            raise FemurbookError(f"--cycles wants name=number pairs, got {item!r}")
    return out


def _run(args) -> int:
    """``femurbook run``: the load-case flags as they are, then the run (which checks them)."""
    from .pipeline.run import run_femur

    if args.implant is not None:
        from .pipeline.operated import run_from_arguments

        return run_from_arguments(args)
    loads = args.loads
    if loads is not None and loads.strip() == "help":
        from .femur.loadcases import describe

        print(describe())
        return 0
    run_femur(out=args.out, edge=args.edge, quick=args.quick, max_iter=args.max_iter, resume=args.resume,
              force=args.force, progress=not args.no_progress, make_figures=not args.no_figures,
              render_3d=not args.no_3d, loads=loads, contact=args.contact, supports=args.supports,
              stimulus=args.stimulus, body_weight=args.body_weight,
              trabeculae=args.trabeculae, surface=args.surface, side=args.side, units=args.units,
              preset=args.preset, cycles=None if args.cycles is None else _parse_cycles(args.cycles))
    return 0


def _resume_command(args) -> str:
    """The command that continues the interrupted run of ``args`` (its options come from its run.json)."""
    out = ["--out", args.out]
    if args.max_iter is not None:
        out += ["--max-iter", str(args.max_iter)]
    out += [f for f, on in (("--no-progress", args.no_progress), ("--no-figures", args.no_figures),
                             ("--no-3d", args.no_3d)) if on]
    return "femurbook run --resume " + shlex.join(out)


def _study(args) -> int:
    """``femurbook study``: the worker flags checked, SIGTERM as Ctrl-C, then the study."""
    import signal

    from .pipeline.study import StudyError, run_study

    if args.workers is not None and args.workers < 1:
        raise StudyError(f"--workers must be at least 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise StudyError("--workers is for the local cluster; an external scheduler has its own workers")
    out = args.out or f"{Path(args.file).stem}-study"
    # a batch system's time limit sends SIGTERM: stop as on Ctrl-C (finished runs are kept)
    previous = signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        res = run_study(args.file, out, scheduler=args.scheduler, workers=args.workers)
    finally:
        signal.signal(signal.SIGTERM, previous)
    return 1 if res["failed"] else 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from .pipeline.run import RunInterrupted

    try:
        if args.command == "run":
            return _run(args)
        if args.command == "study":
            return _study(args)
        if args.command == "course":
            from .pipeline import course

            return course.run(args)
        if args.command == "notebooks":
            from .pipeline import notebooks

            return notebooks.run(args)
        from .pipeline import book

        return book.run(args)
    except FemurbookError as exc:
        print(f"femurbook: error: {exc}", file=sys.stderr)
        return 2
    except RunInterrupted as exc:
        if exc.iteration is None:
            again = "femurbook " + shlex.join(sys.argv[1:] if argv is None else list(argv))
            print(f"femurbook: interrupted before the first iteration was saved; nothing of this run was kept. "
                  f"Start again with: {again}", file=sys.stderr)
        elif exc.results:
            print(f"femurbook: interrupted while drawing the 3D picture and the animation; every other result of "
                  f"iteration {exc.iteration} is in {exc.out}/. Draw them with: {_resume_command(args)}",
                  file=sys.stderr)
        else:
            print(f"femurbook: interrupted after iteration {exc.iteration}; continue with: {_resume_command(args)}",
                  file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        again = "femurbook " + shlex.join(sys.argv[1:] if argv is None else list(argv))
        print(f"femurbook: interrupted before the run started; nothing was written. Start again with: {again}"
              if args.command == "run" else "femurbook: interrupted; run the same command again to continue the "
              "study (finished runs are kept, unfinished ones resume)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
