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


def _parser():
    p = argparse.ArgumentParser(prog="femurbook", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="optimise the femur with the paper's parameters and write the results")
    from .pipeline.options import add_run_arguments

    add_run_arguments(r)   # the run's options (femurbook.pipeline.options), then what is about this command
    r.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint, with the options it was started with")
    r.add_argument("--out", default="femurbook-results", help="output folder (default femurbook-results/)")
    r.add_argument("--force", action="store_true", help="overwrite another run's results in --out")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures (and the 3D ones)")
    r.add_argument("--no-3d", action="store_true", help="skip the 3D picture and the animation")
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
    from .pipeline.options import from_arguments, parse_cycles

    options = from_arguments(args)
    if options["cycles"] is not None:
        options["cycles"] = parse_cycles(options["cycles"])
    run_femur(out=args.out, resume=args.resume, force=args.force, progress=not args.no_progress,
              make_figures=not args.no_figures, render_3d=not args.no_3d, **options)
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
