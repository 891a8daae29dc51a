"""Execute the notebook edition's chapters again and again with ``jupyter execute``, as a student does.

    python benchmarks/execute_repeat.py --repeat 20 --chapter 03 --chapter 05
    python benchmarks/execute_repeat.py --repeat 3                  # every chapter, three times

Writes the notebook edition (``femurbook notebooks``) into a temporary folder, then runs
``jupyter execute`` on each chapter ``--repeat`` times in a fresh kernel. A run that has not
finished after ``--stall`` seconds (default: ten times the chapter's first run, at least 300 s)
is stopped and counted as a stall, with the last lines it printed. Prints one line per chapter:
finished, failed and stalled runs, and the shortest and longest wall time (these depend on the
machine and its load: compare the chapters of one run, not runs of two machines).

Environment variables are passed through, so ``FEMURBOOK_QUICK=1`` runs the chapters as the test
suite does.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def execute(notebook: Path, stall: float) -> tuple[str, float, str]:
    """Run ``jupyter execute`` on ``notebook``; returns (outcome, seconds, last output lines)."""
    start = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "jupyter", "execute", "--timeout=-1", "--output=" + os.devnull, notebook.name],
        cwd=notebook.parent, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=stall)
        outcome = "finished" if proc.returncode == 0 else "failed"
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        out, _ = proc.communicate()
        outcome = "stalled"
    tail = "\n".join((out or "").strip().splitlines()[-5:])
    return outcome, time.perf_counter() - start, tail


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=20, help="runs per chapter (default 20)")
    p.add_argument("--chapter", action="append", default=[],
                   help="a chapter's number prefix, e.g. 03 (repeatable; default every chapter)")
    p.add_argument("--stall", type=float, default=None,
                   help="seconds after which a run counts as stalled (default: 10x the first run, >= 300)")
    args = p.parse_args(argv)
    if args.repeat < 1:
        p.error("--repeat must be at least 1")

    from femurbook.pipeline.notebooks import edition
    from femurbook.pipeline.study import cpu_model

    print(f"jupyter execute, {args.repeat} runs per chapter, on {cpu_model()} "
          f"({os.cpu_count()} logical CPUs), FEMURBOOK_QUICK={os.environ.get('FEMURBOOK_QUICK', '')!r}")
    with tempfile.TemporaryDirectory(prefix=".femurbook-execute-", dir=ROOT) as tmp:   # appendix B reads ../benchmarks
        out = Path(tmp)   # a folder at the top of the clone, as the notebook edition expects
        written = edition(out, log=lambda *a: None)
        books = sorted(n for n in written if n.suffix == ".ipynb" and n.name[:2].isdigit())
        if args.chapter:
            books = [n for n in books if any(n.name.startswith(c) for c in args.chapter)]
        if not books:
            print("no chapter matches --chapter " + " ".join(args.chapter))
            return 2
        bad = 0
        for nb in books:
            counts = {"finished": 0, "failed": 0, "stalled": 0}
            times, tails = [], []
            stall = args.stall
            for k in range(args.repeat):
                outcome, seconds, tail = execute(nb, stall if stall else 24 * 3600)
                if stall is None:
                    stall = max(300.0, 10 * seconds)
                counts[outcome] += 1
                times.append(seconds)
                if outcome != "finished":
                    tails.append(f"    run {k + 1} {outcome}: {tail}")
            bad += counts["failed"] + counts["stalled"]
            print(f"{nb.name:34s} finished {counts['finished']:2d}/{args.repeat}, failed {counts['failed']}, "
                  f"stalled {counts['stalled']}; wall {min(times):6.1f}-{max(times):6.1f} s", flush=True)
            for t in tails:
                print(t)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
